"""The autopilot link's sans-I/O session wired to a simulated vehicle, in virtual time.

Used by the conformance tests of ``swarm_ca.io.autopilot`` and by examples: the link's
:class:`~swarm_ca.io.autopilot.session.VehicleSession` and a :class:`VehicleCore` exchange
packed MAVLink bytes through an optional delay, with no socket and no sleeping.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.vehicle.core import VehicleCore
from swarm_ca.io.autopilot.session import SessionConfig, VehicleSession


class SessionHarness:
    """A link session and a simulated vehicle on one virtual clock."""

    def __init__(
        self,
        core: VehicleCore,
        *,
        vehicle_id: int | None = None,
        config: SessionConfig | None = None,
        now_s: float = 0.0,
        step_s: float = 0.005,
        uplink_delay_s: float = 0.0,
    ) -> None:
        self.core = core
        self.now_s = now_s
        self.step_s = step_s
        self.uplink_delay_s = uplink_delay_s
        sysid = core.config.system_id
        self.session = VehicleSession(
            system_id=sysid,
            vehicle_id=sysid if vehicle_id is None else vehicle_id,
            own_system_id=245,
            config=config or SessionConfig(),
        )
        self.packer = mavlink.MAVLink(None, srcSystem=245, srcComponent=191)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self._in_flight: deque[tuple[float, bytes]] = deque()
        self.written: list[tuple[float, Any, int | None]] = []
        self.events: list[Any] = []
        self._next_hb_s = now_s

    def step(self) -> None:
        """One virtual step: vehicle, link output, link input."""
        self.now_s += self.step_s
        t = self.now_s
        while self._in_flight and self._in_flight[0][0] <= t:
            self.core.receive_data(self._in_flight.popleft()[1], t)
        self.core.advance(t)
        for data in self.core.data_to_send(t):
            for msg in self.parser.parse_buffer(data) or []:
                if msg.get_srcSystem() == self.core.config.system_id:
                    self.session.handle(msg, t)
        if t >= self._next_hb_s:
            self._next_hb_s = t + 1.0
            self._write(self.packer_heartbeat(), None)
        for out in self.session.poll(t):
            if out.seq is not None and not self.session.is_current(out.seq, t):
                continue
            self._write(out.msg, out.seq)
            if out.seq is not None:
                self.session.sent(out.seq, t)
        self.events.extend(self.session.take_events())

    def packer_heartbeat(self) -> Any:
        """The companion computer's HEARTBEAT."""
        return mavlink.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3)

    def _write(self, msg: Any, seq: int | None) -> None:
        self.written.append((self.now_s, msg, seq))
        self._in_flight.append((self.now_s + self.uplink_delay_s, msg.pack(self.packer)))

    def run(self, duration_s: float) -> None:
        """Advance ``duration_s``."""
        end = self.now_s + duration_s
        while self.now_s < end - 1e-12:
            self.step()

    def run_until(self, predicate: Any, *, timeout_s: float = 10.0) -> float:
        """Run until ``predicate()``; the time it took. TimeoutError otherwise."""
        start = self.now_s
        while not predicate():
            if self.now_s - start > timeout_s:
                raise TimeoutError("condition not reached")
            self.step()
        return self.now_s - start
