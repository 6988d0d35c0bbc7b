"""Golden scenarios of the ideal simulation: the thesis's five encounters (m, s, rad).

The production layer must keep separation at every instant of every encounter, whatever the
orientation and position of the scene, and meet the thesis's times of closest approach. The
thesis-exact and corrected layers must reproduce the Octave oracle's scenario tables.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from sim.ideal import SimResult, simulate
from sim.metrics import RunSummary, summarize
from sim.scenarios import THESIS_CPA_S, THESIS_SCENARIOS, Layer, Rates, thesis_scenario
from swarm_ca.core import AvoidanceParams

R_LAT_M = 30.0
VO_M = 10.0


def lost_separation(res: SimResult, r_lat_m: float, vo_m: float) -> list[tuple[float, int, int]]:
    """Instants (step start, pair) at which a pair is inside the R x VO cylinder.

    Between two recorded steps every aircraft flies a straight segment (explicit Euler), so the
    relative position is linear in time; the horizontal range is below R on an interval of each
    step, found exactly, and the height difference is checked over that whole interval.
    """
    k = res.steps_flown
    pos = res.pos_enu_m[:k]
    out = []
    r2 = (r_lat_m * (1.0 - 1e-9)) ** 2
    vo = vo_m * (1.0 - 1e-9)
    n = pos.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            a = pos[:-1, i] - pos[:-1, j]
            b = pos[1:, i] - pos[1:, j] - a
            qa = b[:, 0] ** 2 + b[:, 1] ** 2
            qb = 2.0 * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
            qc = a[:, 0] ** 2 + a[:, 1] ** 2 - r2
            disc = qb * qb - 4.0 * qa * qc
            for step in np.flatnonzero((disc > 0.0) | (qc < 0.0)).tolist():
                if qa[step] > 0.0:
                    root = math.sqrt(max(disc[step], 0.0))
                    lo = (-qb[step] - root) / (2.0 * qa[step])
                    hi = (-qb[step] + root) / (2.0 * qa[step])
                else:
                    lo, hi = (0.0, 1.0) if qc[step] < 0.0 else (1.0, 0.0)
                lo, hi = max(lo, 0.0), min(hi, 1.0)
                if lo >= hi:
                    continue
                dz_lo = a[step, 2] + lo * b[step, 2]
                dz_hi = a[step, 2] + hi * b[step, 2]
                min_dz = 0.0 if dz_lo * dz_hi <= 0.0 else min(abs(dz_lo), abs(dz_hi))
                if min_dz < vo:
                    out.append((float(res.t_s[step]), int(res.ids[i]), int(res.ids[j])))
    return out


def _two_ship(track_1: list[list[float]], track_2: list[list[float]]) -> SimResult:
    """A recorded two-aircraft run with the given positions per step."""
    pos = np.stack((np.array(track_1), np.array(track_2)), axis=1)
    k = pos.shape[0]
    z = np.zeros((k, 2))
    return SimResult(
        scenario=thesis_scenario("headon"),
        t_s=np.arange(k, dtype=np.float64) * 0.1,
        ids=np.array([1, 2]),
        cooperative=np.array([True, True]),
        pos_enu_m=pos,
        course_rad=z,
        fpa_rad=z,
        speed_mps=z,
        cmd_course_rate_radps=z,
        cmd_fpa_rate_radps=z,
        cmd_accel_mps2=z,
        kestrel=np.zeros((k, 2, 3)),
        conflict=np.zeros((k, 2), dtype=bool),
        steps_flown=k,
        stopped=None,
    )


@pytest.mark.parametrize(
    ("track_1", "track_2", "lost"),
    [
        # Inside the cylinder at a sample.
        ([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [[20.0, 0.0, 5.0], [18.0, 0.0, 5.0]], True),
        # Passing 29 m apart between two samples, never inside at a sample.
        ([[-40.0, -14.5, 0.0], [40.0, -14.5, 0.0]], [[40.0, 14.5, 0.0], [-40.0, 14.5, 0.0]], True),
        # The same, 31 m apart: clear.
        ([[-40.0, -15.5, 0.0], [40.0, -15.5, 0.0]], [[40.0, 15.5, 0.0], [-40.0, 15.5, 0.0]], False),
        # Through each other horizontally, but 10 m apart vertically: clear.
        ([[-40.0, 0.0, 0.0], [40.0, 0.0, 0.0]], [[40.0, 0.0, 10.0], [-40.0, 0.0, 10.0]], False),
        # Crossing heights while horizontally inside: lost.
        ([[-40.0, 0.0, 20.0], [40.0, 0.0, -20.0]], [[40.0, 0.0, 0.0], [-40.0, 0.0, 0.0]], True),
    ],
)
def test_separation_check(
    track_1: list[list[float]], track_2: list[list[float]], lost: bool
) -> None:
    assert bool(lost_separation(_two_ship(track_1, track_2), R_LAT_M, VO_M)) == lost


# --------------------------------------------------------------------------- production
def _transforms(name: str) -> list[tuple[float, tuple[float, float, float]]]:
    """The scene as defined, and three arbitrary rotations and translations (fixed seeds)."""
    rng = np.random.default_rng(sum(map(ord, name)))
    out: list[tuple[float, tuple[float, float, float]]] = [(0.0, (0.0, 0.0, 0.0))]
    for _ in range(3):
        rot = float(rng.uniform(0.0, 2.0 * math.pi))
        off = (
            float(rng.uniform(-5e3, 5e3)),
            float(rng.uniform(-5e3, 5e3)),
            float(rng.uniform(-200.0, 200.0)),
        )
        out.append((rot, off))
    return out


PRODUCTION_RUNS = [
    pytest.param(name, rot, off, id=f"{name}-rot{math.degrees(rot):.2f}deg")
    for name in THESIS_SCENARIOS
    for rot, off in _transforms(name)
]


@functools.cache
def _production(
    name: str, rot: float, off: tuple[float, float, float]
) -> tuple[SimResult, RunSummary]:
    res = simulate(thesis_scenario(name, rot_rad=rot, offset_enu_m=off, layer="production"))
    return res, summarize(res)


@pytest.mark.parametrize(("name", "rot", "off"), PRODUCTION_RUNS)
def test_production_keeps_separation_at_every_instant(
    name: str, rot: float, off: tuple[float, float, float]
) -> None:
    res, summary = _production(name, rot, off)
    assert res.stopped is None
    assert res.steps_flown == res.t_s.shape[0]
    assert summary.cmd_first_s is not None, "no avoidance at all"
    assert lost_separation(res, R_LAT_M, VO_M) == []
    assert summary.separation_kept


@pytest.mark.parametrize(("name", "rot", "off"), PRODUCTION_RUNS)
def test_production_misses_by_the_clear_margin(
    name: str, rot: float, off: tuple[float, float, float]
) -> None:
    # Rule 11 of swarm_ca.core.fleet: the conflict ends clear of (1 + margin) R, not at R (the
    # corrected layer's misses are 30-31 m in these encounters; the oracle tables below).
    _, summary = _production(name, rot, off)
    margin = AvoidanceParams().clear_margin
    assert margin is not None
    assert summary.min_horizontal_m >= (1.0 + margin) * R_LAT_M


@pytest.mark.parametrize(("name", "rot", "off"), PRODUCTION_RUNS)
def test_production_closest_approach_time_is_the_thesis(
    name: str, rot: float, off: tuple[float, float, float]
) -> None:
    _, summary = _production(name, rot, off)
    assert abs(summary.t_cpa_s - THESIS_CPA_S[name]) <= 1.5


@pytest.mark.parametrize(
    ("name", "rot", "off"), [p for p in PRODUCTION_RUNS if p.values[0] == "headon"]
)
def test_production_head_on_turns_alike_and_climbs_apart(
    name: str, rot: float, off: tuple[float, float, float]
) -> None:
    # Thesis Ch. IV: turn commands of the same sign, flight-path commands of opposite sign.
    _, summary = _production(name, rot, off)
    assert summary.turn_sign[0] == summary.turn_sign[1]
    assert summary.turn_sign[0] in ("+", "-")
    assert set(summary.climb_sign) == {"+", "-"}


# ------------------------------------------------------------------ oracle scenario tables
# Reference rows copied from ../shared/oracle/results/scenario_table.md (thesis-exact mode) and
# ../shared/oracle/results/scenario_table_corrected.md (corrected mode), Octave 7.3 oracle.
# Columns used: commands first-last [s], CPA [s], min horizontal [m], min slant [m], dz at CPA
# [m] (one per pair), sign of the turn and flight-path commands per aircraft. The tables round
# to 0.1; CPA times are multiples of dt = 0.1 s.
OracleRow = tuple[
    Layer,
    str,
    int,
    Rates,
    float | None,
    tuple[float, float],
    float,
    float,
    float,
    tuple[float, ...],
    tuple[str, ...],
    tuple[str, ...],
]
ORACLE_ROWS: dict[str, OracleRow] = {
    # run: (layer, scenario, rot_deg, rates, distance, cmds, cpa, min_h, min_slant, dz, turn, fpa)
    "thesis headon": (
        "thesis",
        "headon",
        0,
        "none",
        None,
        (5.3, 7.6),
        19.7,
        30.1,
        31.1,
        (-7.9,),
        ("-", "-"),
        ("-", "+"),
    ),
    "thesis headon_all": (
        "thesis",
        "headon",
        0,
        "commands",
        None,
        (5.3, 5.7),
        19.8,
        46.6,
        46.7,
        (-3.2,),
        ("-", "-"),
        ("+/-", "+/-"),
    ),
    "thesis headon_d256": (
        "thesis",
        "headon",
        0,
        "none",
        256.0,
        (4.0, 6.4),
        18.5,
        31.7,
        32.7,
        (-8.2,),
        ("-", "-"),
        ("-", "+"),
    ),
    "thesis approaching": (
        "thesis",
        "approaching",
        0,
        "none",
        None,
        (17.5, 20.0),
        33.2,
        30.3,
        31.3,
        (-8.0,),
        ("-", "-"),
        ("-", "+"),
    ),
    "thesis abeam": (
        "thesis",
        "abeam",
        0,
        "none",
        None,
        (3.2, 14.8),
        26.8,
        30.8,
        30.8,
        (0.3,),
        ("+/-", "-"),
        ("+/-", "+/-"),
    ),
    "thesis abeam_rot45": (
        "thesis",
        "abeam",
        45,
        "none",
        None,
        (3.2, 6.5),
        23.7,
        30.3,
        31.4,
        (-8.2,),
        ("-", "-"),
        ("-", "+"),
    ),
    "thesis converging": (
        "thesis",
        "converging",
        0,
        "none",
        None,
        (17.7, 23.8),
        55.6,
        30.0,
        31.5,
        (-9.6,),
        ("-", "-"),
        ("-", "+"),
    ),
    "thesis threeship_rot45": (
        "thesis",
        "threeship",
        45,
        "none",
        None,
        (14.7, 17.5),
        31.4,
        30.7,
        30.7,
        (-6.8, 1.0, 7.8),
        ("+", "+", "+"),
        ("-", "+/-", "+/-"),
    ),
    "thesis threeship_all": (
        "thesis",
        "threeship",
        0,
        "commands",
        None,
        (14.7, 15.5),
        29.8,
        106.0,
        106.1,
        (-1.5, -0.4, 1.3),
        ("+/-", "+/-", "+/-"),
        ("+/-", "+/-", "-"),
    ),
    "corrected headon": (
        "corrected",
        "headon",
        0,
        "none",
        None,
        (5.3, 7.6),
        19.7,
        30.1,
        31.1,
        (-7.9,),
        ("-", "-"),
        ("-", "+"),
    ),
    "corrected abeam": (
        "corrected",
        "abeam",
        0,
        "none",
        None,
        (3.2, 25.0),
        33.6,
        28.2,
        41.2,
        (29.2,),
        ("+/-", "-"),
        ("+/-", "+/-"),
    ),
    "corrected abeam_rot45": (
        "corrected",
        "abeam",
        45,
        "none",
        None,
        (3.2, 6.5),
        23.7,
        30.4,
        31.5,
        (-8.2,),
        ("-", "-"),
        ("-", "+"),
    ),
    "corrected converging_all": (
        "corrected",
        "converging",
        0,
        "commands",
        None,
        (17.7, 18.2),
        55.6,
        37.4,
        37.5,
        (-2.1,),
        ("-", "-"),
        ("-", "+"),
    ),
    "corrected threeship": (
        "corrected",
        "threeship",
        0,
        "none",
        None,
        (14.7, 19.1),
        32.4,
        9.4,
        19.1,
        (-16.7, -2.5, 12.7),
        ("+", "+/-", "+"),
        ("-", "+", "+/-"),
    ),
    "corrected threeship_rot45_d413": (
        "corrected",
        "threeship",
        45,
        "none",
        412.9,
        (13.0, 15.7),
        29.8,
        30.3,
        30.5,
        (-8.5, -0.4, 8.1),
        ("+", "+", "+"),
        ("-", "+", "-"),
    ),
    "corrected threeship_all": (
        "corrected",
        "threeship",
        0,
        "commands",
        None,
        (14.7, 15.1),
        31.3,
        30.7,
        30.7,
        (-0.9, -0.2, 0.7),
        ("+", "+/-", "+"),
        ("-", "+", "-"),
    ),
}
# Not used: corrected threeship_rot45 (42 s of commands near cone tangency; our run leaves the
# oracle's trajectory by 1e-12 m at t = 31.4 s and the difference grows tenfold every 0.4 s,
# a chaotic amplification of rounding, not a discrete difference), and thesis threeship at
# rot 0 (below).

ROUNDED = 0.05 + 1e-6


@pytest.mark.parametrize("run", list(ORACLE_ROWS))
def test_thesis_layers_reproduce_the_oracle_scenario_table(run: str) -> None:
    layer, name, rot_deg, rates, distance, cmds, cpa, min_h, min_slant, dz, turn, fpa = ORACLE_ROWS[
        run
    ]
    sc = thesis_scenario(
        name, rot_rad=math.radians(rot_deg), rates=rates, distance_m=distance, layer=layer
    )
    s = summarize(simulate(sc))
    assert s.stopped is None
    assert s.cmd_first_s is not None
    assert s.cmd_last_s is not None
    assert s.cmd_first_s == pytest.approx(cmds[0], abs=1e-6)
    assert s.cmd_last_s == pytest.approx(cmds[1], abs=1e-6)
    assert s.t_cpa_s == pytest.approx(cpa, abs=1e-6)
    assert s.min_horizontal_m == pytest.approx(min_h, abs=ROUNDED)
    assert s.min_slant_m == pytest.approx(min_slant, abs=ROUNDED)
    assert [p.dz_at_cpa_m for p in s.pairs] == pytest.approx(list(dz), abs=ROUNDED)
    assert s.turn_sign == turn
    assert s.climb_sign == fpa


def test_thesis_threeship_stops_on_complex_p() -> None:
    # Oracle table: thesis threeship (rot 0) has 21 complex-p steps; Octave runs on with
    # undefined (complex) comparisons, which is not a faithful MATLAB run. The thesis-exact
    # layer stops there instead (FIXES O2), after commanding from 14.7 s like the oracle.
    res = simulate(thesis_scenario("threeship", layer="thesis"))
    assert res.stopped is not None
    assert "complex p" in res.stopped
    assert res.steps_flown < res.t_s.shape[0]
    s = summarize(res)
    assert s.cmd_first_s == pytest.approx(14.7, abs=1e-6)
    # The corrected layer flies the same state on (O2 defines it).
    assert simulate(thesis_scenario("threeship", layer="corrected")).stopped is None
