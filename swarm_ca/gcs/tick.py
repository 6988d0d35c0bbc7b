"""One ground-station decision tick without I/O: bus samples in, a command per aircraft out.

Times are UTC nanoseconds (``now_ns`` is the tick's decision time); units are in the names.
:class:`GcsCore` is fed a :class:`GcsTickInput` — every bus sample received since the last tick
and the latest telemetry of the aircraft bridged by the ground station's own MAVLink link — and
answers a :class:`GcsTickOutput`. The same inputs always give the same outputs.

Rules of a tick:

1. Bus samples go through the :class:`~swarm_ca.io.inbox.Inbox`: each is used, rejected with a
   reason, or superseded; the newest fresh message per key is held until it goes stale.
2. A bridged aircraft's telemetry becomes its ``VehicleState``, stamped with its own id (the
   ground station speaks for it on the bus) and published every tick; a bridged report older
   than ``max_age_s`` is not used, nor one whose state the bus would reject
   (``swarm_ca.io.messages.validate``: counted per reason in ``bridged_rejected`` and reported
   when that aircraft's reports turn bad).
3. The snapshot is every fresh state and track propagated to ``now_ns`` (``swarm_ca.io.world``:
   widened track volumes, echoes and duplicates of fleet aircraft suppressed).
4. One call of the core's fleet entry point (``swarm_ca.core.fleet_step``, with its spatial
   index and the production vertical coordination) decides for every aircraft at once.
5. Memory follows the authority: an aircraft whose agent reports (``Intent``) that it is *not*
   following the ground station is flying its own decisions, so its avoidance flags and latched
   sense are taken from that ``Intent`` before the step. A ground station that starts, or comes
   back, mid-encounter therefore continues the manoeuvres the agents are flying instead of
   reversing them.
6. Every commanded aircraft (``command_ids``, or every fresh one) gets one ``Command`` per tick,
   stamped at ``now_ns`` and valid until ``now_ns + command_validity_s``, carrying the avoidance
   memory so that an agent can take over without a jump.
7. A bridged aircraft's avoidance is wanted as the hold rule of :mod:`swarm_ca.io.encounter`
   says, and its hold flies the last command before it, latched at the hold's first tick
   (that module's rule 5); its :class:`VehicleCommand` goes to the ground station's link for
   that aircraft.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec
import numpy as np

from swarm_ca.core import FleetDecision, FleetMemory, Snapshot, Traffic, fleet_step
from swarm_ca.gcs.config import GcsConfig
from swarm_ca.io.capture import Outgoing, Sample
from swarm_ca.io.encounter import Encounter, held_setpoint, hold_step, partner_keys
from swarm_ca.io.inbox import Inbox
from swarm_ca.io.inbox import Snapshot as BusSnapshot
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import (
    SCHEMA_VERSION,
    Command,
    Encoder,
    Rejected,
    TimeLimits,
    VehicleState,
    validate,
)
from swarm_ca.io.world import Origin, TrackTable, build_snapshot

_MSGPACK = msgspec.msgpack.Encoder()


class BridgedReport(msgspec.Struct, frozen=True, kw_only=True):
    """A bridged aircraft's latest telemetry (WGS-84, MSL, NED), as the tick sees it."""

    vehicle_id: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: tuple[float, float, float]
    stamp_ns: int
    mode: str = ""


class GcsTickInput(msgspec.Struct, frozen=True, kw_only=True):
    """Everything one tick depends on."""

    now_ns: int
    samples: list[Sample]
    bridged: list[BridgedReport] = []


class VehicleCommand(msgspec.Struct, frozen=True, kw_only=True):
    """The ground station's decision for one aircraft (what its ``Command`` carries, and more)."""

    vehicle_id: int
    bridged: bool
    in_conflict: bool
    want_avoidance: bool
    """Bridged aircraft: rule 7. Others: their agent applies its own hold rule."""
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


@dataclass(frozen=True, slots=True)
class GcsTickOutput:
    """A tick's decisions, the messages to publish, and what the operator's view shows."""

    now_ns: int
    commands: dict[int, VehicleCommand]
    publish: list[Outgoing]
    events: list[str]
    snapshot: Snapshot
    table: TrackTable
    decision: FleetDecision | None
    bus: BusSnapshot
    memory_in: FleetMemory | None = None
    """The memory the step started from (what the view's cone bounds are computed with)."""


@dataclass(slots=True)
class GcsCore:
    """The ground station's state between ticks and the tick function (module rules 1-7)."""

    config: GcsConfig
    session: int
    inbox: Inbox = field(init=False)
    encoder: Encoder = field(init=False)
    memory: FleetMemory = field(default_factory=FleetMemory.empty)
    origin: Origin | None = None
    encounters: dict[int, Encounter] = field(default_factory=dict)
    in_conflict: frozenset[int] = frozenset()
    _bridged_encoders: dict[int, Encoder] = field(default_factory=dict)
    bridged_rejected: dict[str, int] = field(default_factory=dict)
    """Bridged reports not used because their state is invalid (rule 2), per reason."""
    _bridged_bad: set[int] = field(default_factory=set)

    def __post_init__(self) -> None:
        cfg = self.config
        self.inbox = Inbox(
            fleet=cfg.fleet,
            limits=TimeLimits(
                max_age_ns=round(cfg.max_age_s * 1e9), max_future_ns=round(cfg.max_future_s * 1e9)
            ),
        )
        self.encoder = Encoder(sender_id=cfg.gcs_id, session=self.session)
        self.origin = cfg.origin

    def tick(self, inp: GcsTickInput) -> GcsTickOutput:
        """One decision tick (module rules)."""
        cfg = self.config
        now = inp.now_ns
        for s in inp.samples:
            self.inbox.put(s.key, s.payload, recv_ns=s.recv_ns)
        bus = self.inbox.poll(now_ns=now)
        publish: list[Outgoing] = []
        events: list[str] = []

        states = {vid: r.message for vid, r in bus.states.items()}
        bridged_ids: set[int] = set()
        for b in inp.bridged:
            if abs(now - b.stamp_ns) > cfg.max_age_s * 1e9:
                continue
            state = self._bridged_state(b)
            try:
                validate(state, category=Category.STATE, key_id=b.vehicle_id)
            except Rejected as bad:
                reason = bad.reason.value
                self.bridged_rejected[reason] = self.bridged_rejected.get(reason, 0) + 1
                if b.vehicle_id not in self._bridged_bad:
                    self._bridged_bad.add(b.vehicle_id)
                    events.append(
                        f"bridged vehicle {b.vehicle_id}: report rejected ({reason}: "
                        f"{bad.detail}): not used"
                    )
                continue
            if b.vehicle_id in self._bridged_bad:
                self._bridged_bad.discard(b.vehicle_id)
                events.append(f"bridged vehicle {b.vehicle_id}: reports valid again")
            states[b.vehicle_id] = state
            bridged_ids.add(b.vehicle_id)
            publish.append(Outgoing("state", b.vehicle_id, msgspec.msgpack.encode(state)))
        if self.origin is None and states:
            first = states[min(states)]
            self.origin = Origin(first.lat_deg, first.lon_deg, first.alt_msl_m)
            events.append(
                f"origin set to vehicle {first.vehicle_id}'s position "
                f"{first.lat_deg:.6f}, {first.lon_deg:.6f}, {first.alt_msl_m:.1f} m"
            )
        if self.origin is None:
            empty = Snapshot(Traffic.empty(), Traffic.empty())
            return GcsTickOutput(now, {}, publish, events, empty, TrackTable((), (), 0), None, bus)

        p = cfg.avoidance
        snapshot, table = build_snapshot(
            states,
            {sid: r.message for sid, r in bus.tracks.items()},
            now_ns=now,
            origin=self.origin,
            max_age_s=cfg.max_age_s,
            r_lat_m=p.r_lat_m,
            vo_m=p.vo_m,
            policy=cfg.tracks,
        )
        ids = snapshot.aircraft.ids
        if ids.shape[0] == 0:
            return GcsTickOutput(now, {}, publish, events, snapshot, table, None, bus)
        memory_in = self._memory_for(ids, bus)
        self.memory, decision = fleet_step(memory_in, snapshot, p)

        commands: dict[int, VehicleCommand] = {}
        conflict_now: set[int] = set()
        valid_until = now + round(cfg.command_validity_s * 1e9)
        # Plain Python values once for all aircraft: per-aircraft numpy indexing would cost
        # more than the core's whole step at N = 1000 (benchmarks/bench_gcs.py).
        conflict_l = decision.in_conflict.tolist()
        course_l = decision.course_rate_radps.tolist()
        fpa_l = decision.fpa_rate_radps.tolist()
        accel_l = decision.accel_mps2.tolist()
        kestrel_l = decision.kestrel.tolist()
        setpoint_l = decision.velocity_setpoint_enu_mps.tolist()
        flags_l = decision.flags.tolist()
        coop: dict[int, list[int]] = {}
        tracked: dict[int, list[int]] = {}
        for row, pid, kind in zip(
            decision.partner_owner.tolist(),
            decision.partner_id.tolist(),
            decision.partner_kind.tolist(),
            strict=True,
        ):
            (coop if kind == 0 else tracked).setdefault(row, []).append(pid)
        header = {"schema": SCHEMA_VERSION, "sender_id": cfg.gcs_id, "session": self.session}
        seq = self.encoder.take_seqs(len(ids))
        for row, vid in enumerate(ids.tolist()):
            if cfg.command_ids and vid not in cfg.command_ids:
                continue
            in_conflict = conflict_l[row]
            partners_v = tuple(coop.get(row, ()))
            partners_t = tuple(tracked.get(row, ()))
            if in_conflict:
                conflict_now.add(vid)
            want, over = in_conflict, not in_conflict
            e, n, u = setpoint_l[row]
            setpoint_ned = (n, e, -u)
            if vid in bridged_ids:
                enc, want = hold_step(
                    self.encounters.get(vid, Encounter()),
                    now_ns=now,
                    in_conflict=in_conflict,
                    partners=partner_keys(partners_v, partners_t, table),
                    snapshot=snapshot,
                    table=table,
                    own_id=vid,
                    clear_hysteresis_s=cfg.clear_hysteresis_s,
                    dmax_m=p.dmax_m,
                )
                enc, setpoint_ned = held_setpoint(
                    enc, in_conflict=in_conflict, want=want, setpoint_ned_mps=setpoint_ned
                )
                self.encounters[vid] = enc
                over = not want
            heading_rate, pitch, speed = kestrel_l[row]
            violation, evasion_h, evasion_v, bound_h, bound_v, sense = flags_l[row]
            commands[vid] = VehicleCommand(
                vehicle_id=vid,
                bridged=vid in bridged_ids,
                in_conflict=in_conflict,
                want_avoidance=want,
                encounter_over=over,
                course_rate_radps=course_l[row],
                fpa_rate_radps=fpa_l[row],
                accel_mps2=accel_l[row],
                heading_rate_cmd_radps=heading_rate,
                pitch_cmd_rad=pitch,
                speed_cmd_mps=speed,
                vel_setpoint_ned_mps=setpoint_ned,
                sense=sense,
                bound_h=bound_h,
                bound_v=bound_v,
                conflict_vehicle_ids=partners_v,
                conflict_track_ids=tuple(table.source(t)[1] for t in partners_t),
            )
            cmd = Command(
                **header,
                seq=seq + row,
                vehicle_id=vid,
                stamp_ns=now,
                valid_until_ns=valid_until,
                in_conflict=in_conflict,
                course_rate_radps=course_l[row],
                fpa_rate_radps=fpa_l[row],
                accel_mps2=accel_l[row],
                heading_rate_cmd_radps=heading_rate,
                pitch_cmd_rad=pitch,
                speed_cmd_mps=speed,
                vel_setpoint_ned_mps=setpoint_ned,
                sense=sense,
                bound_h=bound_h,
                bound_v=bound_v,
                violation=violation,
                evasion_h=evasion_h,
                evasion_v=evasion_v,
            )
            publish.append(Outgoing("cmd", vid, _MSGPACK.encode(cmd)))
        for vid in sorted(conflict_now - self.in_conflict):
            partners = commands[vid].conflict_vehicle_ids + commands[vid].conflict_track_ids
            events.append(f"vehicle {vid}: conflict with {list(partners)}")
        for vid in sorted(self.in_conflict - conflict_now):
            events.append(f"vehicle {vid}: conflict cleared")
        self.in_conflict = frozenset(conflict_now)
        for vid in list(self.encounters):
            if vid not in bridged_ids:
                del self.encounters[vid]
        if decision.degenerate:
            events.append(f"{decision.degenerate} non-finite command(s) replaced by zero")
        return GcsTickOutput(
            now, commands, publish, events, snapshot, table, decision, bus, memory_in
        )

    # --------------------------------------------------------------------------------- helpers
    def _bridged_state(self, b: BridgedReport) -> VehicleState:
        enc = self._bridged_encoders.get(b.vehicle_id)
        if enc is None:
            # Each bridged aircraft is one publisher on its state key: its own session nonce,
            # derived from the ground station's so that a tick sequence is reproducible.
            nonce = (self.session + b.vehicle_id) % (2**63 - 1) + 1
            enc = self._bridged_encoders[b.vehicle_id] = Encoder(
                sender_id=b.vehicle_id, session=nonce
            )
        enc_state = self.encounters.get(b.vehicle_id)
        return enc.stamp(
            VehicleState(
                vehicle_id=b.vehicle_id,
                lat_deg=float(b.lat_deg),
                lon_deg=float(b.lon_deg),
                alt_msl_m=float(b.alt_msl_m),
                vel_ned_mps=(
                    float(b.vel_ned_mps[0]),
                    float(b.vel_ned_mps[1]),
                    float(b.vel_ned_mps[2]),
                ),
                stamp_ns=int(b.stamp_ns),
                mode=b.mode[:32],
                in_avoidance=bool(enc_state is not None and enc_state.active),
            )
        )

    def _memory_for(self, ids: np.ndarray, bus: BusSnapshot) -> FleetMemory:
        """The step's memory: ours, except where an agent flies its own decisions (rule 5)."""
        flags, kestrel = self.memory.aligned(ids)
        for row, vid in enumerate(ids.tolist()):
            received = bus.intents.get(vid)
            if received is None or received.message.following_gcs:
                continue
            i = received.message
            adopted = np.array(
                [i.violation, i.evasion_h, i.evasion_v, i.bound_h, i.bound_v, i.sense],
                dtype=np.int64,
            )
            if not np.array_equal(adopted, flags[row]):
                flags[row] = adopted
                kestrel[row] = np.nan
        return FleetMemory(ids, flags, kestrel)
