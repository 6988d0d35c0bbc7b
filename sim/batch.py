"""Many independent encounters flown together (Monte-Carlo trials), production layer (SI, rad).

Each encounter is placed in its own cell of a grid far wider than the pruning radius, so that one
call of ``fleet_step`` per time step decides for every aircraft of every encounter and no two
encounters ever see each other. Kinematics are the ideal simulation's (explicit Euler, perfect
tracking). Encounters can be flown with avoidance and without (the same seeds), which gives the
risk ratio of DESIGN.md §7 (``sim.stats`` puts confidence intervals on it).

Route measures (DESIGN.md §7, the thesis's "impact on the sensor's route coverage"): each
aircraft's planned route is the straight line it starts on, flown at its starting speed. Its
*deviation* is its horizontal distance from that line. A stretch of the route counts as covered
when the aircraft flies along it within ``swath_half_width_m`` of it (a downward sensor's
half-swath), and the *coverage lost* is the part of the route the plan would have covered in the
run that was not: off the route, slowed down, or flown the wrong way. Without avoidance both are
0 for every aircraft.

Without ``route_return`` an aircraft keeps whatever velocity the avoidance left it with (the
thesis's scenarios, and the classic encounter-model batch: separation measures only). With it,
each aircraft flies its mission as an agent does: avoidance is wanted while in conflict, for
``hold_s`` after the last tick in conflict, and after that while another aircraft of its
encounter still closes inside DMAX (``swarm_ca.io.encounter``'s hold rule 2, vectorised), the
velocity held meanwhile; then it steers back onto its route (course toward a point
``RETURN_LOOKAHEAD_M`` ahead on the line, its starting speed and height). The route measures
mean something only then. This return law is the batch's own, more abrupt than a mission's;
with it, turning back beside a partner that has only just stopped closing loses separation
again in encounters that the avoidance alone resolves (``benchmarks/bench_sim.py``; the demo's
real missions have not shown it, ARCHITECTURE.md "The encounter hold rule").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core import AvoidanceParams, FleetMemory, Snapshot, Traffic, fleet_step

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class EncounterSet:
    """Initial states of E encounters of A aircraft each (arrays of shape (E, A) / (E, A, 3))."""

    pos_enu_m: FloatArray
    course_rad: FloatArray
    fpa_rad: FloatArray
    speed_mps: FloatArray

    @property
    def shape(self) -> tuple[int, int]:
        """(encounters, aircraft per encounter)."""
        e, a = self.course_rad.shape
        return e, a


def random_two_ship(
    n: int,
    *,
    seed: int,
    t_cpa_s: float = 30.0,
    miss_max_m: float = 60.0,
    dz_max_m: float = 15.0,
    speed_mps: tuple[float, float] = (10.0, 20.0),
) -> EncounterSet:
    """N random two-ship encounters aimed at a near miss at ``t_cpa_s``.

    Relative course uniform on the circle, horizontal miss distance uniform in [0, miss_max],
    vertical offset uniform in [-dz_max, dz_max], speeds uniform in ``speed_mps``.
    """
    rng = np.random.default_rng(seed)
    course = np.column_stack((rng.uniform(-math.pi, math.pi, n), rng.uniform(-math.pi, math.pi, n)))
    speed = rng.uniform(*speed_mps, size=(n, 2))
    miss = rng.uniform(0.0, miss_max_m, n)
    side = rng.uniform(-math.pi, math.pi, n)
    dz = rng.uniform(-dz_max_m, dz_max_m, n)
    cpa = np.zeros((n, 2, 3))
    cpa[:, 1, 0] = miss * np.cos(side)
    cpa[:, 1, 1] = miss * np.sin(side)
    cpa[:, 1, 2] = dz
    vel = np.stack((speed * np.cos(course), speed * np.sin(course), np.zeros((n, 2))), axis=2)
    pos = cpa - vel * t_cpa_s
    return EncounterSet(pos, course, np.zeros((n, 2)), speed)


@dataclass(frozen=True, slots=True)
class BatchResult:
    """Per encounter: separations over the run."""

    min_horizontal_m: FloatArray
    min_slant_m: FloatArray
    separation_lost: BoolArray
    """Some pair was inside the R x VO cylinder at some step."""
    near_collision: BoolArray
    """Some pair was inside the near-collision cylinder at some step."""
    avoid_steps: IntArray
    steps: int
    aircraft: int
    max_deviation_m: FloatArray
    """The largest distance of any of its aircraft from its planned route (module docstring)."""
    coverage_lost: FloatArray
    """The mean over its aircraft of the fraction of planned route coverage lost, 0 to 1."""


def fly_batch(
    encounters: EncounterSet,
    *,
    duration_s: float,
    params: AvoidanceParams,
    avoidance: bool = True,
    spacing_m: float = 20_000.0,
    nmac_m: tuple[float, float] = (15.0, 5.0),
    swath_half_width_m: float = 50.0,
    route_return: bool = False,
    hold_s: float = 3.0,
) -> BatchResult:
    """Fly every encounter at once; see the module docstring.

    Parameters
    ----------
    nmac_m : (lateral, vertical)
        Near-collision cylinder, fixed per evaluation.
    swath_half_width_m : float
        How far off its route an aircraft still covers it (route measures, module docstring).
    route_return, hold_s : bool, float
        Fly back to the route once avoidance is no longer wanted (module docstring).
    """
    e, a = encounters.shape
    if params.prune_radius_m is None or spacing_m < 4 * params.prune_radius_m + 2_000.0:
        raise ValueError("fly_batch needs a pruning radius well below the encounter spacing")
    cols = math.ceil(math.sqrt(e))
    cell = np.stack((np.arange(e) % cols, np.arange(e) // cols), axis=1) * spacing_m
    pos = encounters.pos_enu_m.copy()
    pos[:, :, :2] += cell[:, None, :]
    pos = pos.reshape(e * a, 3)
    course = encounters.course_rad.reshape(-1).copy()
    fpa = encounters.fpa_rad.reshape(-1).copy()
    speed = encounters.speed_mps.reshape(-1).copy()
    ids = np.arange(1, e * a + 1)
    dt = params.dt_s
    steps = round(duration_s / dt)
    memory = FleetMemory.empty()
    min_h = np.full(e, np.inf)
    min_r = np.full(e, np.inf)
    lost = np.zeros(e, dtype=np.bool_)
    nmac = np.zeros(e, dtype=np.bool_)
    avoid = np.zeros(e, dtype=np.int64)
    pairs = [(i, j) for i in range(a) for j in range(i + 1, a)]
    route_start = pos[:, :2].copy()
    route_dir = np.column_stack((np.cos(course), np.sin(course)))
    planned_m = speed * dt * (steps + 1)  # one step flown per sample below
    covered_m = np.zeros(e * a)
    deviation_m = np.zeros(e * a)
    route_course, route_z, route_speed = course.copy(), pos[:, 2].copy(), speed.copy()
    in_encounter = np.zeros(e * a, dtype=np.bool_)
    last_conflict_s = np.full(e * a, -np.inf)
    for k in range(steps + 1):
        p3 = pos.reshape(e, a, 3)
        for i, j in pairs:
            d = p3[:, i] - p3[:, j]
            rh = np.hypot(d[:, 0], d[:, 1])
            adz = np.abs(d[:, 2])
            np.minimum(min_h, rh, out=min_h)
            np.minimum(min_r, np.sqrt(rh**2 + adz**2), out=min_r)
            lost |= (rh < params.r_lat_m) & (adz < params.vo_m)
            nmac |= (rh < nmac_m[0]) & (adz < nmac_m[1])
        if avoidance:
            traffic = Traffic(
                ids, pos, speed, course, fpa, np.zeros(e * a), np.zeros(e * a), np.zeros(e * a)
            )
            memory, dec = fleet_step(memory, Snapshot.of(traffic), params)
            cmd_course, cmd_fpa, cmd_acc = dec.course_rate_radps, dec.fpa_rate_radps, dec.accel_mps2
            avoid += dec.in_conflict.reshape(e, a).any(axis=1)
            if route_return:
                t_s = k * dt
                conflict = dec.in_conflict
                last_conflict_s = np.where(conflict, t_s, last_conflict_s)
                in_encounter |= conflict
                in_encounter &= (
                    conflict
                    | (t_s - last_conflict_s < hold_s)
                    | _partner_closing(pos, speed, course, fpa, e, a, params.dmax_m)
                )
                back = _route_commands(
                    pos, speed, course, fpa, route_start, route_course, route_z, route_speed
                )
                cmd_course = np.where(in_encounter, cmd_course, back[0])
                cmd_fpa = np.where(in_encounter, cmd_fpa, back[1])
                cmd_acc = np.where(in_encounter, cmd_acc, back[2])
        else:
            cmd_course = cmd_fpa = cmd_acc = np.zeros(e * a)
        cos_g = np.cos(fpa)
        step_m = dt * np.column_stack(
            (speed * cos_g * np.cos(course), speed * cos_g * np.sin(course), speed * np.sin(fpa))
        )
        rel = pos[:, :2] - route_start
        cross_m = np.abs(rel[:, 0] * route_dir[:, 1] - rel[:, 1] * route_dir[:, 0])
        np.maximum(deviation_m, cross_m, out=deviation_m)
        along_m = step_m[:, 0] * route_dir[:, 0] + step_m[:, 1] * route_dir[:, 1]
        covered_m += np.where(cross_m <= swath_half_width_m, np.maximum(along_m, 0.0), 0.0)
        pos = pos + step_m
        course = course + cmd_course * dt
        fpa = fpa + cmd_fpa * dt
        speed = speed + cmd_acc * dt
    lost_frac = np.clip(1.0 - covered_m / np.maximum(planned_m, 1e-9), 0.0, 1.0)
    return BatchResult(
        min_h,
        min_r,
        lost,
        nmac,
        avoid,
        steps,
        e * a,
        deviation_m.reshape(e, a).max(axis=1),
        lost_frac.reshape(e, a).mean(axis=1),
    )


RETURN_LOOKAHEAD_M = 100.0
"""How far ahead on its route an aircraft flying back aims (the return's gentleness)."""
RETURN_TURN_GAIN_PS = 0.5
RETURN_TURN_MAX_RADPS = 0.3
RETURN_ACCEL_GAIN_PS = 0.5
RETURN_ACCEL_MAX_MPS2 = 1.0
RETURN_CLIMB_TIME_S = 20.0
RETURN_FPA_MAX_RAD = 0.2
RETURN_FPA_GAIN_PS = 1.0
RETURN_FPA_RATE_MAX_RADPS = 0.3


def _partner_closing(
    pos: FloatArray,
    speed: FloatArray,
    course: FloatArray,
    fpa: FloatArray,
    e: int,
    a: int,
    dmax_m: float,
) -> BoolArray:
    """Per aircraft: another aircraft of its encounter is inside DMAX and closing.

    ``swarm_ca.io.encounter.partner_closing``, vectorised over encounters.
    """
    vel = np.column_stack(
        (
            speed * np.cos(fpa) * np.cos(course),
            speed * np.cos(fpa) * np.sin(course),
            speed * np.sin(fpa),
        )
    ).reshape(e, a, 3)
    p3 = pos.reshape(e, a, 3)
    closing = np.zeros((e, a), dtype=np.bool_)
    for i in range(a):
        for j in range(i + 1, a):
            d = p3[:, j] - p3[:, i]
            rel_v = vel[:, j] - vel[:, i]
            near = np.einsum("ij,ij->i", d, d) < dmax_m * dmax_m
            both = near & (np.einsum("ij,ij->i", d, rel_v) < 0.0)
            closing[:, i] |= both
            closing[:, j] |= both
    return closing.reshape(-1)


def _route_commands(
    pos: FloatArray,
    speed: FloatArray,
    course: FloatArray,
    fpa: FloatArray,
    route_start: FloatArray,
    route_course: FloatArray,
    route_z: FloatArray,
    route_speed: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Course, flight-path-angle and speed rates that bring each aircraft back onto its route."""
    rel = pos[:, :2] - route_start
    right_m = rel[:, 0] * np.sin(route_course) - rel[:, 1] * np.cos(route_course)
    desired = route_course + np.arctan2(right_m, RETURN_LOOKAHEAD_M)
    error = np.angle(np.exp(1j * (desired - course)))
    turn = np.clip(RETURN_TURN_GAIN_PS * error, -RETURN_TURN_MAX_RADPS, RETURN_TURN_MAX_RADPS)
    accel = np.clip(
        RETURN_ACCEL_GAIN_PS * (route_speed - speed), -RETURN_ACCEL_MAX_MPS2, RETURN_ACCEL_MAX_MPS2
    )
    fpa_target = np.clip(
        (route_z - pos[:, 2]) / (RETURN_CLIMB_TIME_S * np.maximum(speed, 1.0)),
        -RETURN_FPA_MAX_RAD,
        RETURN_FPA_MAX_RAD,
    )
    fpa_rate = np.clip(
        RETURN_FPA_GAIN_PS * (fpa_target - fpa),
        -RETURN_FPA_RATE_MAX_RADPS,
        RETURN_FPA_RATE_MAX_RADPS,
    )
    return turn, fpa_rate, accel
