"""From one vehicle's avoidance decisions to its autopilot link: enter, stream, hand back, yield.

Shared by the agent (one link) and the ground station (one link per bridged vehicle of a hub).

Rules
-----
1. A decision that wants avoidance enters it (mission mode to guided/offboard) once, from the
   idle state; while entering or active every new decision only replaces the link's latest
   setpoint, which the link streams at its own fixed rate. Nothing is queued.
2. A decision that no longer wants avoidance hands back to the mission mode, once.
3. When someone else took the autopilot (a pilot, RTL, a failsafe) the link is yielded: no
   setpoint is offered for the rest of the encounter. Only a decision that ends the encounter
   releases the yield (the next encounter may take the vehicle again).
4. At most one mode change is in flight; decisions that arrive meanwhile update the setpoint
   the change will start streaming with.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from dataclasses import dataclass, field
from typing import Protocol

from swarm_ca.io.autopilot.link import AutopilotLink
from swarm_ca.io.autopilot.modes import Firmware
from swarm_ca.io.autopilot.setpoints import OwnState, Setpoint, VelocityNed, setpoint_for
from swarm_ca.io.autopilot.types import AvoidanceState, Telemetry

_LOG = logging.getLogger("swarm_ca.autopilot")


class Flyable(Protocol):
    """What a commander needs from a decision (the agent's and the ground station's have it)."""

    @property
    def want_avoidance(self) -> bool:
        """Whether avoidance is wanted now."""
        ...

    @property
    def encounter_over(self) -> bool:
        """Whether the encounter ended (releases a yielded link)."""
        ...

    @property
    def vel_setpoint_ned_mps(self) -> tuple[float, float, float]:
        """Velocity setpoint, NED m/s."""
        ...

    @property
    def course_rate_radps(self) -> float:
        """Course rate command, counter-clockwise positive, rad/s."""
        ...

    @property
    def fpa_rate_radps(self) -> float:
        """Flight-path-angle rate command, rad/s."""
        ...

    @property
    def accel_mps2(self) -> float:
        """Along-track acceleration command, m/s^2."""
        ...


def setpoint_of(decision: Flyable, firmware: Firmware, t: Telemetry) -> Setpoint:
    """The autopilot setpoint that flies a decision (multirotors: the velocity vector)."""
    if firmware in (Firmware.ARDUCOPTER, Firmware.PX4):
        return VelocityNed(decision.vel_setpoint_ned_mps)
    n, e, d = t.vel_ned_mps
    h = math.hypot(n, e)
    own = OwnState(
        course_rad=math.atan2(n, e),
        fpa_rad=math.atan2(-d, h),
        speed_mps=math.hypot(h, d),
        alt_rel_home_m=t.alt_rel_home_m,
    )
    return setpoint_for(
        firmware,
        own,
        course_rate_radps=decision.course_rate_radps,
        fpa_rate_radps=decision.fpa_rate_radps,
        accel_mps2=decision.accel_mps2,
    )


@dataclass(slots=True)
class CommanderCounters:
    """What a commander did."""

    entered: int = 0
    handed_back: int = 0
    yielded: int = 0


@dataclass(slots=True)
class LinkCommander:
    """Hands one vehicle's decisions to its link (module rules)."""

    link: AutopilotLink
    vehicle_id: int
    counters: CommanderCounters = field(default_factory=CommanderCounters)
    _latest: Flyable | None = None
    _task: asyncio.Task[object] | None = None
    _was_yielded: bool = False

    def command(self, d: Flyable, telemetry: Telemetry | None) -> None:
        """Apply one decision (rules 1-4); call from the event loop once per tick."""
        link = self.link
        self._latest = d
        state = link.avoidance_state
        if link.yielded and not self._was_yielded:
            self.counters.yielded += 1
            _LOG.warning(
                "vehicle %d: someone else took the autopilot (mode changed); "
                "not commanding for this encounter",
                self.vehicle_id,
            )
        self._was_yielded = link.yielded
        if d.encounter_over and link.yielded:
            link.end_encounter()
            return
        busy = self._task is not None and not self._task.done()
        if d.want_avoidance and telemetry is not None and not link.yielded:
            setpoint = setpoint_of(d, link.firmware, telemetry)
            if state in (AvoidanceState.ACTIVE, AvoidanceState.ENTERING):
                link.set_setpoint(setpoint)
            elif state is AvoidanceState.IDLE and not busy:
                link.set_setpoint(setpoint)
                self.counters.entered += 1
                self._task = asyncio.ensure_future(self._enter(setpoint))
        elif (
            not d.want_avoidance
            and state in (AvoidanceState.ACTIVE, AvoidanceState.ENTERING)
            and not busy
        ):
            self.counters.handed_back += 1
            self._task = asyncio.ensure_future(self.link.end_avoidance())

    async def _enter(self, first: Setpoint) -> object:
        outcome = await self.link.enter_avoidance()
        if outcome.state is AvoidanceState.ACTIVE:
            t = self.link.telemetry()
            latest = self._latest
            if latest is not None and t is not None and latest.want_avoidance:
                self.link.set_setpoint(setpoint_of(latest, self.link.firmware, t))
            else:
                self.link.set_setpoint(first)
        else:
            _LOG.warning(
                "vehicle %d: could not enter avoidance: %s", self.vehicle_id, outcome.reason
            )
        return outcome

    async def close(self) -> None:
        """Cancel a mode change in flight and hand back if avoiding."""
        if self._task is not None and not self._task.done():
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._task
        if self.link.avoidance_state in (AvoidanceState.ACTIVE, AvoidanceState.ENTERING):
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self.link.end_avoidance(), timeout=2.0)
