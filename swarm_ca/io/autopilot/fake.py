"""An in-memory :class:`~swarm_ca.io.autopilot.link.AutopilotLink` for the shells' tests.

The fake holds a telemetry value the test sets, records every setpoint handed over, and runs
the real avoidance state machine, so entering, handing back and yielding behave as on a real
link: the test plays the autopilot with :meth:`FakeAutopilotLink.autopilot_sets_mode`.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable

from swarm_ca.io.autopilot.avoidance import AvoidanceMachine
from swarm_ca.io.autopilot.clock import Clock, ManualClock
from swarm_ca.io.autopilot.events import EventFanout
from swarm_ca.io.autopilot.modes import Firmware, mode_table
from swarm_ca.io.autopilot.setpoints import Setpoint, setpoint_kinds, validate_setpoint
from swarm_ca.io.autopilot.streamer import LatencyStats
from swarm_ca.io.autopilot.types import (
    AdsbReport,
    AvoidanceOutcome,
    AvoidanceState,
    LinkEvent,
    Telemetry,
)


class FakeAutopilotLink:
    """A scripted vehicle: it accepts mode changes at once unless told to refuse them."""

    def __init__(
        self,
        *,
        vehicle_id: int = 1,
        firmware: Firmware = Firmware.ARDUCOPTER,
        mode: str | None = None,
        armed: bool = True,
        clock: Clock | None = None,
    ) -> None:
        table = mode_table(firmware)
        if table is None:
            raise ValueError("the fake needs a known firmware")
        self._vehicle_id = vehicle_id
        self._firmware = firmware
        self.clock: Clock = clock or ManualClock()
        self.machine = AvoidanceMachine(
            vehicle_id=vehicle_id, mission_mode=table.mission, guided_mode=table.guided
        )
        self.mode = mode or table.mission
        self.armed = armed
        self.machine.on_mode(self.clock.now(), self.mode)
        self.machine.take_events()
        self._fanout = EventFanout()
        self._telemetry: Telemetry | None = None
        self.setpoints: list[tuple[float, Setpoint]] = []
        """Every setpoint handed over while streaming: (time, setpoint)."""
        self.ignored_setpoints = 0
        self.refuse_modes: set[str] = set()
        self.traffic: dict[int, AdsbReport] = {}
        self._latency = LatencyStats()
        self.rejected_counts: dict[str, int] = {}
        self.closed = False

    # test controls ---------------------------------------------------------
    def set_telemetry(self, telemetry: Telemetry) -> None:
        """The next :meth:`telemetry` value."""
        self._telemetry = telemetry

    def autopilot_sets_mode(self, mode: str) -> None:
        """The vehicle changes mode by itself (or a pilot does)."""
        self._apply_mode(mode)

    def _apply_mode(self, mode: str) -> None:
        self.mode = mode
        before = self.machine.state
        self.machine.on_mode(self.clock.now(), mode)
        self._flush(before)

    def _flush(self, before: AvoidanceState) -> None:
        for ev in self.machine.take_events():
            self._fanout.deliver(ev)

    def _request(self, mode: str) -> None:
        accepted = mode not in self.refuse_modes
        before = self.machine.state
        self.machine.on_mode_answer(
            self.clock.now(), mode, accepted=accepted, detail="ACCEPTED" if accepted else "DENIED"
        )
        self._flush(before)
        if accepted:
            self._apply_mode(mode)

    # AutopilotLink ------------------------------------------------------------
    @property
    def vehicle_id(self) -> int:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._vehicle_id

    @property
    def firmware(self) -> Firmware:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._firmware

    def telemetry(self) -> Telemetry | None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._telemetry

    def adsb_traffic(self) -> dict[int, AdsbReport]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return dict(self.traffic)

    def subscribe(self, callback: Callable[[LinkEvent], None]) -> Callable[[], None]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._fanout.subscribe(callback)

    def events(self) -> AsyncIterator[LinkEvent]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._fanout.events()

    @property
    def avoidance_state(self) -> AvoidanceState:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self.machine.state

    @property
    def yielded(self) -> bool:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self.machine.state is AvoidanceState.YIELDED

    async def enter_avoidance(self) -> AvoidanceOutcome:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        before = self.machine.state
        refused = self.machine.enter(self.clock.now(), armed=self.armed)
        if refused is not None:
            return refused
        self._flush(before)
        self._request(self.machine.guided_mode)
        return AvoidanceOutcome(self.machine.state, self.machine.last_reason)

    def set_setpoint(self, setpoint: Setpoint) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        bad = validate_setpoint(setpoint) is not None or not isinstance(
            setpoint, setpoint_kinds(self._firmware)
        )
        if bad or not self.machine.streaming:
            self.ignored_setpoints += 1
            return
        self.setpoints.append((self.clock.now(), setpoint))
        self._latency.add(0.0)

    async def end_avoidance(self) -> AvoidanceOutcome:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        before = self.machine.state
        not_avoiding = self.machine.end(self.clock.now())
        if not_avoiding is not None:
            return not_avoiding
        self._flush(before)
        assert self.machine.handback_mode is not None
        self._request(self.machine.handback_mode)
        return AvoidanceOutcome(self.machine.state, self.machine.last_reason)

    def end_encounter(self) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        before = self.machine.state
        self.machine.end_encounter(self.clock.now())
        self._flush(before)

    def latency(self) -> LatencyStats:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._latency

    def rejected(self) -> dict[str, int]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink` (set ``rejected_counts``)."""
        return dict(self.rejected_counts)

    async def close(self) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        self.closed = True
