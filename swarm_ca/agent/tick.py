"""One agent decision tick without I/O: inputs in, messages and autopilot intentions out.

Times are UTC nanoseconds (``now_ns`` is the tick's decision time); units are in the names.
:class:`AgentCore` is fed a :class:`TickInput` — the own autopilot's latest report, every bus
sample received since the last tick, and whether the ground station is present — and answers a
:class:`TickOutput`. The same inputs always give the same outputs, which is what makes a tick
log replayable (``swarm-ca replay``).

Rules of a tick:

1. Bus samples go through the :class:`~swarm_ca.io.inbox.Inbox`: each is used, rejected with a
   reason, or superseded; the newest fresh message per key is held until it goes stale.
2. Without a fresh own report the agent decides nothing new: it keeps its last decision for at
   most ``max_age_s``, then stops wanting avoidance (the autopilot's own timeouts take over).
   A report whose state the bus would reject (``swarm_ca.io.messages.validate``: an altitude
   or a speed out of the physical limits) counts as none: it is counted per reason in
   ``own_rejected``, reported when the reports turn bad, and neither published nor used.
3. The own-ship's state goes out on the bus every tick that has a fresh own report, stamped
   with its time of validity (rule 2: without one there is nothing true to say).
4. The snapshot is every fresh state and track propagated to ``now_ns`` (``swarm_ca.io.world``);
   the own-ship's comes from its autopilot, never from the bus.
5. The ground station's commands are followed while they are fresh (received within
   ``max_age_s`` and before their ``valid_until_ns``) and it is present (``follow_gcs``).
   Losing either hands control to the agent's own decision in the same tick, continuing from
   the ground station's latched flags. Control goes back to the ground station only after it
   has been fresh for ``takeover_hysteresis_s`` and then only outside a conflict, or when its
   command keeps the manoeuvre (same turn hand and vertical sense).
6. The agent's own decision (``swarm_ca.core.decide_own``) runs every tick, following or not,
   with the neighbours' flags from their fresh ``Intent`` messages.
7. Avoidance is wanted while in conflict and then as the hold rule of
   :mod:`swarm_ca.io.encounter` says (hysteresis, then while an encounter partner still closes
   inside DMAX). Partners come from the agent's own decision, which runs every tick (rule 6),
   also while following the ground station. When avoidance is no longer wanted the encounter
   is over (a yielded autopilot link may then be taken again in the next encounter). The hold
   flies the last command before it, latched at its first tick
   (:func:`~swarm_ca.io.encounter.held_setpoint`).
8. The tick's ``Intent`` carries the own flags and latched sense, the conflict partners and
   whether the ground station is being followed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field

import msgspec

from swarm_ca.agent.config import AgentConfig
from swarm_ca.core import (
    AircraftMemory,
    AvoidanceFlags,
    Decision,
    Snapshot,
    Traffic,
    decide_own,
)
from swarm_ca.io.capture import Outgoing, Sample
from swarm_ca.io.encounter import Encounter, held_setpoint, hold_step, partner_keys
from swarm_ca.io.inbox import Inbox, Received
from swarm_ca.io.inbox import Snapshot as BusSnapshot
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import (
    Command,
    Encoder,
    Intent,
    Rejected,
    TimeLimits,
    VehicleState,
    validate,
)
from swarm_ca.io.world import (
    Origin,
    TrackTable,
    aircraft_traffic,
    build_snapshot,
    track_traffic,
    with_vehicle,
)


class OwnReport(msgspec.Struct, frozen=True, kw_only=True):
    """The own autopilot's latest report, as the tick sees it (WGS-84, MSL, NED)."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: tuple[float, float, float]
    stamp_ns: int
    mode: str = ""
    armed: bool = True


class TickInput(msgspec.Struct, frozen=True, kw_only=True):
    """Everything one tick depends on (a tick-log record)."""

    now_ns: int
    own: OwnReport | None
    samples: list[Sample]
    gcs_alive: bool = False


class TickDecision(msgspec.Struct, frozen=True, kw_only=True):
    """What the tick decided (a tick-log record; replay compares these bit for bit)."""

    now_ns: int
    source: str
    """"own" (the agent's decision), "gcs" (the ground station's command) or "none"."""
    in_conflict: bool
    want_avoidance: bool
    encounter_over: bool
    course_rate_radps: float
    fpa_rate_radps: float
    accel_mps2: float
    heading_rate_cmd_radps: float
    pitch_cmd_rad: float
    speed_cmd_mps: float
    vel_setpoint_ned_mps: tuple[float, float, float]
    sense: int
    bound_h: int
    bound_v: int
    conflict_vehicle_ids: tuple[int, ...]
    conflict_track_ids: tuple[int, ...]
    neighbours: int
    tracks: int


class TickOutput(msgspec.Struct, frozen=True, kw_only=True):
    """A tick's decision and the messages to publish."""

    decision: TickDecision
    publish: list[Outgoing]
    events: list[str]


@dataclass(slots=True)
class _Following:
    source: str = "own"
    gcs_fresh_since_ns: int | None = None
    last_command: Command | None = None


@dataclass(slots=True)
class AgentCore:
    """The agent's state between ticks and the tick function (module rules 1-8)."""

    config: AgentConfig
    session: int
    inbox: Inbox = field(init=False)
    encoder: Encoder = field(init=False)
    memory: AircraftMemory = field(default_factory=AircraftMemory)
    origin: Origin | None = None
    last_decision: TickDecision | None = None
    last_own_ns: int | None = None
    encounter: Encounter = field(default_factory=Encounter)
    following: _Following = field(default_factory=_Following)
    own_rejected: dict[str, int] = field(default_factory=dict)
    """Own reports not used because their state is invalid (rule 2), per reason."""
    _own_bad: bool = False
    _prepared: tuple[int, VehicleState | None, Outgoing | None, list[str]] | None = None

    def __post_init__(self) -> None:
        cfg = self.config
        limits = TimeLimits(
            max_age_ns=round(cfg.max_age_s * 1e9), max_future_ns=round(cfg.max_future_s * 1e9)
        )
        self.inbox = Inbox(fleet=cfg.fleet, limits=limits)
        self.encoder = Encoder(sender_id=cfg.vehicle_id, session=self.session)
        self.origin = cfg.origin

    # ------------------------------------------------------------------------------------ tick
    def tick(
        self, inp: TickInput, *, on_state: Callable[[Outgoing], None] | None = None
    ) -> TickOutput:
        """One decision tick (module rules); ``on_state`` as for :meth:`decide`."""
        for s in inp.samples:
            self.inbox.put(s.key, s.payload, recv_ns=s.recv_ns)
        return self.decide(self.inbox.poll(now_ns=inp.now_ns), inp, on_state=on_state)

    def prepare(self, inp: TickInput) -> Outgoing | None:
        """Stamp this tick's own state (rule 3) ahead of :meth:`decide`; the message to publish.

        A host running many agents publishes every agent's state first and decides after, so
        that no state waits for other agents' decisions. :meth:`decide` with the same
        ``inp.now_ns`` then uses this state and does not publish it again. ``None``: no fresh
        own report (rule 2).
        """
        state, out, events = self._stamp_state(inp)
        self._prepared = (inp.now_ns, state, out, events)
        return out

    def _stamp_state(
        self, inp: TickInput
    ) -> tuple[VehicleState | None, Outgoing | None, list[str]]:
        cfg = self.config
        now = inp.now_ns
        events: list[str] = []
        own = inp.own
        if own is not None and abs(now - own.stamp_ns) > cfg.max_age_s * 1e9:
            own = None
        if own is None:
            return None, None, events
        own_state = self.encoder.stamp(
            VehicleState(
                vehicle_id=cfg.vehicle_id,
                lat_deg=float(own.lat_deg),
                lon_deg=float(own.lon_deg),
                alt_msl_m=float(own.alt_msl_m),
                vel_ned_mps=(
                    float(own.vel_ned_mps[0]),
                    float(own.vel_ned_mps[1]),
                    float(own.vel_ned_mps[2]),
                ),
                stamp_ns=int(own.stamp_ns),
                mode=own.mode[:32],
                in_avoidance=bool(self.last_decision and self.last_decision.want_avoidance),
            )
        )
        try:
            validate(own_state, category=Category.STATE, key_id=cfg.vehicle_id)
        except Rejected as bad:
            reason = bad.reason.value
            self.own_rejected[reason] = self.own_rejected.get(reason, 0) + 1
            if not self._own_bad:
                events.append(f"own report rejected ({reason}: {bad.detail}): not used")
            self._own_bad = True
            return None, None, events
        if self._own_bad:
            events.append("own reports valid again")
            self._own_bad = False
        self.last_own_ns = now
        if self.origin is None:
            self.origin = Origin(own.lat_deg, own.lon_deg, own.alt_msl_m)
            events.append(
                f"origin set to the first own position {own.lat_deg:.6f}, "
                f"{own.lon_deg:.6f}, {own.alt_msl_m:.1f} m"
            )
        out = Outgoing("state", cfg.vehicle_id, msgspec.msgpack.encode(own_state))
        return own_state, out, events

    def decide(
        self,
        bus: BusSnapshot,
        inp: TickInput,
        *,
        others: Traffic | None = None,
        on_state: Callable[[Outgoing], None] | None = None,
    ) -> TickOutput:
        """The tick after its bus samples went through an inbox (rules 2-8).

        Agents that share a host may share one inbox: each decides from the same ``bus``
        snapshot (:class:`swarm_ca.agent.group.AgentGroup`), and ``others`` may pass the bus's
        fresh aircraft already converted for ``inp.now_ns`` in this agent's frame (the agent
        replaces its own row with its autopilot's report). ``on_state`` receives the own
        ``VehicleState`` as soon as it is stamped, before the decision, so that it goes out
        without waiting for it (it is then not repeated in the output).
        """
        cfg = self.config
        now = inp.now_ns
        publish: list[Outgoing] = []
        prepared = self._prepared
        self._prepared = None
        if prepared is None or prepared[0] != now:
            prepared = (now, *self._stamp_state(inp))
            if prepared[1] is not None and prepared[2] is not None:
                if on_state is None:
                    publish.append(prepared[2])
                else:
                    on_state(prepared[2])
        _, own_state, _, events = prepared
        if own_state is None:
            return self._hold(now, publish, events)
        origin = self.origin
        assert origin is not None  # set from the first own report at the latest

        reports = {sid: r.message for sid, r in bus.tracks.items()}
        p = cfg.avoidance
        if others is None:
            states = {vid: r.message for vid, r in bus.states.items() if vid != cfg.vehicle_id}
            states[cfg.vehicle_id] = own_state
            snapshot, table = build_snapshot(
                states,
                reports,
                now_ns=now,
                origin=origin,
                max_age_s=cfg.max_age_s,
                r_lat_m=p.r_lat_m,
                vo_m=p.vo_m,
                policy=cfg.tracks,
            )
        else:
            aircraft = with_vehicle(
                others, aircraft_traffic([own_state], now_ns=now, origin=origin)
            )
            tracks, table = track_traffic(
                list(reports.values()),
                aircraft=aircraft,
                now_ns=now,
                origin=origin,
                max_age_s=cfg.max_age_s,
                r_lat_m=p.r_lat_m,
                vo_m=p.vo_m,
                policy=cfg.tracks,
            )
            snapshot = Snapshot(aircraft, tracks)
        neighbours = IntentFlags(bus.intents, own_id=cfg.vehicle_id)
        received_cmd = bus.commands.get(cfg.vehicle_id)
        command = None if received_cmd is None else received_cmd.message
        if command is not None and command.valid_until_ns < now:
            command = None
        gcs_ok = cfg.follow_gcs and inp.gcs_alive and command is not None
        self.memory, own_decision = decide_own(
            self.memory, snapshot, cfg.vehicle_id, neighbours=neighbours, params=p
        )
        source = self._choose_source(now, gcs_ok, command, own_decision, events)
        decision = self._decision(now, source, own_decision, command, snapshot, table)
        publish.append(self._intent(own_state.stamp_ns, decision, source))
        self.last_decision = decision
        return TickOutput(decision=decision, publish=publish, events=events)

    # --------------------------------------------------------------------------------- helpers
    def _hold(self, now: int, publish: list[Outgoing], events: list[str]) -> TickOutput:
        """Rule 2: no fresh own report."""
        last = self.last_decision
        if (
            last is not None
            and self.last_own_ns is not None
            and (now - self.last_own_ns <= self.config.max_age_s * 1e9)
        ):
            decision = msgspec.structs.replace(last, now_ns=now)
        else:
            if last is not None and last.want_avoidance:
                events.append("own telemetry lost: avoidance released")
            decision = _idle(now)
        self.last_decision = decision
        return TickOutput(decision=decision, publish=publish, events=events)

    def _choose_source(
        self,
        now: int,
        gcs_ok: bool,
        command: Command | None,
        own: Decision,
        events: list[str],
    ) -> str:
        """Rule 5: follow the ground station or decide alone."""
        f = self.following
        if not gcs_ok:
            f.gcs_fresh_since_ns = None
            if f.source == "gcs":
                f.source = "own"
                events.append("ground station lost: own avoidance")
            return f.source
        assert command is not None
        if f.gcs_fresh_since_ns is None:
            f.gcs_fresh_since_ns = now
        f.last_command = command
        if f.source == "own":
            settled = now - f.gcs_fresh_since_ns >= self.config.takeover_hysteresis_s * 1e9
            keeps = not own.in_conflict or _same_manoeuvre(own, command)
            if settled and keeps:
                f.source = "gcs"
                events.append("following the ground station")
        if f.source == "gcs":
            # Keep the own memory where the ground station has it, so that a failover continues
            # the same manoeuvre (rule 5).
            self.memory = AircraftMemory(
                AvoidanceFlags(
                    command.violation,
                    command.evasion_h,
                    command.evasion_v,
                    command.bound_h,
                    command.bound_v,
                    command.sense,
                ),
                command.heading_rate_cmd_radps,
                command.pitch_cmd_rad,
                command.speed_cmd_mps,
            )
        return f.source

    def _decision(
        self,
        now: int,
        source: str,
        own: Decision,
        command: Command | None,
        snapshot: Snapshot,
        table: TrackTable,
    ) -> TickDecision:
        cfg = self.config
        if source == "gcs" and command is not None:
            in_conflict = command.in_conflict
            values = (
                command.course_rate_radps,
                command.fpa_rate_radps,
                command.accel_mps2,
                command.heading_rate_cmd_radps,
                command.pitch_cmd_rad,
                command.speed_cmd_mps,
                command.vel_setpoint_ned_mps,
                command.sense,
                command.bound_h,
                command.bound_v,
            )
            partners: tuple[int, ...] = ()
            track_ids: tuple[int, ...] = ()
        else:
            in_conflict = own.in_conflict
            e, n, u = own.velocity_setpoint_enu_mps
            values = (
                own.course_rate_radps,
                own.fpa_rate_radps,
                own.accel_mps2,
                own.heading_rate_cmd_radps,
                own.pitch_cmd_rad,
                own.speed_cmd_mps,
                (n, e, -u),
                own.flags.sense,
                own.flags.bound_h,
                own.flags.bound_v,
            )
            partners = own.conflict_vehicle_ids
            track_ids = tuple(table.source(t)[1] for t in own.conflict_track_ids)
        self.encounter, want = hold_step(
            self.encounter,
            now_ns=now,
            in_conflict=in_conflict,
            partners=partner_keys(own.conflict_vehicle_ids, own.conflict_track_ids, table),
            snapshot=snapshot,
            table=table,
            own_id=cfg.vehicle_id,
            clear_hysteresis_s=cfg.clear_hysteresis_s,
            dmax_m=cfg.avoidance.dmax_m,
        )
        self.encounter, setpoint = held_setpoint(
            self.encounter, in_conflict=in_conflict, want=want, setpoint_ned_mps=values[6]
        )
        return TickDecision(
            now_ns=now,
            source=source,
            in_conflict=in_conflict,
            want_avoidance=want,
            encounter_over=not want,
            course_rate_radps=float(values[0]),
            fpa_rate_radps=float(values[1]),
            accel_mps2=float(values[2]),
            heading_rate_cmd_radps=float(values[3]),
            pitch_cmd_rad=float(values[4]),
            speed_cmd_mps=float(values[5]),
            vel_setpoint_ned_mps=setpoint,
            sense=int(values[7]),
            bound_h=int(values[8]),
            bound_v=int(values[9]),
            conflict_vehicle_ids=tuple(int(v) for v in partners),
            conflict_track_ids=tuple(int(v) for v in track_ids),
            neighbours=len(snapshot.aircraft) - 1,
            tracks=len(snapshot.tracks),
        )

    def _intent(self, stamp_ns: int, d: TickDecision, source: str) -> Outgoing:
        f = self.memory.flags
        intent = self.encoder.stamp(
            Intent(
                vehicle_id=self.config.vehicle_id,
                stamp_ns=stamp_ns,
                in_conflict=d.in_conflict,
                conflict_vehicle_ids=d.conflict_vehicle_ids[:256],
                conflict_track_ids=d.conflict_track_ids[:256],
                sense=f.sense,
                bound_h=f.bound_h,
                bound_v=f.bound_v,
                violation=f.violation,
                evasion_h=f.evasion_h,
                evasion_v=f.evasion_v,
                following_gcs=source == "gcs",
            )
        )
        return Outgoing("intent", self.config.vehicle_id, msgspec.msgpack.encode(intent))


class IntentFlags(Mapping[int, AvoidanceFlags]):
    """The other aircraft's published flags, by vehicle id, built from their ``Intent`` on access.

    The core reads them only to coordinate a cluster whose senses it must recompute (most ticks
    never do), so a tick does not convert every intent of the fleet.
    """

    def __init__(self, intents: Mapping[int, Received[Intent]], *, own_id: int) -> None:
        self._intents = intents
        self._own_id = own_id

    def __getitem__(self, vehicle_id: int) -> AvoidanceFlags:
        if vehicle_id == self._own_id:
            raise KeyError(vehicle_id)
        m = self._intents[vehicle_id].message
        return AvoidanceFlags(m.violation, m.evasion_h, m.evasion_v, m.bound_h, m.bound_v, m.sense)

    def __iter__(self) -> Iterator[int]:
        return (vid for vid in self._intents if vid != self._own_id)

    def __len__(self) -> int:
        return len(self._intents) - (self._own_id in self._intents)


def _same_manoeuvre(own: Decision, command: Command) -> bool:
    """The ground station's command keeps the agent's manoeuvre (turn hand and sense)."""
    same_turn = math.copysign(1.0, own.course_rate_radps) == math.copysign(
        1.0, command.course_rate_radps
    )
    same_sense = own.flags.sense == command.sense or command.sense == 0 or own.flags.sense == 0
    return bool(command.in_conflict and same_turn and same_sense)


def _idle(now: int) -> TickDecision:
    return TickDecision(
        now_ns=now,
        source="none",
        in_conflict=False,
        want_avoidance=False,
        encounter_over=True,
        course_rate_radps=0.0,
        fpa_rate_radps=0.0,
        accel_mps2=0.0,
        heading_rate_cmd_radps=0.0,
        pitch_cmd_rad=0.0,
        speed_cmd_mps=0.0,
        vel_setpoint_ned_mps=(0.0, 0.0, 0.0),
        sense=0,
        bound_h=0,
        bound_v=0,
        conflict_vehicle_ids=(),
        conflict_track_ids=(),
        neighbours=0,
        tracks=0,
    )


CATEGORY = {
    "state": Category.STATE,
    "intent": Category.INTENT,
    "cmd": Category.CMD,
    "track": Category.TRACK,
}
