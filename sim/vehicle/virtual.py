"""A MAVLink client wired to a :class:`VehicleCore` in virtual time (tests, examples, benchmarks).

No sockets and no sleeping: :meth:`VirtualClient.run` advances a virtual clock in small steps,
delivering the client's messages to the vehicle and the vehicle's to the client.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.vehicle.core import VehicleCore


class VirtualClient:
    """A ground station or companion computer talking to one simulated vehicle."""

    def __init__(
        self,
        core: VehicleCore,
        *,
        now_s: float = 0.0,
        system_id: int = 245,
        component_id: int = 191,
        step_s: float = 0.001,
    ) -> None:
        self.core = core
        self.now_s = now_s
        self.step_s = step_s
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.received: list[tuple[float, Any]] = []
        self.on_message: Callable[[float, Any], None] | None = None

    @property
    def target(self) -> tuple[int, int]:
        """The vehicle's (system id, component id)."""
        return (self.core.config.system_id, self.core.config.component_id)

    def send(self, msg: Any) -> None:
        """Send one message now."""
        self.core.receive_data(msg.pack(self.mav), self.now_s)

    def command_long(self, command: int, *params: float) -> None:
        """Send COMMAND_LONG with up to seven parameters."""
        p = [*params, *([0.0] * (7 - len(params)))]
        self.send(self.mav.command_long_encode(*self.target, command, 0, *p))

    def command_int(
        self,
        command: int,
        *,
        frame: int = 0,
        params: tuple[float, ...] = (),
        x: int = 0,
        y: int = 0,
        z: float = 0.0,
    ) -> None:
        """Send COMMAND_INT (p1-p4, x, y, z)."""
        p = [*params, *([0.0] * (4 - len(params)))]
        self.send(self.mav.command_int_encode(*self.target, frame, command, 0, 0, *p, x, y, z))

    def run(self, duration_s: float) -> list[tuple[float, Any]]:
        """Advance ``duration_s`` of virtual time; the messages received meanwhile."""
        got: list[tuple[float, Any]] = []
        end = self.now_s + duration_s
        while self.now_s < end - 1e-12:
            self.now_s = min(end, self.now_s + self.step_s)
            self.core.advance(self.now_s)
            for data in self.core.data_to_send(self.now_s):
                for msg in self._parser.parse_buffer(data) or []:
                    got.append((self.now_s, msg))
                    if self.on_message is not None:
                        self.on_message(self.now_s, msg)
        self.received.extend(got)
        return got

    def wait_for(
        self, kind: str, *, timeout_s: float = 5.0, where: Callable[[Any], bool] | None = None
    ) -> tuple[float, Any]:
        """Run until a message of type ``kind`` (matching ``where``) arrives."""
        end = self.now_s + timeout_s
        while self.now_s < end - 1e-12:
            for t, msg in self.run(min(self.step_s * 10, end - self.now_s)):
                if msg.get_type() == kind and (where is None or where(msg)):
                    return t, msg
        raise TimeoutError(f"no {kind} within {timeout_s} s")
