"""The thesis's ideal simulation: point-mass 3-DOF kinematics, perfect command tracking (SI, rad).

At every step (t = k dt) the core is called once with the states of all aircraft; each cooperative
aircraft then integrates its own commands by explicit Euler on the previous state, exactly as the
oracle's ``ideal_sim.m``::

    x += V cos(gamma) cos(alpha) dt,  y += V cos(gamma) sin(alpha) dt,  z += V sin(gamma) dt,
    alpha += alpha_dot_c dt,  gamma += gamma_dot_c dt,  V += v_dot_c dt.

Non-cooperative intruders fly straight. Any layer of the core can fly: ``thesis`` and ``corrected``
through the thesis-shaped ``MultUasAA`` adapter, ``production`` through ``fleet_step``.

Rates reported to the core (``Scenario.rates``): ``none`` reports zero course, flight-path and
speed rates (the constant-velocity assumption), ``commands`` reports the previous step's
commands as the measured rates (literal perfect tracking). Feeding commands back closes a loop of
gain about N through the intruder-rate terms of the cone-bound rates and the commands diverge;
``docs/rates.md`` has the measurements behind choosing ``none``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.scenarios import Scenario
from swarm_ca.core import FleetMemory, Snapshot, Traffic, fleet_step
from swarm_ca.core.thesis import MultUasAA, ThesisCodeError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class SimResult:
    """Time histories of one run; rows are time steps, columns aircraft (scenario order)."""

    scenario: Scenario
    t_s: FloatArray
    ids: IntArray
    cooperative: BoolArray
    pos_enu_m: FloatArray
    """Shape (K+1, n, 3)."""
    course_rad: FloatArray
    fpa_rad: FloatArray
    speed_mps: FloatArray
    cmd_course_rate_radps: FloatArray
    """Shape (K+1, n); zero for non-cooperative aircraft."""
    cmd_fpa_rate_radps: FloatArray
    cmd_accel_mps2: FloatArray
    kestrel: FloatArray
    """Shape (K+1, n, 3): heading-rate, pitch and speed commands (Eqs. (8)-(10))."""
    conflict: BoolArray
    steps_flown: int
    """Number of rows filled (less than K+1 when the run stopped)."""
    stopped: str | None
    """Why the run stopped early (the thesis code cannot handle a state), or None."""


def simulate(scenario: Scenario) -> SimResult:
    """Fly ``scenario`` with its layer of the core; see the module docstring."""
    sc = scenario
    n = len(sc.aircraft)
    k_max = sc.n_steps
    ids = np.array([a.vehicle_id for a in sc.aircraft], dtype=np.int64)
    coop = np.array([a.cooperative for a in sc.aircraft], dtype=np.bool_)
    pos = np.array([a.pos_enu_m for a in sc.aircraft], dtype=np.float64)
    course = np.array([a.course_rad for a in sc.aircraft], dtype=np.float64)
    fpa = np.array([a.fpa_rad for a in sc.aircraft], dtype=np.float64)
    speed = np.array([a.speed_mps for a in sc.aircraft], dtype=np.float64)
    rates = np.zeros((n, 3))  # reported accel, course rate, fpa rate

    shape = (k_max + 1, n)
    rec_pos = np.full((k_max + 1, n, 3), np.nan)
    rec_course, rec_fpa, rec_speed = (
        np.full(shape, np.nan),
        np.full(shape, np.nan),
        np.full(shape, np.nan),
    )
    rec_cmd = np.zeros((k_max + 1, n, 3))
    rec_kestrel = np.full((k_max + 1, n, 3), np.nan)
    rec_conflict = np.zeros(shape, dtype=np.bool_)

    step = _layer_step(sc, ids, coop)
    stopped: str | None = None
    flown = 0
    dt = sc.dt_s
    for k in range(k_max + 1):
        rec_pos[k] = pos
        rec_course[k], rec_fpa[k], rec_speed[k] = course, fpa, speed
        try:
            cmd, kestrel, conflict = step(pos, course, fpa, speed, rates)
        except ThesisCodeError as exc:
            stopped = f"t = {k * dt:.1f} s: the {sc.layer} code cannot handle this state: {exc}"
            flown = k + 1
            break
        rec_cmd[k], rec_kestrel[k], rec_conflict[k] = cmd, kestrel, conflict
        flown = k + 1
        # Explicit Euler on the previous state; cooperative aircraft track their commands.
        cos_g = np.cos(fpa)
        new_pos = pos + dt * np.stack(
            (speed * cos_g * np.cos(course), speed * cos_g * np.sin(course), speed * np.sin(fpa)),
            axis=1,
        )
        course = course + cmd[:, 0] * dt
        fpa = fpa + cmd[:, 1] * dt
        speed = speed + cmd[:, 2] * dt
        pos = new_pos
        if sc.rates == "commands":
            rates = np.stack((cmd[:, 2], cmd[:, 0], cmd[:, 1]), axis=1)
    return SimResult(
        scenario=sc,
        t_s=np.arange(k_max + 1, dtype=np.float64) * dt,
        ids=ids,
        cooperative=coop,
        pos_enu_m=rec_pos,
        course_rad=rec_course,
        fpa_rad=rec_fpa,
        speed_mps=rec_speed,
        cmd_course_rate_radps=rec_cmd[:, :, 0],
        cmd_fpa_rate_radps=rec_cmd[:, :, 1],
        cmd_accel_mps2=rec_cmd[:, :, 2],
        kestrel=rec_kestrel,
        conflict=rec_conflict,
        steps_flown=flown,
        stopped=stopped,
    )


class _StepFn:
    """One call of the core per step: (pos, course, fpa, speed, rates) -> commands."""

    def __call__(
        self,
        pos: FloatArray,
        course: FloatArray,
        fpa: FloatArray,
        speed: FloatArray,
        rates: FloatArray,
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        raise NotImplementedError


def _layer_step(sc: Scenario, ids: IntArray, coop: BoolArray) -> _StepFn:
    if sc.layer == "production":
        return _ProductionStep(sc, ids, coop)
    return _ThesisStep(sc, coop, corrected=sc.layer == "corrected")


class _ThesisStep(_StepFn):
    """The thesis-shaped ``mult_uas_aa`` (thesis-exact or corrected), called as ``ideal_sim.m``."""

    def __init__(self, sc: Scenario, coop: BoolArray, *, corrected: bool) -> None:
        self._f = MultUasAA(corrected=corrected)
        self._p = sc.params
        self._dt = sc.dt_s
        self._coop = coop

    def __call__(
        self,
        pos: FloatArray,
        course: FloatArray,
        fpa: FloatArray,
        speed: FloatArray,
        rates: FloatArray,
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        c, nc = self._coop, ~self._coop
        p = self._p
        args = [
            speed[c],
            pos[c, 0],
            pos[c, 1],
            pos[c, 2],
            course[c],
            fpa[c],
            rates[c, 0],
            rates[c, 1],
            rates[c, 2],
        ]
        extra = []
        if nc.any():
            z = np.zeros(int(nc.sum()))
            extra = [speed[nc], pos[nc, 0], pos[nc, 1], pos[nc, 2], course[nc], fpa[nc], z, z, z]
        out = self._f(p.r_lat_m, p.vo_m, p.dmax_m, self._dt, *args, *extra)
        n = course.shape[0]
        cmd = np.zeros((n, 3))
        kestrel = np.full((n, 3), np.nan)
        conflict = np.zeros(n, dtype=np.bool_)
        if int(c.sum()) > 1:
            cmd[c, 0] = np.asarray(out[0], dtype=float).ravel()
            cmd[c, 1] = np.asarray(out[1], dtype=float).ravel()
            cmd[c, 2] = np.asarray(out[2], dtype=float).ravel()
            m = int(c.sum())
            kestrel[c] = np.stack(
                [np.asarray(out[i], dtype=float).ravel()[:m] for i in (3, 4, 5)], axis=1
            )
            conflict[c] = np.asarray(out[10], dtype=float).ravel() >= 1
        return cmd, kestrel, conflict


class _ProductionStep(_StepFn):
    """The production fleet step (every option as the scenario's parameters say)."""

    def __init__(self, sc: Scenario, ids: IntArray, coop: BoolArray) -> None:
        self._p = sc.params
        self._ids = ids
        self._coop = coop
        self._memory = FleetMemory.empty()

    def __call__(
        self,
        pos: FloatArray,
        course: FloatArray,
        fpa: FloatArray,
        speed: FloatArray,
        rates: FloatArray,
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        c, nc = self._coop, ~self._coop
        ac = Traffic.create(
            self._ids[c], pos[c], speed[c], course[c], fpa[c], rates[c, 0], rates[c, 1], rates[c, 2]
        )
        tr = Traffic.create(self._ids[nc], pos[nc], speed[nc], course[nc], fpa[nc])
        self._memory, d = fleet_step(self._memory, Snapshot(ac, tr), self._p)
        n = course.shape[0]
        cmd = np.zeros((n, 3))
        kestrel = np.full((n, 3), np.nan)
        conflict = np.zeros(n, dtype=np.bool_)
        # Traffic rows are sorted by id; map back to scenario order.
        rows = np.searchsorted(d.ids, self._ids[c])
        cmd[c] = np.stack(
            (d.course_rate_radps[rows], d.fpa_rate_radps[rows], d.accel_mps2[rows]), axis=1
        )
        kestrel[c] = d.kestrel[rows]
        conflict[c] = d.in_conflict[rows]
        return cmd, kestrel, conflict
