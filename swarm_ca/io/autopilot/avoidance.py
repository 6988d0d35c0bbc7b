"""Who flies the vehicle during an encounter: the link's avoidance state machine (sans I/O).

The machine is fed what the link observes (the mode in each HEARTBEAT, the answer to a mode
command) and what the caller asks (enter, end, encounter over); it answers with events and tells
the link whether to stream setpoints and which mode to request. Time is an argument.

Rules (DESIGN.md §5; thesis NAV -> MANUAL -> NAV):

1. IDLE: nothing is commanded. ``enter`` is accepted only when the vehicle is armed and in one
   of the take-over modes (default: its mission mode); the mode it was in becomes the hand-back
   mode. Anything else is refused with a reason and the state stays IDLE.
2. ENTERING: the guided/offboard mode is requested (retried by the link); setpoints may stream
   already (PX4 needs them before it accepts OFFBOARD; ArduCopter ignores them until GUIDED;
   ArduPlane rejects its GUIDED commands before GUIDED, so the link holds them back). An
   accepted answer or a HEARTBEAT showing the guided mode makes it ACTIVE; a refusal or no
   answer returns it to IDLE.
3. ACTIVE: setpoints stream at the fixed rate, latest value only.
4. A mode the link did not ask for, seen while ENTERING, ACTIVE or RETURNING, means someone
   else took the vehicle (pilot, RTL, failsafe, offboard loss): streaming stops at once and the
   state is YIELDED. The mode being left (still shown until the switch takes effect) and the
   mode being asked for are not someone else's.
5. YIELDED: nothing is commanded and ``enter`` is refused until the caller says the encounter
   is over (``end_encounter``), which returns to IDLE. The link never takes control back on its
   own.
6. ``end`` (from ENTERING or ACTIVE): streaming stops at once and the hand-back mode is
   requested (RETURNING); a HEARTBEAT showing it returns to IDLE. A refused or unanswered
   hand-back returns to IDLE with the reason (the vehicle stays in its guided mode, where the
   autopilot's own timeouts stop or loiter it). The hysteresis before ``end`` is the caller's
   (it knows the conflict): the shells use :func:`swarm_ca.io.encounter.hold_step`.
7. Mode changes are attributed: to US when the new mode is the one last requested by the link
   (within ``attribution_window_s`` of the request), otherwise to OTHER.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from swarm_ca.io.autopilot.types import (
    AvoidanceChanged,
    AvoidanceOutcome,
    AvoidanceState,
    LinkEvent,
    ModeChanged,
    ModeSource,
)

S = AvoidanceState


@dataclass(slots=True)
class AvoidanceMachine:
    """One vehicle's avoidance state; see the module rules."""

    vehicle_id: int
    mission_mode: str
    guided_mode: str
    takeover_modes: frozenset[str] = frozenset()
    """Modes from which avoidance may take over (empty: the mission mode only)."""
    attribution_window_s: float = 3.0
    state: AvoidanceState = S.IDLE
    mode: str | None = None
    """The mode the last HEARTBEAT showed."""
    requested_mode: str | None = None
    requested_at_s: float = float("-inf")
    handback_mode: str | None = None
    last_reason: str = ""
    events: list[LinkEvent] = field(default_factory=list)

    # ----------------------------------------------------------- queries
    @property
    def streaming(self) -> bool:
        """Whether setpoints may be sent now (rules 2, 3)."""
        return self.state in (S.ENTERING, S.ACTIVE)

    @property
    def wanted_mode(self) -> str | None:
        """The mode the link should be requesting now, if any."""
        if self.state is S.ENTERING:
            return self.guided_mode
        if self.state is S.RETURNING:
            return self.handback_mode
        return None

    def take_events(self) -> list[LinkEvent]:
        """Events since the last call."""
        out, self.events = self.events, []
        return out

    # ----------------------------------------------------------- caller requests
    def enter(self, now_s: float, *, armed: bool) -> AvoidanceOutcome | None:
        """Rule 1: start avoidance; an outcome if it is refused or already in progress."""
        if self.state in (S.ENTERING, S.ACTIVE):
            return None
        if self.state is S.YIELDED:
            return AvoidanceOutcome(S.YIELDED, "yielded for this encounter: end_encounter first")
        if self.state is S.RETURNING:
            return AvoidanceOutcome(S.RETURNING, "still handing back")
        allowed = self.takeover_modes or frozenset({self.mission_mode})
        if self.mode is None:
            return AvoidanceOutcome(S.IDLE, "no heartbeat from the vehicle yet")
        if not armed:
            return AvoidanceOutcome(S.IDLE, "vehicle is disarmed")
        if self.mode not in allowed:
            return AvoidanceOutcome(S.IDLE, f"vehicle is in {self.mode}, not a take-over mode")
        self.handback_mode = self.mode
        self._request(now_s, self.guided_mode)
        self._to(now_s, S.ENTERING, f"{self.mode} -> {self.guided_mode} requested")
        return None

    def end(self, now_s: float) -> AvoidanceOutcome | None:
        """Rule 6: hand back; an outcome if there is nothing to hand back."""
        if self.state in (S.ENTERING, S.ACTIVE):
            assert self.handback_mode is not None
            self._request(now_s, self.handback_mode)
            self._to(now_s, S.RETURNING, f"hand-back to {self.handback_mode} requested")
            return None
        if self.state is S.RETURNING:
            return None
        return AvoidanceOutcome(self.state, "not avoiding")

    def end_encounter(self, now_s: float) -> None:
        """Rule 5: the caller says the encounter is over."""
        if self.state is S.YIELDED:
            self._to(now_s, S.IDLE, "encounter over")

    # ----------------------------------------------------------- observations
    def on_mode(self, now_s: float, mode: str) -> None:
        """A HEARTBEAT showed ``mode`` (rules 2, 4, 6, 7)."""
        previous = self.mode
        self.mode = mode
        if mode != previous:
            ours = (
                mode == self.requested_mode
                and now_s - self.requested_at_s <= self.attribution_window_s
            )
            by = ModeSource.US if ours else ModeSource.OTHER
            self.events.append(ModeChanged(self.vehicle_id, mode, previous, by, now_s))
        if self.state is S.ENTERING:
            if mode == self.guided_mode:
                self._to(now_s, S.ACTIVE, f"vehicle in {mode}")
            elif mode != self.handback_mode:
                self._yield(now_s, mode)
        elif self.state is S.ACTIVE:
            if mode != self.guided_mode and not (
                mode == self.handback_mode and now_s - self.requested_at_s < 0.5
            ):
                self._yield(now_s, mode)
        elif self.state is S.RETURNING:
            if mode == self.handback_mode:
                self._to(now_s, S.IDLE, f"handed back to {mode}")
            elif mode != self.guided_mode:
                self._yield(now_s, mode)

    def on_mode_answer(self, now_s: float, mode: str, *, accepted: bool, detail: str) -> None:
        """The answer to the link's request for ``mode`` (or ``accepted`` False: no answer)."""
        if mode != self.wanted_mode:
            return
        if self.state is S.ENTERING:
            if accepted:
                self._to(now_s, S.ACTIVE, f"{mode} accepted")
            else:
                self._to(now_s, S.IDLE, f"{mode} refused: {detail}")
        elif self.state is S.RETURNING and not accepted:
            self._to(now_s, S.IDLE, f"hand-back to {mode} refused: {detail}")

    # ----------------------------------------------------------- internals
    def _request(self, now_s: float, mode: str) -> None:
        self.requested_mode = mode
        self.requested_at_s = now_s

    def _yield(self, now_s: float, mode: str) -> None:
        self._to(now_s, S.YIELDED, f"mode changed to {mode} by someone else")

    def _to(self, now_s: float, state: AvoidanceState, reason: str) -> None:
        if state is self.state:
            return
        previous = self.state
        self.state = state
        self.last_reason = reason
        self.events.append(AvoidanceChanged(self.vehicle_id, state, previous, reason, now_s))
