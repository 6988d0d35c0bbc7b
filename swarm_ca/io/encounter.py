"""When an aircraft's avoidance ends: the hold rule shared by the agent and the ground station.

Times are UTC nanoseconds; positions and velocities those of the core's snapshot (ENU m, m/s).

Rules
-----
1. An encounter starts at the first tick in conflict. Its partners are everyone the aircraft
   was in conflict with during the encounter: ``(0, vehicle id)`` for a fleet aircraft and
   ``(sensor id, track id)`` for a sensor track (stable keys, not the snapshot's dense ids).
2. Avoidance is wanted while in conflict, for at least ``clear_hysteresis_s`` after the last
   tick in conflict, and after that as long as any partner is still closing inside ``dmax_m``
   (its closest approach is ahead) or is horizontally within ``RELEASE_R`` times its protected
   radius R and will still be in ``RELEASE_LOOKAHEAD_S`` at its present range rate (it has
   not drawn away yet, nor is it drawing away fast). Meanwhile the setpoint holds the current
   velocity: the tangent to the protected volume that the avoidance reached. Handing back
   earlier lets the mission steer straight back into the conflict at shorter range, again and
   again; and a mission turning back towards its route right beside a partner that has only
   just stopped closing puts the velocity deep inside that partner's cone at a range where the
   guidance cannot get it out (``sim.batch`` with its route return: 39 losses of separation in 2000
   random encounters without the release range, 5 with it as without any return;
   ``benchmarks/bench_sim.py``). The look-ahead lets aircraft that pass and separate quickly
   (the demo's three-ship) go back at once, and lowers the batch's route cost with the same 5
   losses (ARCHITECTURE.md, "The encounter hold rule").
3. A partner that is no longer in the snapshot (stale, gone) does not hold the encounter.
4. When avoidance is no longer wanted the encounter is over and its partners are forgotten.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from swarm_ca.core import Snapshot, Traffic
from swarm_ca.core.safeguards import velocity_enu
from swarm_ca.io.world import TrackTable

RELEASE_R = 2.0
"""A partner horizontally within this many of its protected radii holds the encounter..."""
RELEASE_LOOKAHEAD_S = 5.0
"""... unless its range rate takes it beyond them within this time."""

PartnerKey = tuple[int, int]
"""``(0, vehicle id)`` or ``(sensor id, track id)`` (rule 1)."""


@dataclass(frozen=True, slots=True)
class Encounter:
    """One aircraft's encounter memory between ticks (rules 1, 4)."""

    last_conflict_ns: int | None = None
    partners: frozenset[PartnerKey] = frozenset()

    @property
    def active(self) -> bool:
        """Whether an encounter is under way."""
        return self.last_conflict_ns is not None


def partner_keys(
    conflict_vehicle_ids: Iterable[int], conflict_track_ids: Iterable[int], table: TrackTable
) -> frozenset[PartnerKey]:
    """Stable keys of a decision's partners (``conflict_track_ids`` are snapshot core ids)."""
    return frozenset({(0, int(v)) for v in conflict_vehicle_ids}) | frozenset(
        table.source(int(t)) for t in conflict_track_ids
    )


def hold_step(
    encounter: Encounter,
    *,
    now_ns: int,
    in_conflict: bool,
    partners: frozenset[PartnerKey],
    snapshot: Snapshot,
    table: TrackTable,
    own_id: int,
    clear_hysteresis_s: float,
    dmax_m: float,
    r_lat_m: float,
) -> tuple[Encounter, bool]:
    """Advance one aircraft's encounter by one tick; returns it and whether avoidance is wanted.

    Parameters
    ----------
    encounter : Encounter
        The memory from the previous tick.
    now_ns : int
        The tick's decision time, UTC ns.
    in_conflict : bool
        Whether the aircraft is in conflict at this tick.
    partners : frozenset of (int, int)
        Its conflict partners at this tick (:func:`partner_keys`).
    snapshot, table
        The tick's snapshot and its track table, to judge whether partners still close.
    own_id : int
        The aircraft's vehicle id (a row of ``snapshot.aircraft``).
    clear_hysteresis_s, dmax_m : float
        Rule 2's hysteresis and range.
    r_lat_m : float
        The protected radius of partners whose traffic carries none (the parameters' R).
    """
    last = encounter.last_conflict_ns
    known = encounter.partners
    if in_conflict:
        last = now_ns
        known = known | partners
    if last is None:
        return Encounter(), False
    recent = now_ns - last < clear_hysteresis_s * 1e9
    if (
        in_conflict
        or recent
        or partner_holds(
            snapshot, table, own_id=own_id, partners=known, dmax_m=dmax_m, r_lat_m=r_lat_m
        )
    ):
        return Encounter(last, known), True
    return Encounter(), False


def partner_holds(
    snapshot: Snapshot,
    table: TrackTable,
    *,
    own_id: int,
    partners: frozenset[PartnerKey],
    dmax_m: float,
    r_lat_m: float,
) -> bool:
    """Whether any partner closes on ``own_id`` inside DMAX or is near it (rules 2, 3).

    Near: horizontally within ``RELEASE_R`` times the partner's R (``r_lat_m`` if its traffic
    carries none) now and, at the present range rate, in ``RELEASE_LOOKAHEAD_S``.
    """
    if not partners:
        return False
    ac = snapshot.aircraft
    own_row = ac.index_of(own_id)
    rows: list[tuple[Traffic, int]] = []
    for sensor, ident in partners:
        if sensor == 0:
            with contextlib.suppress(ValueError):  # a partner no longer in the snapshot
                rows.append((ac, ac.index_of(ident)))
        else:
            rows.extend(
                (snapshot.tracks, k)
                for k, src in enumerate(zip(table.sensor_ids, table.track_ids, strict=True))
                if src == (sensor, ident)
            )
    p0, v0 = _pos_vel(ac, own_row)
    for traffic, k in rows:
        p, v = _pos_vel(traffic, k)
        d = p - p0
        if float(np.linalg.norm(d)) < dmax_m and float(np.dot(d, v - v0)) < 0.0:
            return True
        r = r_lat_m if traffic.r_lat_m is None else float(traffic.r_lat_m[k])
        if near_and_not_drawing_away(d[0], d[1], v[0] - v0[0], v[1] - v0[1], RELEASE_R * r):
            return True
    return False


def near_and_not_drawing_away(
    dx_m: float, dy_m: float, dvx_mps: float, dvy_mps: float, release_m: float
) -> bool:
    """Rule 2's release test on a horizontal relative position and velocity."""
    rh = np.hypot(dx_m, dy_m)
    opening = np.maximum((dx_m * dvx_mps + dy_m * dvy_mps) / np.maximum(rh, 1e-9), 0.0)
    return bool(rh + RELEASE_LOOKAHEAD_S * opening < release_m)


def _pos_vel(traffic: Traffic, k: int) -> tuple[np.ndarray, np.ndarray]:
    row = [k]
    v = velocity_enu(traffic.speed_mps[row], traffic.course_rad[row], traffic.fpa_rad[row])[0]
    return traffic.pos_enu_m[k], v
