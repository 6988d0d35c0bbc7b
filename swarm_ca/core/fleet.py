"""Production avoidance: one step for a whole fleet, or for one own-ship (local ENU, SI, rad).

Two entry points share every line of the decision:

- :func:`fleet_step` (centralised, the thesis's own set-up): every cooperative aircraft of a
  snapshot decides in one vectorised call, pairs found with a spatial index;
- :func:`decide_own` (decentralised): one own-ship decides from the same snapshot and what it
  knows of its neighbours' latched flags (their ``Intent`` messages).

Both run :func:`swarm_ca.core.avoidance.decide` with every correction on, the DMAX gate of
CORRECTIONS K4, the production vertical coordination (:mod:`swarm_ca.core.coordination`), the
command limits, and the Kestrel and velocity-vector setpoint forms (Smith 2009, Eqs. (8)-(10)).
On the same snapshot and memories they agree: :func:`decide_own` gives :func:`fleet_step`'s
commands whenever the neighbour flags it is given are the fleet's, and on a tick where nothing
is latched yet also when none are given (its neighbours are then evaluated from fresh memory).

Rules of the production step, after rules 1-6 of :mod:`swarm_ca.core.avoidance` (each one
off in :meth:`~swarm_ca.core.params.AvoidanceParams.options_off`, which is the corrected
algorithm):

7. DMAX gate (CORRECTIONS K4): a decision stands only if some intruder in both conflict lists
   is closer than DMAX; otherwise the own-ship is clear and its flags are reset.
8. Escape (``escape_rule``). An own-ship inside some intruder's protected volume (rule 1's
   violation), or on a collision course that no heading escapes (both planes in conflict
   without a usable cone: O2, K7, K15, typically a slow own-ship against a fast intruder),
   flies the range-opening manoeuvre of :func:`~swarm_ca.core.safeguards.escape_rates` from
   the intruder it is deepest inside, else the nearest blocking one: course toward the bearing
   away from it, flight-path angle toward its latched sense (away vertically without one, climb
   when level), speed held. It is then in conflict with every such intruder (its partners; the
   cooperative ones join its coordination cluster). The thesis commands nothing there; with an
   uncertain track, whose estimate falls inside the widened volume exactly at the closest
   approach, the avoidance stopped when it mattered most.
9. Latch hold (``latch_hold_margin``). A guidance bound or a vertical sense that rules 5-7
   would release is kept while some intruder inside DMAX is predicted, at constant velocities,
   to come horizontally within (1 + margin) times its R, or while nothing is in sight (a track
   that drops out for a scan is no evidence that the encounter is over). Only the choices are
   held, not the evasion flags: conflict still needs rule 5, and an aircraft that holds but is
   not in conflict takes no part in coordination; when its conflict resumes it flies the held
   bound and sense (production coordination rule 5). Vertical separation does not release a
   hold: it is what the held sense is building. Noise makes the conflict flicker, and every gap
   re-chose bound and sense from noisy rates: reversals of the turn and of the climb.
10. Path speed rule (``path_speed_rule``). While some intruder inside DMAX, flying on, would
    enter the protected volume about the own-ship's current position, an own-ship in conflict
    is not slowed (a negative along-track command becomes zero). The own velocities that
    collide with such an intruder form a convex set (its velocity plus the cone of relative
    velocities that enter the volume) holding the current velocity and, since its path crosses
    the own position, zero: every slower velocity on the same course collides as well. Slowing
    cannot resolve the conflict, and once the own speed is below the distance from zero to the
    set's boundary (the intruder's speed times R / r head-on, less otherwise) no heading does:
    the cone becomes the full circle and rule 5 has nothing to steer on (6.5 m/s against 14 m/s
    head-on at 58 m with R = 40 m). Slowing stays allowed when the intruder's path misses the
    own position (letting a crossing intruder pass ahead).

11. Clear margin (``clear_margin``). An own-ship that comes with a latched bound or sense (it
    is in an encounter) evaluates its intruders' protected volumes grown by (1 + margin), R and
    VO alike, before rules 1-10; rule 9 still measures with R. Its conflict starts at the
    volume and ends only clear of the grown one. The thesis ends it at the cone's edge, so the
    velocity then held passes exactly R away: every tick of delay, every manoeuvre of a
    neighbour and every sample of noise takes that from the miss distance, and the conflict
    flickers on the edge. Measured: the production thesis scenarios miss by 37-38 m instead
    of 30-31 m; in the Monte-Carlo batch of ``bench_sim.py`` the return to the route after the
    hold rule no longer turns avoided encounters into losses of separation (README
    "Benchmarks" for the figures and the price in route deviation).
12. Integrator hold (``integrator_hold``). The Kestrel pitch and speed commands integrate the
    flight-path-angle rate and the acceleration while in conflict (Eqs. (9)-(10)); out of
    conflict the thesis re-initialises them from the reported flight-path angle and speed. An
    own-ship whose bound or sense is still latched (rule 9) keeps their values instead: behind
    noisy or gusty telemetry a single tick out of conflict restarted the climb of the latched
    sense from a momentary descent, and the aircraft descended for seconds into the
    neighbour whose sense was the opposite.

Rules 8-11 need no memory beyond the flags, rule 12 none beyond the flags and the Kestrel
triple: the ground station and the agents reproduce them from the same snapshot, the flags
published in ``Intent`` and their own memory.

Degenerate inputs have finite answers: an own-ship slower than ``min_speed_mps`` is evaluated
at that speed along its course; an intruder slower than ``stationary_speed_mps`` is a static
obstacle; coincident positions are a loss of separation (no cone; rule 8 escapes vertically).
A command that still came out non-finite is replaced by zero and counted in
``FleetDecision.degenerate``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm_ca.core.arrays import clip_abs, columns
from swarm_ca.core.avoidance import Decisions, GuidanceOptions, OwnFlags, decide
from swarm_ca.core.coordination import coordinate_vertical
from swarm_ca.core.corrections import CORRECTED
from swarm_ca.core.params import AvoidanceParams
from swarm_ca.core.planes import PairKinematics
from swarm_ca.core.safeguards import depth_inside, enters_cylinder, escape_rates, velocity_enu
from swarm_ca.core.spatial import pairs_within

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

MAX_VEHICLE_ID = 2**32 - 1


# ----------------------------------------------------------------------------------- records
@dataclass(frozen=True, slots=True)
class Traffic:
    """Kinematic states of n vehicles, one row each, sorted by id (frame: x east, y north, z up).

    ``course_rad`` is alpha, counter-clockwise from east; ``fpa_rad`` the flight-path angle, up
    positive. ``r_lat_m``/``vo_m`` are per-vehicle protected volumes (None: the parameters').
    Build with :meth:`create`, which validates.
    """

    ids: IntArray
    pos_enu_m: FloatArray
    speed_mps: FloatArray
    course_rad: FloatArray
    fpa_rad: FloatArray
    accel_mps2: FloatArray
    course_rate_radps: FloatArray
    fpa_rate_radps: FloatArray
    r_lat_m: FloatArray | None = None
    vo_m: FloatArray | None = None

    @staticmethod
    def create(
        ids: ArrayLike,
        pos_enu_m: ArrayLike,
        speed_mps: ArrayLike,
        course_rad: ArrayLike,
        fpa_rad: ArrayLike = 0.0,
        accel_mps2: ArrayLike = 0.0,
        course_rate_radps: ArrayLike = 0.0,
        fpa_rate_radps: ArrayLike = 0.0,
        *,
        r_lat_m: ArrayLike | None = None,
        vo_m: ArrayLike | None = None,
    ) -> Traffic:
        """Validated traffic, sorted by id; scalars broadcast to every vehicle.

        Raises
        ------
        ValueError
            On wrong shapes, non-finite values, negative speeds, non-positive protected volumes,
            or ids that are not unique integers in 1..2**32-1.
        """
        id_arr = np.asarray(ids)
        if id_arr.ndim != 1:
            raise ValueError(f"ids must be a 1-D array, got shape {id_arr.shape}")
        n = id_arr.shape[0]
        if n and not np.issubdtype(id_arr.dtype, np.integer):
            raise ValueError("ids must be integers")
        id_arr = id_arr.astype(np.int64)
        if n and (id_arr.min() < 1 or id_arr.max() > MAX_VEHICLE_ID):
            raise ValueError("ids must be in 1..2**32-1 (uint32, 0 is reserved)")
        order = np.argsort(id_arr, kind="stable")
        if n > 1 and not (np.diff(id_arr[order]) > 0).all():
            raise ValueError("ids must be unique")
        pos = np.asarray(pos_enu_m, dtype=np.float64)
        if pos.shape != (n, 3):
            raise ValueError(f"pos_enu_m must have shape ({n}, 3), got {pos.shape}")

        def col(name: str, v: ArrayLike) -> FloatArray:
            a = np.asarray(v, dtype=np.float64)
            if a.ndim == 0:
                a = np.full(n, float(a))
            if a.shape != (n,):
                raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
            if not np.isfinite(a).all():
                raise ValueError(f"{name} must be finite")
            return a

        if not np.isfinite(pos).all():
            raise ValueError("pos_enu_m must be finite")
        speed = col("speed_mps", speed_mps)
        if (speed < 0.0).any():
            raise ValueError("speed_mps must be >= 0")
        r_lat = None if r_lat_m is None else col("r_lat_m", r_lat_m)
        vo = None if vo_m is None else col("vo_m", vo_m)
        for name, arr in (("r_lat_m", r_lat), ("vo_m", vo)):
            if arr is not None and (arr <= 0.0).any():
                raise ValueError(f"{name} must be > 0")
        return Traffic(
            ids=id_arr[order],
            pos_enu_m=pos[order],
            speed_mps=speed[order],
            course_rad=col("course_rad", course_rad)[order],
            fpa_rad=col("fpa_rad", fpa_rad)[order],
            accel_mps2=col("accel_mps2", accel_mps2)[order],
            course_rate_radps=col("course_rate_radps", course_rate_radps)[order],
            fpa_rate_radps=col("fpa_rate_radps", fpa_rate_radps)[order],
            r_lat_m=None if r_lat is None else r_lat[order],
            vo_m=None if vo is None else vo[order],
        )

    @staticmethod
    def empty() -> Traffic:
        """No vehicles (one constant: its arrays have no element to change)."""
        return _NO_TRAFFIC

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def index_of(self, vehicle_id: int) -> int:
        """Row of ``vehicle_id``; ValueError if absent."""
        k = int(np.searchsorted(self.ids, vehicle_id))
        if k >= len(self) or int(self.ids[k]) != vehicle_id:
            raise ValueError(f"vehicle {vehicle_id} is not in the traffic")
        return k


_NO_TRAFFIC = Traffic.create(np.zeros(0, dtype=np.int64), np.zeros((0, 3)), [], [])


@dataclass(frozen=True, slots=True)
class Snapshot:
    """Everything one decision sees: cooperative aircraft and non-cooperative tracks."""

    aircraft: Traffic
    tracks: Traffic

    @staticmethod
    def of(aircraft: Traffic, tracks: Traffic | None = None) -> Snapshot:
        """A snapshot; no tracks by default."""
        return Snapshot(aircraft, Traffic.empty() if tracks is None else tracks)


@dataclass(frozen=True, slots=True)
class AvoidanceFlags:
    """An aircraft's discrete between-tick memory (the thesis's persistent flags) and its sense.

    This is what a decentralised agent publishes in its ``Intent`` so that neighbours can
    evaluate it as the ground station would.
    """

    violation: int = 0
    evasion_h: int = 0
    evasion_v: int = 0
    bound_h: int = 0
    bound_v: int = 0
    sense: int = 0
    """Latched vertical sense: +1 climb, -1 descend, 0 none."""

    def as_tuple(self) -> tuple[int, int, int, int, int, int]:
        """The fields in order (a memory row)."""
        return (
            self.violation,
            self.evasion_h,
            self.evasion_v,
            self.bound_h,
            self.bound_v,
            self.sense,
        )


@dataclass(frozen=True, slots=True)
class AircraftMemory:
    """One aircraft's between-tick memory: flags and the integrated Kestrel commands.

    ``None`` integrators are initialised from the aircraft's state on its first decision.
    """

    flags: AvoidanceFlags = AvoidanceFlags()
    heading_rate_cmd_radps: float | None = None
    pitch_cmd_rad: float | None = None
    speed_cmd_mps: float | None = None


@dataclass(frozen=True, slots=True)
class FleetMemory:
    """Between-tick memory of a fleet, as arrays aligned with ``ids`` (sorted)."""

    ids: IntArray
    flags: IntArray
    """Shape (n, 6): violation, evasion_h, evasion_v, bound_h, bound_v, sense."""
    kestrel: FloatArray
    """Shape (n, 3): heading-rate, pitch and speed commands (NaN: not initialised)."""

    def __post_init__(self) -> None:
        n = self.ids.shape[0]
        if self.ids.ndim != 1 or self.flags.shape != (n, 6) or self.kestrel.shape != (n, 3):
            raise ValueError("FleetMemory: ids (n,), flags (n, 6) and kestrel (n, 3) expected")
        if n > 1 and not np.all(np.diff(self.ids) > 0):
            raise ValueError("FleetMemory: ids must be strictly increasing (sorted, unique)")

    @staticmethod
    def empty() -> FleetMemory:
        """A new encounter for everyone."""
        return FleetMemory(np.zeros(0, np.int64), np.zeros((0, 6), np.int64), np.zeros((0, 3)))

    def aligned(self, ids: IntArray) -> tuple[IntArray, FloatArray]:
        """Flags and Kestrel integrators for ``ids`` (fresh where unknown)."""
        flags = np.zeros((ids.shape[0], 6), dtype=np.int64)
        kestrel = np.full((ids.shape[0], 3), np.nan)
        if self.ids.shape[0] and ids.shape[0]:
            k = np.minimum(np.searchsorted(self.ids, ids), self.ids.shape[0] - 1)
            hit = self.ids[k] == ids
            flags[hit] = self.flags[k[hit]]
            kestrel[hit] = self.kestrel[k[hit]]
        return flags, kestrel

    def get(self, vehicle_id: int) -> AircraftMemory:
        """One aircraft's memory (fresh if unknown)."""
        flags, kestrel = self.aligned(np.array([vehicle_id], dtype=np.int64))
        return _memory_from_rows(flags[0], kestrel[0])


def _memory_from_rows(flags: IntArray, kestrel: FloatArray) -> AircraftMemory:
    f = AvoidanceFlags(*(int(v) for v in flags))
    k = [None if not np.isfinite(v) else float(v) for v in kestrel]
    return AircraftMemory(f, k[0], k[1], k[2])


def flag_row(f: AvoidanceFlags) -> IntArray:
    """The memory row of published flags (violation, evasions, bounds, sense)."""
    return np.array(f.as_tuple(), dtype=np.int64)


def _engaged(flags: IntArray) -> BoolArray:
    """Per flag row: a bound or the sense is latched, i.e. the aircraft is in an encounter."""
    engaged: BoolArray = (flags[:, 3] != 0) | (flags[:, 4] != 0) | (flags[:, 5] != 0)
    return engaged


@dataclass(frozen=True, slots=True)
class Decision:
    """One aircraft's avoidance decision (commands after coordination and limits)."""

    vehicle_id: int
    in_conflict: bool
    violation: bool
    course_rate_radps: float
    """Turn-rate command, counter-clockwise positive (alpha_dot_c, Eq. (5))."""
    fpa_rate_radps: float
    accel_mps2: float
    heading_rate_cmd_radps: float
    """Kestrel turn rate psi_dot_c = -alpha_dot_c, clockwise positive (Eq. (8))."""
    pitch_cmd_rad: float
    """Kestrel pitch, the integrated flight-path-angle rate (Eq. (10))."""
    speed_cmd_mps: float
    """Kestrel airspeed, the integrated acceleration (Eq. (9))."""
    velocity_setpoint_enu_mps: tuple[float, float, float]
    flags: AvoidanceFlags
    conflict_vehicle_ids: tuple[int, ...]
    conflict_track_ids: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class FleetDecision:
    """Decisions of every aircraft of a snapshot (arrays aligned with ``ids``)."""

    ids: IntArray
    in_conflict: BoolArray
    violation: BoolArray
    course_rate_radps: FloatArray
    fpa_rate_radps: FloatArray
    accel_mps2: FloatArray
    kestrel: FloatArray
    velocity_setpoint_enu_mps: FloatArray
    flags: IntArray
    partner_owner: IntArray
    """Conflict partners as rows: owner index, partner id, partner kind (0 aircraft, 1 track)."""
    partner_id: IntArray
    partner_kind: IntArray
    degenerate: int
    """Commands that came out non-finite and were replaced by zero (should stay 0)."""

    def index_of(self, vehicle_id: int) -> int:
        """Row of ``vehicle_id``."""
        k = int(np.searchsorted(self.ids, vehicle_id))
        if k >= self.ids.shape[0] or int(self.ids[k]) != vehicle_id:
            raise ValueError(f"vehicle {vehicle_id} is not in the decision")
        return k

    def for_vehicle(self, vehicle_id: int) -> Decision:
        """One aircraft's decision as a record."""
        i = self.index_of(vehicle_id)
        mine = self.partner_owner == i
        coop = tuple(int(v) for v in self.partner_id[mine & (self.partner_kind == 0)])
        trk = tuple(int(v) for v in self.partner_id[mine & (self.partner_kind == 1)])
        k = self.kestrel[i]
        v = self.velocity_setpoint_enu_mps[i]
        return Decision(
            vehicle_id=vehicle_id,
            in_conflict=bool(self.in_conflict[i]),
            violation=bool(self.violation[i]),
            course_rate_radps=float(self.course_rate_radps[i]),
            fpa_rate_radps=float(self.fpa_rate_radps[i]),
            accel_mps2=float(self.accel_mps2[i]),
            heading_rate_cmd_radps=float(k[0]),
            pitch_cmd_rad=float(k[1]),
            speed_cmd_mps=float(k[2]),
            velocity_setpoint_enu_mps=(float(v[0]), float(v[1]), float(v[2])),
            flags=AvoidanceFlags(*(int(x) for x in self.flags[i])),
            conflict_vehicle_ids=coop,
            conflict_track_ids=trk,
        )


# ----------------------------------------------------------------------------------- core
@dataclass(frozen=True, slots=True)
class Evaluation:
    """Decisions of some own-ships (rows ``own`` of the snapshot), before coordination.

    ``decisions`` is the core's output before the DMAX gate; the other fields are after it.
    Pair arrays describe each own-ship's intruders: ``pair_seg`` indexes ``own``,
    ``pair_kind`` is 0 for an aircraft and 1 for a track, ``pair_target`` its row.
    """

    own: IntArray
    decisions: Decisions
    conflict: BoolArray
    course_rate: FloatArray
    fpa_rate: FloatArray
    accel: FloatArray
    flags: IntArray
    pair_seg: IntArray
    pair_kind: IntArray
    pair_target: IntArray
    listed: BoolArray
    hold: BoolArray
    """Per own-ship: rule 9 holds its latched choices (its sense is kept if it is not in
    conflict)."""


def _guidance(params: AvoidanceParams) -> GuidanceOptions:
    return GuidanceOptions(
        nav_gain=params.nav_gain,
        tie_rel_tol=params.tie_rel_tol if params.tie_rule else None,
        hand_rel_tol=params.hand_rel_tol,
        skip_clear=True,
        screen_range_m=params.dmax_m,
        gate_screen=params.gate_screen,
    )


def evaluate(snap: Snapshot, own: IntArray, flags: IntArray, params: AvoidanceParams) -> Evaluation:
    """Decisions of the aircraft at rows ``own``, before coordination.

    Parameters
    ----------
    snap : Snapshot
    own : ndarray of int, shape (k,)
        Rows of ``snap.aircraft`` that decide.
    flags : ndarray of int, shape (k, 6)
        Their flags (``AvoidanceFlags`` fields in order) from the previous decision.
    params : AvoidanceParams

    Returns
    -------
    Evaluation
    """
    ac, tr = snap.aircraft, snap.tracks
    n_own = own.shape[0]
    n_ac = len(ac)
    own_pos = ac.pos_enu_m[own]
    ci, cj = pairs_within(own_pos, ac.pos_enu_m, params.prune_radius_m)
    mask = cj != own[ci]
    ti, tj = pairs_within(own_pos, tr.pos_enu_m, params.prune_radius_m)
    # Each own-ship's intruders: aircraft by id, then tracks by id (rows are sorted by id), on
    # one integer key (aircraft rows 0..n_ac-1, track rows after them).
    n_all = n_ac + len(tr)
    key = np.concatenate((ci[mask] * n_all + cj[mask], ti * n_all + n_ac + tj))
    key.sort()
    seg = key // n_all
    combined = key % n_all
    kind = (combined >= n_ac).astype(np.int64)
    target = np.where(kind == 0, combined, combined - n_ac)
    row = own[seg]

    def pick(a_ac: FloatArray, a_tr: FloatArray) -> FloatArray:
        return np.asarray(np.concatenate((a_ac, a_tr))[combined], dtype=np.float64)

    def vol(traffic: Traffic, attr: str, default: float) -> FloatArray:
        v = getattr(traffic, attr)
        return np.full(len(traffic), default) if v is None else np.asarray(v)

    def volume(attr: str, default: float) -> FloatArray:
        """Per pair: the intruder's volume dimension, the default where its traffic has none."""
        if getattr(ac, attr) is None and getattr(tr, attr) is None:
            return np.full(combined.shape[0], default)
        return pick(vol(ac, attr, default), vol(tr, attr, default))

    own_speed = ac.speed_mps[row]
    own_fpa = ac.fpa_rad[row]
    speed = pick(ac.speed_mps, tr.speed_mps)
    accel = pick(ac.accel_mps2, tr.accel_mps2)
    course_rate = pick(ac.course_rate_radps, tr.course_rate_radps)
    fpa_rate = pick(ac.fpa_rate_radps, tr.fpa_rate_radps)
    fpa = pick(ac.fpa_rad, tr.fpa_rad)
    if params.min_speed_rule:
        own_speed = np.maximum(own_speed, params.min_speed_mps)
        own_fpa = clip_abs(own_fpa, params.max_abs_fpa_rad)
        fpa = clip_abs(fpa, params.max_abs_fpa_rad)
        static = speed < params.stationary_speed_mps
        speed = np.where(static, 0.0, speed)
        accel = np.where(static, 0.0, accel)
        course_rate = np.where(static, 0.0, course_rate)
        fpa_rate = np.where(static, 0.0, fpa_rate)
    pos = np.concatenate((ac.pos_enu_m, tr.pos_enu_m))[combined]
    r_lat = volume("r_lat_m", params.r_lat_m)
    vo = volume("vo_m", params.vo_m)
    base_r_lat = r_lat
    if params.clear_margin is not None:
        # Rule 11: an own-ship with latched choices is in an encounter; it leaves conflict only
        # clear of the grown volumes.
        engaged = _engaged(flags)
        if engaged.any():
            grow = np.where(engaged[seg], 1.0 + params.clear_margin, 1.0)
            r_lat = r_lat * grow
            vo = vo * grow
    kin = PairKinematics(
        own_x_m=ac.pos_enu_m[row, 0],
        own_y_m=ac.pos_enu_m[row, 1],
        own_z_m=ac.pos_enu_m[row, 2],
        own_speed_mps=own_speed,
        own_accel_mps2=ac.accel_mps2[row],
        own_course_rad=ac.course_rad[row],
        own_fpa_rad=own_fpa,
        x_m=pos[:, 0],
        y_m=pos[:, 1],
        z_m=pos[:, 2],
        speed_mps=speed,
        accel_mps2=accel,
        course_rad=pick(ac.course_rad, tr.course_rad),
        fpa_rad=fpa,
        course_rate_radps=course_rate,
        fpa_rate_radps=fpa_rate,
        r_lat_m=r_lat,
        vo_m=vo,
    )
    own_flags = OwnFlags(*flags[:, :5].T.copy())
    d = decide(kin, seg, n_own, own_flags, CORRECTED, _guidance(params))

    # Rule 7, the DMAX gate (CORRECTIONS K4): keep the command iff some intruder in both
    # conflict lists is closer than DMAX.
    inside_dmax = d.geometry.range_m < params.dmax_m
    close = d.listed_h & d.listed_v & inside_dmax
    gate = np.bincount(seg[close], minlength=n_own) > 0
    conflict = d.conflict & gate
    gated = d.conflict & ~gate
    new_flags = columns(
        d.violation, d.evasion_h, d.evasion_v, d.bound_h, d.bound_v, np.zeros(n_own, np.int64)
    )
    new_flags[gated] = 0
    listed = (d.listed_h | d.listed_v) & conflict[seg]
    zero = np.zeros(n_own)
    course_rate = np.where(conflict, d.course_rate_radps, zero)
    fpa_rate = np.where(conflict, d.fpa_rate_radps, zero)
    accel = np.where(conflict, d.accel_mps2, zero)
    out = _safeguards(
        _Commands(
            conflict, course_rate, fpa_rate, accel, new_flags, listed, np.zeros(n_own, np.bool_)
        ),
        kin,
        seg,
        d,
        inside_dmax,
        flags,
        params,
        base_r_lat,
    )
    return Evaluation(
        own=own,
        decisions=d,
        conflict=out.conflict,
        course_rate=out.course_rate,
        fpa_rate=out.fpa_rate,
        accel=out.accel,
        flags=out.flags,
        pair_seg=seg,
        pair_kind=kind,
        pair_target=target,
        listed=out.listed,
        hold=out.hold,
    )


@dataclass(slots=True)
class _Commands:
    """One evaluation's per-own-ship outputs while the production rules 8-10 amend them."""

    conflict: BoolArray
    course_rate: FloatArray
    fpa_rate: FloatArray
    accel: FloatArray
    flags: IntArray
    listed: BoolArray
    hold: BoolArray


def _safeguards(
    out: _Commands,
    kin: PairKinematics,
    seg: IntArray,
    d: Decisions,
    inside_dmax: BoolArray,
    flags_in: IntArray,
    params: AvoidanceParams,
    r_lat_m: FloatArray,
) -> _Commands:
    """Rules 8-10 of the module (each off when its parameter is), on the own-ships they concern.

    ``kin`` holds the pair kinematics as evaluated (angles as given: only ``decide`` wraps its
    copy; volumes grown by rule 11), ``inside_dmax`` which pairs are closer than DMAX,
    ``flags_in`` the flags the own-ships came with, ``r_lat_m`` each pair's R before rule 11
    (rule 9's measure); ``out`` holds the decision after the DMAX gate and is updated in place.
    """
    n_own = out.conflict.shape[0]

    def rel_pos(rows: IntArray) -> FloatArray:
        return columns(
            kin.x_m[rows] - kin.own_x_m[rows],
            kin.y_m[rows] - kin.own_y_m[rows],
            kin.z_m[rows] - kin.own_z_m[rows],
        )

    def intruder_vel(rows: IntArray) -> FloatArray:
        return velocity_enu(kin.speed_mps[rows], kin.course_rad[rows], kin.fpa_rad[rows])

    if params.escape_rule:
        # Rule 8: inside a protected volume, or where no heading escapes in either plane, open
        # the range instead of commanding nothing.
        inside = d.geometry.violation
        blocked = d.horizontal.plane_conflict & d.vertical.plane_conflict & inside_dmax
        blocked &= ~out.conflict[seg]
        candidate = (inside | blocked).nonzero()[0]
        if candidate.size:
            # The intruder the own-ship is deepest inside, else the nearest blocking one.
            priority = np.where(
                inside[candidate],
                2.0 + depth_inside(rel_pos(candidate), kin.r_lat_m[candidate], kin.vo_m[candidate]),
                1.0 - d.geometry.range_m[candidate] / params.dmax_m,
            )
            cseg = seg[candidate]
            order = np.lexsort((-priority, cseg))
            first = np.concatenate(([True], cseg[order][1:] != cseg[order][:-1]))
            pick = candidate[order[first]]
            escaping = np.zeros(n_own, dtype=np.bool_)
            escaping[seg[pick]] = True
            course, fpa, _ = escape_rates(
                rel_pos(pick),
                kin.own_course_rad[pick],
                kin.own_fpa_rad[pick],
                flags_in[seg[pick], 5],
                fpa_target_rad=params.escape_fpa_rad,
                time_constant_s=params.setpoint_lead_s,
            )
            out.conflict = out.conflict | escaping
            out.course_rate[seg[pick]] = course
            out.fpa_rate[seg[pick]] = fpa
            out.accel[seg[pick]] = 0.0
            out.listed[candidate] = True
    if params.latch_hold_margin is not None:
        # Rule 9: latched choices outlast a gap in the conflict while an intruder still threatens,
        # or nothing is in sight (a track that drops out for a scan or two).
        hold = out.hold
        hold[np.bincount(seg, minlength=n_own) == 0] = True
        released = (
            ((flags_in[:, 3] != 0) & (out.flags[:, 3] == 0))
            | ((flags_in[:, 4] != 0) & (out.flags[:, 4] == 0))
            | ((flags_in[:, 5] != 0) & ~out.conflict)
        )
        rows = (released[seg] & inside_dmax).nonzero()[0]
        if rows.size:
            own_vel = velocity_enu(
                kin.own_speed_mps[rows], kin.own_course_rad[rows], kin.own_fpa_rad[rows]
            )
            grow = 1.0 + params.latch_hold_margin
            # Horizontal threat only: the vertical separation that the held sense builds must
            # not be what releases it.
            near = enters_cylinder(
                rel_pos(rows),
                intruder_vel(rows) - own_vel,
                grow * r_lat_m[rows],
                np.full(rows.shape[0], np.inf),
            )
            hold[seg[rows[near]]] = True
        for col in (3, 4):
            keep = hold & (out.flags[:, col] == 0)
            out.flags[keep, col] = flags_in[keep, col]
    if params.path_speed_rule:
        # Rule 10: no slowdown while an intruder's path crosses the volume where the own-ship is.
        slowing = out.conflict & (out.accel < 0.0)
        rows = (slowing[seg] & inside_dmax).nonzero()[0]
        if rows.size:
            crossing = enters_cylinder(
                rel_pos(rows), intruder_vel(rows), kin.r_lat_m[rows], kin.vo_m[rows]
            )
            out.accel[seg[rows[crossing]]] = 0.0
    return out


def target_ids(snap: Snapshot, ev: Evaluation) -> IntArray:
    """Vehicle or track id of every pair's intruder."""
    out = np.zeros(ev.pair_target.shape[0], dtype=np.int64)
    c = ev.pair_kind == 0
    out[c] = snap.aircraft.ids[ev.pair_target[c]]
    out[~c] = snap.tracks.ids[ev.pair_target[~c]]
    return out


def _edges(ev: Evaluation) -> IntArray:
    """Conflict-graph edges between aircraft rows: i lists j (cooperative j only)."""
    m = ev.listed & (ev.pair_kind == 0)
    return np.stack((ev.own[ev.pair_seg[m]], ev.pair_target[m]), axis=1)


def _finish(
    snap: Snapshot,
    rows: IntArray,
    conflict: BoolArray,
    course_rate: FloatArray,
    fpa_rate: FloatArray,
    accel: FloatArray,
    kestrel_prev: FloatArray,
    flags: IntArray,
    params: AvoidanceParams,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, int]:
    """Limits, Kestrel integration and the velocity setpoint of coordinated commands.

    ``flags`` are the aircraft's flags after this step (rule 12 reads their latched choices).
    """
    ac = snap.aircraft
    bad = ~(np.isfinite(course_rate) & np.isfinite(fpa_rate) & np.isfinite(accel))
    degenerate = int(bad.sum())
    course_rate = np.where(bad, 0.0, course_rate)
    fpa_rate = np.where(bad, 0.0, fpa_rate)
    accel = np.where(bad, 0.0, accel)
    if params.limits is not None:
        lim = params.limits
        course_rate = clip_abs(course_rate, lim.turn_rate_max_radps)
        fpa_rate = clip_abs(fpa_rate, lim.fpa_rate_max_radps)
        accel = clip_abs(accel, lim.accel_max_mps2)
    speed = ac.speed_mps[rows]
    fpa = ac.fpa_rad[rows]
    course = ac.course_rad[rows]
    prev = kestrel_prev.copy()
    unset = ~np.isfinite(prev[:, 1])
    prev[unset, 1] = fpa[unset]
    prev[unset, 2] = speed[unset]
    pitch_idle, speed_idle = fpa, speed
    if params.integrator_hold:
        # Rule 12: through a gap in the conflict the integrators keep their values while the
        # encounter's choices are latched.
        engaged = _engaged(flags)
        pitch_idle = np.where(engaged, prev[:, 1], fpa)
        speed_idle = np.where(engaged, prev[:, 2], speed)
    pitch = np.where(conflict, prev[:, 1] + fpa_rate * params.dt_s, pitch_idle)
    speed_cmd = np.where(conflict, prev[:, 2] + accel * params.dt_s, speed_idle)
    if params.min_speed_rule:
        # Never command a negative speed or a pitch past the evaluated flight-path envelope.
        speed_cmd = np.maximum(speed_cmd, 0.0)
        pitch = clip_abs(pitch, params.max_abs_fpa_rad)
    kestrel = columns(-course_rate, pitch, speed_cmd)
    lead_course = course + course_rate * params.setpoint_lead_s
    setpoint = velocity_enu(speed_cmd, lead_course, pitch)
    return course_rate, fpa_rate, accel, kestrel, setpoint, degenerate


def fleet_step(
    memory: FleetMemory, snapshot: Snapshot, params: AvoidanceParams
) -> tuple[FleetMemory, FleetDecision]:
    """Decisions of every cooperative aircraft of ``snapshot`` (the centralised step).

    Parameters
    ----------
    memory : FleetMemory
        Between-tick memory from the previous step (``FleetMemory.empty()`` to start).
    snapshot : Snapshot
        States of all aircraft and tracks at the decision time.
    params : AvoidanceParams

    Returns
    -------
    (FleetMemory, FleetDecision)
        The memory to pass to the next step, and the decisions.
    """
    ac = snapshot.aircraft
    n = len(ac)
    rows = np.arange(n)
    flags, kestrel_prev = memory.aligned(ac.ids)
    ev = evaluate(snapshot, rows, flags, params)
    coord = coordinate_vertical(
        ac.ids, ev.conflict, ev.fpa_rate, edges=_edges(ev), latched_sense=flags[:, 5]
    )
    new_flags = ev.flags.copy()
    new_flags[:, 5] = np.where(ev.hold & ~ev.conflict, flags[:, 5], coord.sense)
    course_rate, fpa_rate, accel, kestrel, setpoint, degenerate = _finish(
        snapshot,
        rows,
        ev.conflict,
        ev.course_rate,
        coord.fpa_rate_radps,
        ev.accel,
        kestrel_prev,
        new_flags,
        params,
    )
    partner = ev.listed
    decision = FleetDecision(
        ids=ac.ids,
        in_conflict=ev.conflict,
        violation=ev.flags[:, 0] == 1,
        course_rate_radps=course_rate,
        fpa_rate_radps=fpa_rate,
        accel_mps2=accel,
        kestrel=kestrel,
        velocity_setpoint_enu_mps=setpoint,
        flags=new_flags,
        partner_owner=ev.own[ev.pair_seg[partner]],
        partner_id=target_ids(snapshot, ev)[partner],
        partner_kind=ev.pair_kind[partner],
        degenerate=degenerate,
    )
    return FleetMemory(ac.ids, new_flags, kestrel), decision


def decide_own(
    memory: AircraftMemory,
    snapshot: Snapshot,
    own_id: int,
    *,
    neighbours: Mapping[int, AvoidanceFlags | None],
    params: AvoidanceParams,
) -> tuple[AircraftMemory, Decision]:
    """One own-ship's decision (the decentralised step).

    Parameters
    ----------
    memory : AircraftMemory
        The own-ship's memory from its previous decision.
    snapshot : Snapshot
        The latest states, own-ship included, propagated to the decision time.
    own_id : int
        The own-ship's vehicle id.
    neighbours : mapping of vehicle id to AvoidanceFlags or None
        What the own-ship knows of the other aircraft's flags, latched senses included (from
        their ``Intent`` messages); missing or None entries are evaluated from fresh memory.
        Read only when the own-ship's cluster must be coordinated anew (in conflict without a
        latched sense), so it may build its entries on access.
    params : AvoidanceParams

    Returns
    -------
    (AircraftMemory, Decision)
    """
    ac = snapshot.aircraft
    own_row = ac.index_of(own_id)
    own = np.array([own_row], dtype=np.int64)
    ev = evaluate(snapshot, own, flag_row(memory.flags)[None, :], params)

    rows = own
    conflict, fpa_rate, course_rate, accel = ev.conflict, ev.fpa_rate, ev.course_rate, ev.accel
    sense = np.zeros(1, dtype=np.int64)
    if ev.conflict[0]:
        if memory.flags.sense != 0:
            coord = coordinate_vertical(
                ac.ids[own],
                ev.conflict,
                ev.fpa_rate,
                edges=None,
                latched_sense=np.array([memory.flags.sense]),
            )
            fpa_rate, sense = coord.fpa_rate_radps, coord.sense
        else:
            all_flags = _known_flags(snapshot, own_row, memory.flags, neighbours)
            fpa_rate, sense = _coordinate_cluster(snapshot, own_row, ev, all_flags, params)
    if ev.hold[0] and not ev.conflict[0]:
        sense = np.array([memory.flags.sense], dtype=np.int64)
    new_flags = ev.flags.copy()
    new_flags[:, 5] = sense
    kestrel_prev = np.array(
        [
            [
                np.nan if v is None else v
                for v in (memory.heading_rate_cmd_radps, memory.pitch_cmd_rad, memory.speed_cmd_mps)
            ]
        ]
    )
    course_rate, fpa_rate, accel, kestrel, setpoint, _ = _finish(
        snapshot, rows, conflict, course_rate, fpa_rate, accel, kestrel_prev, new_flags, params
    )
    ids = target_ids(snapshot, ev)
    coop = tuple(int(v) for v in ids[ev.listed & (ev.pair_kind == 0)])
    trk = tuple(int(v) for v in ids[ev.listed & (ev.pair_kind == 1)])
    flags = AvoidanceFlags(*(int(v) for v in new_flags[0]))
    decision = Decision(
        vehicle_id=own_id,
        in_conflict=bool(conflict[0]),
        violation=bool(new_flags[0, 0] == 1),
        course_rate_radps=float(course_rate[0]),
        fpa_rate_radps=float(fpa_rate[0]),
        accel_mps2=float(accel[0]),
        heading_rate_cmd_radps=float(kestrel[0, 0]),
        pitch_cmd_rad=float(kestrel[0, 1]),
        speed_cmd_mps=float(kestrel[0, 2]),
        velocity_setpoint_enu_mps=(
            float(setpoint[0, 0]),
            float(setpoint[0, 1]),
            float(setpoint[0, 2]),
        ),
        flags=flags,
        conflict_vehicle_ids=coop,
        conflict_track_ids=trk,
    )
    new_memory = AircraftMemory(
        flags, float(kestrel[0, 0]), float(kestrel[0, 1]), float(kestrel[0, 2])
    )
    return new_memory, decision


def _known_flags(
    snap: Snapshot,
    own_row: int,
    own_flags: AvoidanceFlags,
    neighbours: Mapping[int, AvoidanceFlags | None],
) -> IntArray:
    """Flags of every aircraft row of ``snap``: the own-ship's, the neighbours' as known, else 0.

    Only the cluster coordination needs them (read from ``neighbours`` only then: an agent's
    mapping may build them on access).
    """
    ids = snap.aircraft.ids
    n = ids.shape[0]
    all_flags = np.zeros((n, 6), dtype=np.int64)
    known = [(vid, f) for vid, f in neighbours.items() if f is not None and vid != ids[own_row]]
    if known:
        vids = np.array([vid for vid, _ in known], dtype=np.int64)
        rows = np.array([f.as_tuple() for _, f in known], dtype=np.int64)
        k = np.minimum(np.searchsorted(ids, vids), n - 1)
        present = ids[k] == vids
        all_flags[k[present]] = rows[present]
    all_flags[own_row] = flag_row(own_flags)
    return all_flags


def _coordinate_cluster(
    snap: Snapshot,
    own_row: int,
    own_ev: Evaluation,
    all_flags: IntArray,
    params: AvoidanceParams,
) -> tuple[FloatArray, IntArray]:
    """The own-ship's coordinated vertical command, from its cluster in the snapshot.

    The cluster is grown from the own-ship: every aircraft that could list a member (those
    within the pruning radius of it) is evaluated, with the flags the own-ship knows of it, until
    no new member appears; then the coordination runs over the evaluated aircraft with their
    known senses latched.
    """
    ac = snap.aircraft
    n = len(ac)
    conflict = np.zeros(n, dtype=np.bool_)
    fpa = np.zeros(n)
    evaluated = np.zeros(n, dtype=np.bool_)
    expanded = np.zeros(n, dtype=np.bool_)
    edges: list[IntArray] = [_edges(own_ev)]
    conflict[own_row] = own_ev.conflict[0]
    fpa[own_row] = own_ev.fpa_rate[0]
    evaluated[own_row] = True
    frontier = np.array([own_row], dtype=np.int64)
    while frontier.size:
        expanded[frontier] = True
        _, near = pairs_within(ac.pos_enu_m[frontier], ac.pos_enu_m, params.prune_radius_m)
        todo = np.unique(near[~evaluated[near]])
        if todo.size:
            ev = evaluate(snap, todo, all_flags[todo], params)
            conflict[todo] = ev.conflict
            fpa[todo] = ev.fpa_rate
            evaluated[todo] = True
            edges.append(_edges(ev))
        e = np.concatenate(edges) if edges else np.zeros((0, 2), np.int64)
        coord = coordinate_vertical(ac.ids, conflict, fpa, edges=e, latched_sense=None)
        members = coord.cluster == coord.cluster[own_row]
        frontier = (members & ~expanded).nonzero()[0]
    e = np.concatenate(edges)
    latched = all_flags[:, 5].copy()
    latched[own_row] = 0
    latched[~conflict] = 0
    coord = coordinate_vertical(ac.ids, conflict, fpa, edges=e, latched_sense=latched)
    return coord.fpa_rate_radps[[own_row]], coord.sense[[own_row]]
