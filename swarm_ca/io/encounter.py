"""When an aircraft's avoidance ends: the hold rule shared by the agent and the ground station.

Times are UTC nanoseconds; positions and velocities those of the core's snapshot (ENU m, m/s).

Rules
-----
1. An encounter starts at the first tick in conflict. Its partners are everyone the aircraft
   was in conflict with during the encounter: ``(0, vehicle id)`` for a fleet aircraft and
   ``(sensor id, track id)`` for a sensor track (stable keys, not the snapshot's dense ids).
2. Avoidance is wanted while in conflict, for at least ``clear_hysteresis_s`` after the last
   tick in conflict, and after that as long as any partner is still closing inside ``dmax_m``
   (its closest approach is ahead). Meanwhile the setpoint holds the current velocity: the
   tangent to the protected volume that the avoidance reached. Handing back earlier lets the
   mission steer straight back into the conflict at shorter range, again and again.
3. A partner that is no longer in the snapshot (stale, gone) does not hold the encounter.
4. When avoidance is no longer wanted the encounter is over and its partners are forgotten.
5. The velocity held after the conflict is the setpoint of the last tick in conflict (the
   avoidance's last command), latched until the aircraft is in conflict again or the encounter
   is over (:func:`held_setpoint`). Re-reading "the current velocity" every tick through a link
   that reports a tick late flew the last two setpoints before the hold by turns, and a
   drifting velocity is not the one the avoidance judged clear. Nor is the velocity reported at
   the first tick out of conflict: an autopilot that follows its setpoint with a delay has not
   flown the last commands yet, and holding what it reports undid them. Through the realistic
   multirotor (0.4 s dead time, 0.65 s lag, gusts, noisy telemetry) a conflict that flickered
   at long range then never turned the aircraft at all (``benchmarks/study_lag.py``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np

from swarm_ca.core import Snapshot, Traffic
from swarm_ca.core.safeguards import velocity_enu
from swarm_ca.io.world import TrackTable

PartnerKey = tuple[int, int]
"""``(0, vehicle id)`` or ``(sensor id, track id)`` (rule 1)."""


@dataclass(frozen=True, slots=True)
class Encounter:
    """One aircraft's encounter memory between ticks (rules 1, 4)."""

    last_conflict_ns: int | None = None
    partners: frozenset[PartnerKey] = frozenset()
    held_ned_mps: tuple[float, float, float] | None = None
    """The velocity setpoint latched for the hold (rule 5), NED m/s."""
    commanded_ned_mps: tuple[float, float, float] | None = None
    """The setpoint of the latest tick in conflict (rule 5), NED m/s."""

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
        or partner_closing(snapshot, table, own_id=own_id, partners=known, dmax_m=dmax_m)
    ):
        return replace(encounter, last_conflict_ns=last, partners=known), True
    return Encounter(), False


def held_setpoint(
    encounter: Encounter,
    *,
    in_conflict: bool,
    want: bool,
    setpoint_ned_mps: tuple[float, float, float],
) -> tuple[Encounter, tuple[float, float, float]]:
    """The setpoint to fly after :func:`hold_step` (rule 5) and the encounter that latches it.

    In conflict ``setpoint_ned_mps`` (the decision's own, remembered as the latest command);
    when avoidance is not wanted ``setpoint_ned_mps`` too, and nothing is remembered; in the
    hold the latest command before it, latched at its first tick (``setpoint_ned_mps`` if the
    encounter never had one).
    """
    if not want:
        return replace(encounter, held_ned_mps=None, commanded_ned_mps=None), setpoint_ned_mps
    if in_conflict:
        return (
            replace(encounter, held_ned_mps=None, commanded_ned_mps=setpoint_ned_mps),
            setpoint_ned_mps,
        )
    if encounter.held_ned_mps is None:
        held = encounter.commanded_ned_mps or setpoint_ned_mps
        return replace(encounter, held_ned_mps=held), held
    return encounter, encounter.held_ned_mps


def partner_closing(
    snapshot: Snapshot,
    table: TrackTable,
    *,
    own_id: int,
    partners: frozenset[PartnerKey],
    dmax_m: float,
) -> bool:
    """Whether any partner is inside ``dmax_m`` and closing on ``own_id`` (rules 2, 3)."""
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
    return False


def _pos_vel(traffic: Traffic, k: int) -> tuple[np.ndarray, np.ndarray]:
    row = [k]
    v = velocity_enu(traffic.speed_mps[row], traffic.course_rad[row], traffic.fpa_rad[row])[0]
    return traffic.pos_enu_m[k], v
