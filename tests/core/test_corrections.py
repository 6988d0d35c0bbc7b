"""Each switchable correction of the thesis code (CORRECTIONS.md), shown by a test.

Most tests switch one correction on over the thesis (``replace(THESIS, kN_...=True)``) and show
the difference at the function level (:func:`~swarm_ca.core.avoidance.decide`,
:func:`~swarm_ca.core.planes.plane_geometry`, :func:`~swarm_ca.core.aggregation.union_arcs`,
:func:`~swarm_ca.core.thesis.f_collisioncone4`); the corrections that live in ``mult_uas_aa``
(K3's lists, K4, K5, K6) are shown through the adapters in the two modes. Reference numbers come
from the Octave oracle (``/work/shared/oracle``) with ``ccaa_fixes('none')``, ``ccaa_fixes('Kn')``
or ``ccaa_fixes('all')`` as each comment says. Frame: x east, y north, z up (m); courses
counter-clockwise from east (rad); R = 30 m, VO = 10 m unless stated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from oracle_vectors import load_cases, mult_uas_aa_args

from swarm_ca.core.aggregation import (
    ConeList,
    arc_contains,
    merge_overlaps_thesis,
    sort_by_upper_bound,
    union_arcs,
)
from swarm_ca.core.avoidance import Decisions, GuidanceOptions, OwnFlags, decide
from swarm_ca.core.corrections import CORRECTED, THESIS, Corrections
from swarm_ca.core.guidance import heading_inside
from swarm_ca.core.planes import PairKinematics, plane_geometry
from swarm_ca.core.thesis import MultUasAA, ThesisCodeError, cc_pn_aa, f_collisioncone4

HALF_PI = math.pi / 2.0
TWO_PI = 2.0 * math.pi
R_LAT_M = 30.0
VO_M = 10.0


@dataclass(frozen=True)
class Craft:
    """One aircraft's state (an own-ship or an intruder)."""

    x_m: float
    y_m: float
    z_m: float
    speed_mps: float
    course_rad: float
    fpa_rad: float = 0.0
    accel_mps2: float = 0.0
    course_rate_radps: float = 0.0
    fpa_rate_radps: float = 0.0


def _through_psi(course_rad: float) -> float:
    # The oracle receives psi = pi/2 - alpha and turns it back; the round trip keeps the last bits
    # (and so exact ties) as the oracle has them.
    return -(-course_rad + HALF_PI) + HALF_PI


def _kinematics(own: Craft, intruders: Sequence[Craft]) -> PairKinematics:
    n = len(intruders)
    ones = np.ones(n)

    def col(name: str) -> np.ndarray:
        return np.array([getattr(c, name) for c in intruders], dtype=float)

    return PairKinematics(
        own_x_m=ones * own.x_m,
        own_y_m=ones * own.y_m,
        own_z_m=ones * own.z_m,
        own_speed_mps=ones * own.speed_mps,
        own_accel_mps2=ones * own.accel_mps2,
        own_course_rad=ones * _through_psi(own.course_rad),
        own_fpa_rad=ones * own.fpa_rad,
        x_m=col("x_m"),
        y_m=col("y_m"),
        z_m=col("z_m"),
        speed_mps=col("speed_mps"),
        accel_mps2=col("accel_mps2"),
        course_rad=np.array([_through_psi(c.course_rad) for c in intruders]),
        fpa_rad=col("fpa_rad"),
        course_rate_radps=col("course_rate_radps"),
        fpa_rate_radps=col("fpa_rate_radps"),
        r_lat_m=ones * R_LAT_M,
        vo_m=ones * VO_M,
    )


def _decide(own: Craft, intruders: Sequence[Craft], corr: Corrections) -> Decisions:
    """One own-ship's decision, fresh flags, thesis guidance (N = 2, no tie rule)."""
    return decide(
        _kinematics(own, intruders),
        np.zeros(len(intruders), dtype=np.int64),
        1,
        OwnFlags.fresh(1),
        corr,
        GuidanceOptions(nav_gain=2.0, tie_rel_tol=None),
    )


def _outputs(d: Decisions) -> dict[str, float]:
    """The decision in cc_pn_aa's terms (psidotc = -alphadotc)."""
    return {
        "psidotc": -float(d.course_rate_radps[0]),
        "gamdotc": float(d.fpa_rate_radps[0]),
        "acc": float(d.accel_mps2[0]),
        "violation": int(d.violation[0]),
        "evasion": int(d.evasion_h[0]),
        "evasionv": int(d.evasion_v[0]),
        "flag": int(d.bound_h[0]),
        "flagv": int(d.bound_v[0]),
        "conflict": int(d.conflict[0]),
    }


CLEAR = {
    "psidotc": 0.0,
    "gamdotc": 0.0,
    "acc": 0.0,
    "violation": 0,
    "evasion": 0,
    "evasionv": 0,
    "flag": 0,
    "flagv": 0,
    "conflict": 0,
}


def _assert_outputs(got: dict[str, float], want: dict[str, float]) -> None:
    for name, value in want.items():
        if isinstance(value, int):
            assert got[name] == value, f"{name}: {got}"
        else:
            assert got[name] == pytest.approx(value, rel=1e-9, abs=1e-12), f"{name}: {got}"


def _with(**switch: bool) -> Corrections:
    return replace(THESIS, **switch)


def _miss(own: Craft, intruder: Craft) -> tuple[float, float, float]:
    """Exact constant-velocity closest approach: (horizontal miss m, time s, dz at that time m)."""
    rel = np.array([intruder.x_m - own.x_m, intruder.y_m - own.y_m])
    v_own = own.speed_mps * math.cos(own.fpa_rad)
    v_int = intruder.speed_mps * math.cos(intruder.fpa_rad)
    vel = v_int * np.array([math.cos(intruder.course_rad), math.sin(intruder.course_rad)])
    vel -= v_own * np.array([math.cos(own.course_rad), math.sin(own.course_rad)])
    t_s = max(0.0, -float(rel @ vel) / float(vel @ vel))
    climb_mps = intruder.speed_mps * math.sin(intruder.fpa_rad) - own.speed_mps * math.sin(
        own.fpa_rad
    )
    dz_m = intruder.z_m - own.z_m + climb_mps * t_s
    return float(np.linalg.norm(rel + t_s * vel)), t_s, dz_m


def test_every_switch_is_covered_here() -> None:
    """The switches are exactly the corrections of CORRECTIONS.md; a new one needs a test here."""
    tags = {f.name.split("_")[0].upper() for f in fields(Corrections)}
    assert tags == {
        "K2",
        "K3",
        "K4",
        "K5",
        "K6",
        "K7",
        "K10",
        "K11",
        "K12",
        "K13",
        "K14",
        "K15",
        "K16",
        "O2",
    }
    assert THESIS.is_thesis
    assert not CORRECTED.is_thesis
    assert all(getattr(CORRECTED, f.name) for f in fields(Corrections))


# K2: the vertical-plane LOS elevation rate.


def _random_pairs(n: int, seed: int) -> PairKinematics:
    rng = np.random.default_rng(seed)
    zeros = np.zeros(n)
    return PairKinematics(
        own_x_m=zeros,
        own_y_m=zeros,
        own_z_m=zeros,
        own_speed_mps=rng.uniform(5.0, 25.0, n),
        own_accel_mps2=zeros,
        own_course_rad=rng.uniform(-math.pi, math.pi, n),
        own_fpa_rad=rng.uniform(-0.1, 0.1, n),
        x_m=rng.uniform(-200.0, 200.0, n),
        y_m=rng.uniform(-200.0, 200.0, n),
        z_m=rng.uniform(-20.0, 20.0, n),
        speed_mps=rng.uniform(5.0, 25.0, n),
        accel_mps2=zeros,
        course_rad=rng.uniform(-math.pi, math.pi, n),
        fpa_rad=rng.uniform(-0.1, 0.1, n),
        course_rate_radps=zeros,
        fpa_rate_radps=zeros,
        r_lat_m=zeros + R_LAT_M,
        vo_m=zeros + VO_M,
    )


def _los_elevation_rad(k: PairKinematics, t_s: float) -> NDArray[np.float64]:
    """atan2(dz, rh) after t_s of straight flight at constant velocity."""

    def velocity(
        speed: NDArray[np.float64], course: NDArray[np.float64], fpa: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        # Already float64; asarray gives the type numpy's ufunc stubs (dtype[Any]) do not.
        return np.asarray(
            speed
            * np.stack((np.cos(course) * np.cos(fpa), np.sin(course) * np.cos(fpa), np.sin(fpa))),
            dtype=np.float64,
        )

    rel_vel = velocity(k.speed_mps, k.course_rad, k.fpa_rad) - velocity(
        k.own_speed_mps, k.own_course_rad, k.own_fpa_rad
    )
    dx = k.x_m - k.own_x_m + rel_vel[0] * t_s
    dy = k.y_m - k.own_y_m + rel_vel[1] * t_s
    dz = k.z_m - k.own_z_m + rel_vel[2] * t_s
    return np.asarray(np.arctan2(dz, np.hypot(dx, dy)))


def test_k2_los_elevation_rate_is_the_derivative_of_the_elevation() -> None:
    """K2: phidot used |dv_h| (the relative speed) where the horizontal range rate belongs.

    The correction gives d/dt atan2(dz, rh) exactly; the thesis formula is off by a lot.
    """
    k = _random_pairs(2000, seed=2009)
    step_s = 1e-4
    fd_radps = (_los_elevation_rad(k, step_s) - _los_elevation_rad(k, -step_s)) / (2.0 * step_s)
    usable = np.hypot(k.x_m, k.y_m) > 5.0
    err_k2 = np.abs(plane_geometry(k, _with(k2_los_elevation_rate=True)).phi_rate_radps - fd_radps)
    err_thesis = np.abs(plane_geometry(k, THESIS).phi_rate_radps - fd_radps)
    assert np.max(err_k2[usable]) < 1e-7
    assert np.median(err_thesis[usable]) > 1e-3
    assert np.median(np.abs(fd_radps[usable])) < 3e-2


def test_k2_closing_intruder_above_gets_the_right_sign() -> None:
    """K2: the thesis term -|dv_h| dz has the wrong sign while the aircraft close.

    Head-on, level, 10 m above, 200 m ahead: the elevation grows at +280/40100 rad/s.
    """
    k = _kinematics(Craft(0, 0, 0, 14.0, 0.0), [Craft(200.0, 0.0, 10.0, 14.0, math.pi)])
    want_radps = 10.0 * 28.0 / (200.0**2 + 10.0**2)
    k2 = plane_geometry(k, _with(k2_los_elevation_rate=True)).phi_rate_radps[0]
    thesis = plane_geometry(k, THESIS).phi_rate_radps[0]
    assert k2 == pytest.approx(want_radps, rel=1e-12)
    assert thesis == pytest.approx(-want_radps, rel=1e-12)


# A head-on intruder (2) and an intruder to the north-west (1) whose cone [1.03, 1.28] rad does
# not contain the heading but sorts after intruder 2's cone (upper bounds wrapped to [0, 2*pi)).
SORT_OWN = Craft(0.0, 0.0, 0.0, 14.0, 0.0)
SORT_SIDE = Craft(-100.0, 300.0, 0.0, 10.0, 0.0)
SORT_HEAD_ON = Craft(300.0, 0.0, 3.0, 14.0, math.pi)


def _ccpn_scene(own: Craft, intruders: Sequence[Craft], *, corrected: bool) -> tuple[Any, ...]:
    n = len(intruders)
    zeros = np.zeros(n)
    return cc_pn_aa(
        own.x_m,
        own.y_m,
        own.z_m,
        own.speed_mps,
        own.accel_mps2,
        -own.course_rad + HALF_PI,
        own.fpa_rad,
        [c.x_m for c in intruders],
        [c.y_m for c in intruders],
        [c.z_m for c in intruders],
        [c.speed_mps for c in intruders],
        [c.accel_mps2 for c in intruders],
        [-c.course_rad + HALF_PI for c in intruders],
        [c.fpa_rad for c in intruders],
        [-c.course_rate_radps for c in intruders],
        [c.fpa_rate_radps for c in intruders],
        R_LAT_M,
        VO_M,
        0,
        0,
        0,
        0,
        0,
        zeros,
        corrected=corrected,
    )


# K3: the conflicting-intruder bookkeeping.


def test_k3_lists_the_intruder_whose_cone_contains_the_heading() -> None:
    """K3: cone indices after the sort were mapped to intruders through the unsorted counts.

    The head-on intruder 2 is the threat, but the thesis lists intruder 1 in both planes;
    corrected, intruder 2 is listed (Octave: 'none' lists [1]/[1], 'K3' and 'all' list [2]/[2]).
    """
    thesis = _ccpn_scene(SORT_OWN, [SORT_SIDE, SORT_HEAD_ON], corrected=False)
    corrected = _ccpn_scene(SORT_OWN, [SORT_SIDE, SORT_HEAD_ON], corrected=True)
    assert (thesis[9], list(thesis[10]), list(thesis[11])) == (1, [1], [1])
    assert (corrected[9], list(corrected[10]), list(corrected[11])) == (1, [2], [2])
    assert _ccpn_scene(SORT_OWN, [SORT_SIDE], corrected=True)[9] == 0
    assert _ccpn_scene(SORT_OWN, [SORT_HEAD_ON], corrected=True)[9] == 1


def test_k3_corrected_lists_fit_their_blocks_where_the_thesis_crashes() -> None:
    """K3: the thesis's list could hold duplicates and outgrow its block of Nuas-1+M slots.

    Every errors.json state stops the thesis with "nonconformant arguments"; corrected, every
    block lists distinct, valid intruders.
    """
    cases = load_cases("errors.json")
    assert cases
    for case in cases:
        args = mult_uas_aa_args(case["inputs"])
        with pytest.raises(ThesisCodeError, match="nonconformant"):
            MultUasAA()(*args)
        out = MultUasAA(corrected=True)(*args)
        n_uas = args[4].shape[0]
        n_nc = args[13].shape[0] if len(args) > 13 else 0
        block = n_uas - 1 + n_nc
        for lists in (out[11], out[12]):
            blocks = np.asarray(lists).reshape(n_uas, block)
            for j, row in enumerate(blocks):
                ids = row[row != 0].astype(int).tolist()
                assert len(ids) == len(set(ids))
                valid = {i + 1 for i in range(n_uas) if i != j} | {-(m + 1) for m in range(n_nc)}
                assert set(ids) <= valid


# K4: the DMAX range check.


def _k4_args(uas2_y_m: float, intruder_x_m: float) -> list[Any]:
    """UAS 1 east at the origin, UAS 2 flying north away from it, an intruder head-on 3 m up."""
    zeros = [0.0, 0.0]
    return [
        R_LAT_M,
        VO_M,
        400.0,
        0.1,
        [14.0, 14.0],
        [0.0, 50.0],
        [0.0, uas2_y_m],
        [0.0, 0.0],
        [0.0, HALF_PI],
        zeros,
        zeros,
        zeros,
        zeros,
        [14.0],
        [intruder_x_m],
        [0.0],
        [3.0],
        [math.pi],
        [0.0],
        [0.0],
        [0.0],
        [0.0],
    ]


def test_k4_keeps_the_command_against_a_close_noncooperative_intruder() -> None:
    """K4: the thesis checked r(1), UAS 2's 602 m, instead of the intruder's 150 m.

    Octave: 'none' zeroes UAS 1's command; 'K4' and 'all' keep it.
    """
    args = _k4_args(600.0, 150.0)
    own = Craft(0.0, 0.0, 0.0, 14.0, 0.0)
    avoided = _ccpn_scene(
        own,
        [Craft(50.0, 600.0, 0.0, 14.0, HALF_PI), Craft(150.0, 0.0, 3.0, 14.0, math.pi)],
        corrected=False,
    )
    assert avoided[9] == 1
    thesis = MultUasAA()(*args)
    assert list(thesis[10]) == [0.0, 0.0]
    assert list(thesis[0]) == [0.0, 0.0]
    np.testing.assert_allclose(thesis[6][:2], [602.07972893961482, 150.02999700059985], rtol=1e-12)
    corrected = MultUasAA(corrected=True)(*args)
    assert list(corrected[10]) == [1.0, 0.0]
    # Octave, ccaa_fixes('all').
    assert corrected[0][0] == pytest.approx(-0.14019164397246586, rel=1e-9)
    assert corrected[1][0] == pytest.approx(-0.2504396134799764, rel=1e-9)
    assert corrected[2][0] == pytest.approx(-2.5891767578524494, rel=1e-9)


def test_k4_drops_the_command_against_an_intruder_beyond_dmax() -> None:
    """K4: the thesis commanded on UAS 2's 304 m although the intruder is 450 m away.

    Octave: 'none' commands (alphadotc -0.016481403572890536); 'K4' and 'all' do not.
    """
    args = _k4_args(300.0, 450.0)
    thesis = MultUasAA()(*args)
    assert list(thesis[10]) == [1.0, 0.0]
    assert thesis[0][0] == pytest.approx(-0.016481403572890536, rel=1e-9)
    assert thesis[1][0] == pytest.approx(-0.0038157655626395413, rel=1e-9)
    corrected = MultUasAA(corrected=True)(*args)
    assert list(corrected[10]) == [0.0, 0.0]
    assert list(corrected[0]) == [0.0, 0.0]
    assert corrected[13]["vcK"] == [14.0, 14.0]


# K5: the pitch command integrates the coordinated flight-path-angle rate.


def test_k5_pitch_command_follows_the_coordinated_rate() -> None:
    """K5: tcK integrated gammadotc before the climb/dive coordination flipped its sign.

    UAS 1 (140, 0, -4) flies west, UAS 2 (-140, 0, -4.5) east, a non-cooperative intruder comes
    north from (0, -140, 0); the coordination flips UAS 2. Octave: 'none' gives tcK =
    [-0.0013987014225385519, -0.0013467562220169662] against gammadotc = [-0.013987..,
    +0.013467..]; 'K5' gives tcK_2 = +0.0013467562220169662.
    """
    zeros = [0.0, 0.0]
    args: list[Any] = [
        R_LAT_M,
        VO_M,
        400.0,
        0.1,
        [14.0, 14.0],
        [140.0, -140.0],
        [0.0, 0.0],
        [-4.0, -4.5],
    ]
    args += [[math.pi, 0.0], zeros, zeros, zeros, zeros]
    args += [[14.0], [0.0], [-140.0], [0.0], [HALF_PI], [0.0], [0.0], [0.0], [0.0]]
    thesis = MultUasAA()(*args)
    assert list(thesis[10]) == [1.0, 1.0]
    np.testing.assert_allclose(thesis[1], [-0.013987014225385518, 0.013467562220169661], rtol=1e-9)
    np.testing.assert_allclose(
        thesis[4], [-0.0013987014225385519, -0.0013467562220169662], rtol=1e-9
    )
    assert thesis[4][1] * thesis[1][1] < 0.0
    corrected = MultUasAA(corrected=True)(*args)
    assert list(corrected[10]) == [1.0, 1.0]
    np.testing.assert_allclose(corrected[4], corrected[1] * 0.1, rtol=1e-12)
    np.testing.assert_allclose(
        corrected[1], [0.016655298403091209, -0.01524151411235062], rtol=1e-9
    )


def _headon_pitch_steps(*, corrected: bool, n_steps: int = 120) -> tuple[int, list[int]]:
    """Ideal simulation of the thesis head-on (as ideal_sim.m, rates reported as zero).

    Returns the commanded steps and, per UAS, the steps where tcK moved against gammadotc.
    """
    dt_s = 0.1
    start_m = 14.0 * 19.5
    course = np.array([0.0, math.pi])
    x = -start_m * np.cos(course)
    y = np.zeros(2)
    z = np.zeros(2)
    speed = np.full(2, 14.0)
    fpa = np.zeros(2)
    zeros = np.zeros(2)
    f = MultUasAA(corrected=corrected)
    commanded = 0
    against = [0, 0]
    for _ in range(n_steps):
        tck_before = np.array(f.state["tcK"]) if f.state else fpa.copy()
        out = f(R_LAT_M, VO_M, 400.0, dt_s, speed, x, y, z, course, fpa, zeros, zeros, zeros)
        tck = np.asarray(out[4])
        for j in range(2):
            if out[10][j] >= 1:
                commanded += 1
                if (tck[j] - tck_before[j]) * out[1][j] < 0.0:
                    against[j] += 1
        x = x + speed * np.cos(fpa) * np.cos(course) * dt_s
        y = y + speed * np.cos(fpa) * np.sin(course) * dt_s
        z = z + speed * np.sin(fpa) * dt_s
        course = course + out[0] * dt_s
        fpa = fpa + out[1] * dt_s
        speed = speed + out[2] * dt_s
    return commanded, against


def test_k5_headon_simulation_pitch_never_moves_against_the_command_when_corrected() -> None:
    """K5 evidence: in the thesis head-on, UAS 2's tcK moves against its gammadotc."""
    commanded, against = _headon_pitch_steps(corrected=False)
    assert commanded > 0
    assert against[0] == 0
    assert against[1] > 0
    commanded, against = _headon_pitch_steps(corrected=True)
    assert commanded > 0
    assert against == [0, 0]


# K6: growth of the persistent state by more than one UAS per call.


def _mult(*columns: list[float]) -> list[Any]:
    """mult_uas_aa arguments from (V, x, y, z, alpha, gamma) columns, zero rates."""
    zeros = [0.0] * len(columns[0])
    return [R_LAT_M, VO_M, 400.0, 0.1, *columns, zeros, zeros, zeros]


def test_k6_state_grows_by_two_uas_in_one_call() -> None:
    """K6: tcK/vcK grew as column times row, a dim_add x dim_add matrix.

    The thesis stops (Octave: "horizontal dimensions mismatch (1x2 vs 2x2)"); corrected, plain
    concatenation. Octave, ccaa_fixes('all'): two UAS, then UAS 3 (head-on at UAS 1) and UAS 4
    in one call.
    """
    start = _mult([14.0, 14.0], [0.0, 100.0], [0.0, 1000.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    grown = _mult(
        [14.0, 14.0, 12.0, 16.0],
        [0.0, 100.0, 250.0, -100.0],
        [0.0, 1000.0, 0.0, -1000.0],
        [0.0, 0.0, 3.0, 0.0],
        [0.0, 0.0, math.pi, 0.0],
        [0.0, 0.0, 0.02, 0.01],
    )
    thesis = MultUasAA()
    thesis(*start)
    with pytest.raises(ThesisCodeError, match="K6"):
        thesis(*grown)
    f = MultUasAA(corrected=True)
    f(*start)
    out = f(*grown)
    want: dict[int, list[float]] = {
        0: [-0.045485047998072577, 0.0, -0.052698196694738748, 0.0],
        1: [0.0093452826762308715, 0.0, -0.060816983230216344, 0.0],
        2: [-0.15010146579753783, 0.0, -0.24692242849998045, 0.0],
        4: [0.00093452826762308722, 0.0, 0.013918301676978367, 0.01],
        5: [13.984989853420247, 14.0, 11.975307757150002, 16.0],
        10: [1.0, 0.0, 1.0, 0.0],
        11: [3, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0],
        12: [3, 0, 0, 0, 0, 0, 1, 2, 4, 0, 0, 0],
    }
    for k, value in want.items():
        np.testing.assert_allclose(out[k], value, rtol=1e-9, atol=1e-12, err_msg=str(k))
    assert out[13]["flagv"] == [2.0, 0.0, 1.0, 0.0]


# K7: full-circle cones.

FAST_OWN = Craft(0.0, 0.0, 0.0, 10.0, 0.0)
FAST_INTRUDER = Craft(64.7, -6.5, -7.3, 28.0, 2.94, fpa_rad=0.18)


def test_k7_full_circle_cone_is_a_horizontal_conflict() -> None:
    """K7: a fast intruder leaves no escaping heading; the thesis dropped its cone (2*pi, 0).

    With K7 the horizontal plane is in conflict without a bound and the vertical plane acts.
    Octave: 'none' no conflict; 'K7' gamdotc 0.025125297301162516, acc -1.0369080512769848.
    """
    th_rad = math.atan2(FAST_INTRUDER.y_m, FAST_INTRUDER.x_m)
    rh_m = math.hypot(FAST_INTRUDER.x_m, FAST_INTRUDER.y_m)
    cone = f_collisioncone4(
        _through_psi(FAST_INTRUDER.course_rad) - th_rad,
        FAST_OWN.speed_mps / (FAST_INTRUDER.speed_mps * math.cos(FAST_INTRUDER.fpa_rad)),
        R_LAT_M / math.sqrt(rh_m**2 - R_LAT_M**2),
        0.0,
        0.0,
        0.0,
    )
    assert cone[:2] == ([TWO_PI], [0.0])
    miss_m, t_s, dz_m = _miss(FAST_OWN, FAST_INTRUDER)
    assert miss_m < R_LAT_M
    assert t_s > 0.0
    assert abs(dz_m) < VO_M

    thesis = _decide(FAST_OWN, [FAST_INTRUDER], THESIS)
    _assert_outputs(_outputs(thesis), CLEAR)
    assert not thesis.horizontal.plane_conflict[0]
    k7 = _decide(FAST_OWN, [FAST_INTRUDER], _with(k7_full_circle_conflict=True))
    assert k7.horizontal.plane_conflict[0]
    assert k7.listed_h[0]
    _assert_outputs(
        _outputs(k7),
        {
            "psidotc": 0.0,
            "gamdotc": 0.025125297301162516,
            "acc": -1.0369080512769848,
            "violation": 0,
            "evasion": 0,
            "evasionv": 1,
            "flag": 0,
            "flagv": 2,
            "conflict": 1,
        },
    )


# K10: the exact cone for nu < 1 (own-ship slower than the intruder).


def _inside_any(up: list[float], dn: list[float], eta_rad: float) -> bool:
    """Heading relative to the LOS inside some cone, as check_cone_geometry.m tests it."""
    for hi, lo in zip(up, dn, strict=True):
        while hi < lo:
            hi += TWO_PI
        while hi > lo + TWO_PI:
            hi -= TWO_PI
        e = eta_rad
        while e < lo:
            e += TWO_PI
        while e > lo + TWO_PI:
            e -= TWO_PI
        if e <= hi:
            return True
    return False


def _k10_case(
    range_m: float, mu_rad: float, intruder_mps: float, heading_rad: float
) -> tuple[tuple[list[float], ...], tuple[list[float], ...], float, float]:
    """Intruder on the +x axis (LOS 0), own-ship 10 m/s at the origin."""
    p = R_LAT_M / math.sqrt(range_m**2 - R_LAT_M**2)
    nu = 10.0 / intruder_mps
    thesis = f_collisioncone4(mu_rad, nu, p, 0.0, 0.0, 0.0)
    exact = f_collisioncone4(mu_rad, nu, p, 0.0, 0.0, 0.0, corrected=True)
    miss_m, t_s, _ = _miss(
        Craft(0.0, 0.0, 0.0, 10.0, heading_rad), Craft(range_m, 0.0, 0.0, intruder_mps, mu_rad)
    )
    return thesis, exact, miss_m, t_s


def test_k10_no_false_split_cone_for_a_slower_own_ship() -> None:
    """K10 (a): a1 + a2 > 0 with zeta <= (a1 + a2)/2 gave a split cone of negative width.

    r = 115 m, mu = 0.71 rad, nu = 10/12, heading -0.18 rad: the intruder passes 114.7 m away,
    yet the thesis "cone" contains the heading. Octave f_collisioncone4(..., false/true).
    """
    thesis, exact, miss_m, _ = _k10_case(115.0, 0.71, 12.0, -0.18)
    assert miss_m > 100.0
    np.testing.assert_allclose(thesis[0], [-5.475083460650997, 1.4292909529997193], rtol=1e-12)
    np.testing.assert_allclose(thesis[1], [1.1844560043304988, -3.4218488038588069], rtol=1e-12)
    assert _inside_any(thesis[0], thesis[1], -0.18)
    assert exact[:2] == ([], [])


def test_k10_near_cone_found_for_a_slower_own_ship() -> None:
    """K10 (b): zeta > |a1 + a2|/2 returned no cone although a near cone exists.

    r = 36 m, mu = -1.47 rad, nu = 10/11, heading -0.97 rad: the intruder passes 18.4 m away
    after 5.9 s. Octave: thesis [] , K10 up 0.21362393158587212, dn -1.3849950185001743.
    """
    thesis, exact, miss_m, t_s = _k10_case(36.0, -1.47, 11.0, -0.97)
    assert miss_m < R_LAT_M
    assert t_s > 5.0
    assert thesis[:2] == ([], [])
    np.testing.assert_allclose(exact[0], [0.21362393158587212], rtol=1e-12)
    np.testing.assert_allclose(exact[1], [-1.3849950185001743], rtol=1e-12)
    assert _inside_any(exact[0], exact[1], -0.97)


# K11: bound rates sorted together with the bounds.


def test_k11_guidance_uses_the_rates_of_the_containing_cone() -> None:
    """K11: after sorting the cones, the rates stayed in the unsorted order.

    In the sorting scene the cone that contains the heading is intruder 2's; with K11 the command
    is the one intruder 2 alone produces. Octave: 'none' psidotc 0.029693914305272601 on
    flag 2; 'K11' psidotc 0.036769145122986707 on flag 1, as intruder 2 alone.
    """
    thesis = _outputs(_decide(SORT_OWN, [SORT_SIDE, SORT_HEAD_ON], THESIS))
    k11 = _outputs(_decide(SORT_OWN, [SORT_SIDE, SORT_HEAD_ON], _with(k11_sorted_rates=True)))
    alone = _outputs(_decide(SORT_OWN, [SORT_HEAD_ON], THESIS))
    _assert_outputs(
        thesis,
        {
            "psidotc": 0.029693914305272601,
            "gamdotc": -0.010528931050966825,
            "acc": 0.092062855447786113,
            "flag": 2,
            "flagv": 2,
            "conflict": 1,
        },
    )
    want = {
        "psidotc": 0.036769145122986707,
        "gamdotc": -0.010044275383576809,
        "acc": -0.11810074300063869,
        "violation": 0,
        "evasion": 1,
        "evasionv": 1,
        "flag": 1,
        "flagv": 1,
        "conflict": 1,
    }
    _assert_outputs(k11, want)
    _assert_outputs(alone, want)


# K12: the heading-inside-cone test.


def test_k12_wide_cone_straddling_the_wrap_contains_the_heading() -> None:
    """K12: the wrapped term required up_norm <= -3*pi/2, which misses wide cones.

    Heading 3.042 rad, cone 0.50 -> -0.30 rad counter-clockwise (5.48 rad wide).
    """
    up, dn, heading = np.array([-0.30]), np.array([0.50]), np.array([3.042])
    assert not heading_inside(up, dn, heading, test="thesis_h")[0]
    assert not heading_inside(up, dn, heading, test="thesis_v")[0]
    assert heading_inside(up, dn, heading, test="complete")[0]
    assert arc_contains(dn, up, heading)[0]


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-TWO_PI, TWO_PI),
    st.floats(1e-3, TWO_PI - 1e-3),
    st.floats(-math.pi, math.pi),
)
def test_k12_complete_test_is_arc_membership(
    dn_rad: float, width_rad: float, heading: float
) -> None:
    """The corrected test is "the arc [dn, up] contains the heading modulo 2*pi"."""
    up_rad = dn_rad + width_rad
    gap = min(
        abs(math.remainder(heading - dn_rad, TWO_PI)), abs(math.remainder(heading - up_rad, TWO_PI))
    )
    assume(gap > 1e-9)
    for up_shift in (-TWO_PI, 0.0, TWO_PI):
        up = np.array([up_rad + up_shift])
        if abs(up[0]) > 3.0 * math.pi:
            continue
        got = heading_inside(up, np.array([dn_rad]), np.array([heading]), test="complete")[0]
        want = arc_contains(np.array([dn_rad]), up, np.array([heading]))[0]
        assert got == want


K12_OWN = Craft(0.0, 0.0, 0.0, 16.0, 3.12)
K12_INTRUDER = Craft(-37.9, -34.1, 5.9, 10.0, 0.53)


def test_k12_detects_a_close_conflict_the_thesis_missed() -> None:
    """Own-ship west at 16 m/s, intruder 51 m ahead-left: miss 26.4 m after 1.7 s.

    Octave: 'none' no conflict; 'K12' psidotc -0.47553833285232905 (no saturation: acc -50).
    """
    miss_m, t_s, _ = _miss(K12_OWN, K12_INTRUDER)
    assert miss_m < R_LAT_M
    assert t_s > 1.0
    _assert_outputs(_outputs(_decide(K12_OWN, [K12_INTRUDER], THESIS)), CLEAR)
    _assert_outputs(
        _outputs(_decide(K12_OWN, [K12_INTRUDER], _with(k12_complete_inside_test=True))),
        {
            "psidotc": -0.47553833285232905,
            "gamdotc": 0.13155919230643195,
            "acc": -50.239762561507497,
            "violation": 0,
            "evasion": 1,
            "evasionv": 1,
            "flag": 1,
            "flagv": 1,
            "conflict": 1,
        },
    )


# K13: vertical plane, intruders behind flying against the own heading.


def test_k13_diverging_intruder_behind_does_not_hide_the_head_on_one() -> None:
    """K13: behind the own-ship, an intruder flying west was modelled as following it.

    Own-ship east at 12 m/s; A 120 m behind flying west at 20 m/s; B 300 m ahead head-on. In the
    thesis A's spurious vertical cone merges with B's and hides the conflict; with K13 the
    decision is B's alone. Octave: 'none' no conflict; 'K13' = B alone, psidotc
    0.048184052593868057, gamdotc -0.010102332307298002.
    """
    own = Craft(0.0, 0.0, 0.0, 12.0, 0.0)
    behind = Craft(-120.0, 0.0, 2.0, 20.0, math.pi)
    ahead = Craft(300.0, 10.0, 3.0, 14.0, math.pi)
    _assert_outputs(_outputs(_decide(own, [behind, ahead], THESIS)), CLEAR)
    want = {
        "psidotc": 0.048184052593868057,
        "gamdotc": -0.010102332307298002,
        "acc": -0.18477065474533244,
        "violation": 0,
        "evasion": 1,
        "evasionv": 1,
        "flag": 1,
        "flagv": 1,
        "conflict": 1,
    }
    k13 = _with(k13_backward_vertical=True)
    _assert_outputs(_outputs(_decide(own, [behind, ahead], k13)), want)
    _assert_outputs(_outputs(_decide(own, [ahead], k13)), want)
    _assert_outputs(_outputs(_decide(own, [ahead], THESIS)), want)


# K14: cone aggregation.

K14_OWN = Craft(0.0, 0.0, 0.0, 14.0, 0.0)
K14_AWAY = Craft(219.0, -169.0, 3.0, 14.0, 2.09)
K14_THREAT = Craft(194.0, 53.0, 3.0, 14.0, -2.55)


def test_k14_thesis_merge_loses_the_cone_that_contains_the_heading() -> None:
    """K14: the pairwise overlap merge is not a union.

    Absolute cones of the K14 scene (Octave, f_collisioncone4 plus the LOS angle): intruder 1
    -0.48021104440490864 -> -6.328742934615132 (does not contain heading 0), intruder 2
    -0.35767909452900953 -> 0.24124642344131025 (contains it). The thesis merge turns both into
    intruder 1's arc; the union is -0.480 -> 0.241.
    """
    cones = ConeList(
        seg=np.array([0, 0]),
        pair=np.array([0, 1]),
        up_rad=np.array([-6.328742934615132, 0.24124642344131025]),
        dn_rad=np.array([-0.48021104440490864, -0.35767909452900953]),
        up_rate_radps=np.array([-0.004, 0.032]),
        dn_rate_radps=np.array([-0.042, -0.048]),
    )
    heading = np.zeros(2)
    assert arc_contains(cones.dn_rad, cones.up_rad, heading).tolist() == [False, True]
    ordered = sort_by_upper_bound(cones, sort_rates=True)
    merged = merge_overlaps_thesis(ordered, 1)
    assert not arc_contains(merged.dn_rad, merged.up_rad, heading).any()
    union = union_arcs(ordered, 1)
    assert not union.full[0]
    assert arc_contains(union.cones.dn_rad, union.cones.up_rad, heading).all()
    np.testing.assert_allclose(union.cones.dn_rad, -0.48021104440490864, rtol=1e-15)
    np.testing.assert_allclose(union.cones.up_rad, 0.24124642344131025, rtol=1e-15)


def test_k14_union_detects_the_conflict_the_merge_missed() -> None:
    """The scene: intruder 2 passes 5.9 m away after 7.5 s; the thesis commands nothing.

    Octave: 'none' no conflict; 'K14' psidotc -0.0077933427131876253.
    """
    miss_m, t_s, _ = _miss(K14_OWN, K14_THREAT)
    assert miss_m < 10.0
    assert t_s > 5.0
    intruders = [K14_AWAY, K14_THREAT]
    _assert_outputs(_outputs(_decide(K14_OWN, intruders, THESIS)), CLEAR)
    _assert_outputs(
        _outputs(_decide(K14_OWN, intruders, _with(k14_exact_union=True))),
        {
            "psidotc": -0.0077933427131876253,
            "gamdotc": -0.021944219836687571,
            "acc": -0.017935972308466722,
            "violation": 0,
            "evasion": 1,
            "evasionv": 1,
            "flag": 1,
            "flagv": 1,
            "conflict": 1,
        },
    )


# K15: own-ship inside the projected vertical rectangle.


def test_k15_nearly_abeam_intruder_has_no_vertical_cone() -> None:
    """K15: with |along-track| < R and |dz| < VO the hockey-puck circle is meaningless.

    Intruder at (10, 200, 2) m crossing at 20 m/s: the thesis climbs/dives on a vertical cone of
    the meaningless circle; with K15 the vertical plane is in conflict without a cone and only
    the horizontal plane commands. Octave: 'none' gamdotc -0.0042183776041817087; 'K15' 0.
    """
    own = Craft(0.0, 0.0, 0.0, 14.0, 0.0)
    crossing = Craft(10.0, 200.0, 2.0, 20.0, math.atan2(-200.0, 177.2))
    thesis = _decide(own, [crossing], THESIS)
    _assert_outputs(
        _outputs(thesis),
        {
            "psidotc": 0.054434129063562223,
            "gamdotc": -0.0042183776041817087,
            "acc": -0.62048609842984914,
            "evasionv": 1,
            "flagv": 1,
            "conflict": 1,
        },
    )
    assert len(thesis.vertical.cones) == 1
    k15 = _decide(own, [crossing], _with(k15_vertical_rectangle=True))
    assert len(k15.vertical.cones) == 0
    assert k15.vertical.plane_conflict[0]
    _assert_outputs(
        _outputs(k15),
        {
            "psidotc": 0.054434129063562223,
            "gamdotc": 0.0,
            "acc": -0.61924761250113791,
            "violation": 0,
            "evasion": 1,
            "evasionv": 0,
            "flag": 1,
            "flagv": 0,
            "conflict": 1,
        },
    )


def test_k15_exactly_abeam_intruder_is_defined() -> None:
    """Exactly abeam at the same height: rRv = 0, pv = 0/0; the thesis stops ('N2_up')."""
    own = Craft(0.0, 0.0, 0.0, 14.0, 0.0)
    abeam = Craft(0.0, 600.0, 0.0, 14.0, HALF_PI)
    thesis = _decide(own, [abeam], THESIS)
    assert not thesis.cone_defined_v[0]
    k15 = _decide(own, [abeam], _with(k15_vertical_rectangle=True))
    assert k15.vertical.plane_conflict[0]
    _assert_outputs(_outputs(k15), CLEAR)
    with pytest.raises(ThesisCodeError, match="K15"):
        _ccpn_scene(own, [abeam], corrected=False)
    assert _ccpn_scene(own, [abeam], corrected=True)[:3] == (0.0, 0.0, 0.0)


# K16: the guidance bound is latched by the cone that contains the heading.


def _rotated(rot_rad: float, intruders: Sequence[Craft]) -> tuple[Craft, list[Craft]]:
    c, s = math.cos(rot_rad), math.sin(rot_rad)
    own = Craft(0.0, 0.0, 0.0, 14.0, rot_rad)
    return own, [
        Craft(
            c * i.x_m - s * i.y_m, s * i.x_m + c * i.y_m, i.z_m, i.speed_mps, i.course_rad + rot_rad
        )
        for i in intruders
    ]


K16_A = Craft(300.0, 10.0, 0.0, 14.0, math.pi + 0.02)
K16_B = Craft(50.0, 150.0, 0.0, 14.0, -1.8708)


@pytest.mark.parametrize("rot_rad", [0.0, 4.95])
def test_k16_turn_direction_does_not_depend_on_the_scene_orientation(rot_rad: float) -> None:
    """K16: the first cone in the sorted loop latched the bound, containing the heading or not.

    A alone gives psidotc +0.0448 at every orientation; with B (not itself a threat) the
    correction keeps it, while every correction but K16 steers to the other bound after
    rotating the scene by 4.95 rad. Octave ('all' / all but K16).
    """
    own, (a, b) = _rotated(rot_rad, [K16_A, K16_B])
    corrected = _outputs(_decide(own, [a, b], CORRECTED))
    alone = _outputs(_decide(own, [a], CORRECTED))
    assert alone["psidotc"] == pytest.approx(0.044768277078436357, rel=1e-9)
    assert corrected["psidotc"] == pytest.approx(0.044768277078436357, rel=1e-9)
    assert corrected["flag"] == alone["flag"] == 1
    no_k16 = _outputs(_decide(own, [a, b], replace(CORRECTED, k16_latch_containing_cone=False)))
    if rot_rad == 0.0:
        assert no_k16["psidotc"] == pytest.approx(0.044768277078436357, rel=1e-9)
        assert no_k16["flag"] == 1
    else:
        assert no_k16["psidotc"] == pytest.approx(-0.028428443316423826, rel=1e-9)
        assert no_k16["acc"] == pytest.approx(-3.6735675934881904, rel=1e-9)
        assert no_k16["flag"] == 2


# O2: intruder horizontally inside R.


def test_o2_violation_is_the_protected_cylinder() -> None:
    """O2: the violation test was a sphere (r <= R), not the protected cylinder.

    rh = 29 m, dz = 9.5 m (r = 30.5 m) was no violation, and p = R/sqrt(rh^2 - R^2) became
    complex. With O2 it is a loss of separation.
    """
    own = Craft(0.0, 0.0, 0.0, 14.0, 0.0)
    inside = Craft(29.0, 0.0, 9.5, 14.0, math.pi)
    thesis = _decide(own, [inside], THESIS)
    assert thesis.violation[0] == 0
    assert np.isnan(plane_geometry(_kinematics(own, [inside]), THESIS).p[0])
    o2 = _decide(own, [inside], _with(o2_cylinder_violation=True))
    _assert_outputs(_outputs(o2), {**CLEAR, "violation": 1})


def test_o2_vertically_clear_intruder_within_r_puts_the_horizontal_plane_in_conflict() -> None:
    """O2: vertically clear but horizontally within R (rh = 20 m, dz = 15 m).

    No horizontal cone; the horizontal plane is in conflict and the vertical plane decides;
    everything stays real. Octave 'O2': psidotc 0.048121611201332834.
    """
    own = Craft(0.0, 0.0, 0.0, 14.0, 0.0)
    overhead = Craft(20.0, 0.0, 15.0, 14.0, math.pi)
    ahead = Craft(300.0, 10.0, 3.0, 14.0, math.pi)
    o2 = _decide(own, [overhead, ahead], _with(o2_cylinder_violation=True))
    assert o2.horizontal.plane_conflict.tolist() == [True, False]
    assert o2.listed_h.tolist() == [True, True]
    _assert_outputs(
        _outputs(o2),
        {
            "psidotc": 0.048121611201332834,
            "gamdotc": 1.1050873941618505e-15,
            "acc": -0.1841809824898413,
            "violation": 0,
            "evasion": 1,
            "evasionv": 1,
            "flag": 1,
            "flagv": 1,
            "conflict": 1,
        },
    )
    thesis = _decide(own, [overhead, ahead], THESIS)
    assert not thesis.horizontal.plane_conflict[0]
    with pytest.raises(ThesisCodeError, match="O2"):
        _ccpn_scene(own, [overhead, ahead], corrected=False)
