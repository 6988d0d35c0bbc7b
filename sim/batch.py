"""Many independent encounters flown together (Monte-Carlo trials), production layer (SI, rad).

Each encounter is placed in its own cell of a grid far wider than the pruning radius, so that one
call of ``fleet_step`` per time step decides for every aircraft of every encounter and no two
encounters ever see each other. Kinematics are the ideal simulation's (explicit Euler, perfect
tracking). Encounters can be flown with avoidance and without (the same seeds), which gives the
risk ratio of DESIGN.md §7.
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


def fly_batch(
    encounters: EncounterSet,
    *,
    duration_s: float,
    params: AvoidanceParams,
    avoidance: bool = True,
    spacing_m: float = 20_000.0,
    nmac_m: tuple[float, float] = (15.0, 5.0),
) -> BatchResult:
    """Fly every encounter at once; see the module docstring.

    Parameters
    ----------
    nmac_m : (lateral, vertical)
        Near-collision cylinder, fixed per evaluation.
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
    for _ in range(steps + 1):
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
        else:
            cmd_course = cmd_fpa = cmd_acc = np.zeros(e * a)
        cos_g = np.cos(fpa)
        pos = pos + dt * np.column_stack(
            (speed * cos_g * np.cos(course), speed * cos_g * np.sin(course), speed * np.sin(fpa))
        )
        course = course + cmd_course * dt
        fpa = fpa + cmd_fpa * dt
        speed = speed + cmd_acc * dt
    return BatchResult(min_h, min_r, lost, nmac, avoid, steps, e * a)
