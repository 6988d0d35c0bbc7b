"""Properties of the thesis-shaped adapters (cone membership, finite output).

Cone membership agrees with exact closest approach, and finite input gives finite output or a
ThesisCodeError naming the cause.

Frame: x east, y north, z up (m); courses counter-clockwise from east (rad).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarm_ca.core.thesis import MultUasAA, ThesisCodeError, cc_pn_aa, f_collisioncone4

TWO_PI = 2.0 * math.pi
HALF_PI = math.pi / 2.0

angles = st.floats(-math.pi, math.pi)
small_fpa = st.floats(-0.3, 0.3)


def _inside_some_cone(up: list[float], dn: list[float], eta_rad: float) -> bool:
    """Heading relative to the LOS inside some cone (counter-clockwise from dn to up).

    The full circle (2*pi, 0) contains every heading.
    """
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


@st.composite
def encounters(draw: st.DrawFn, *, own_faster: bool) -> dict[str, float]:
    """One own-ship/intruder pair in the horizontal plane, own-ship outside the circle."""
    r_lat_m = draw(st.floats(5.0, 60.0))
    own_fpa = draw(small_fpa)
    int_fpa = draw(small_fpa)
    own_speed_mps = draw(st.floats(1.0, 40.0))
    if own_faster:
        ratio = draw(st.floats(0.02, 1.0))
        int_speed_mps = own_speed_mps * math.cos(own_fpa) / math.cos(int_fpa) * ratio
    else:
        int_speed_mps = draw(st.floats(1.0, 40.0))
    return {
        "r_lat_m": r_lat_m,
        "range_m": r_lat_m * draw(st.floats(1.01, 30.0)),
        "los_rad": draw(angles),
        "own_course_rad": draw(angles),
        "int_course_rad": draw(angles),
        "own_fpa_rad": own_fpa,
        "int_fpa_rad": int_fpa,
        "own_speed_mps": own_speed_mps,
        "int_speed_mps": int_speed_mps,
    }


def _membership_agrees_with_cpa(e: dict[str, float], *, corrected: bool) -> None:
    r_lat, r, th = e["r_lat_m"], e["range_m"], e["los_rad"]
    own_h_mps = e["own_speed_mps"] * math.cos(e["own_fpa_rad"])
    int_h_mps = e["int_speed_mps"] * math.cos(e["int_fpa_rad"])
    rel = np.array([r * math.cos(th), r * math.sin(th)])
    vel = int_h_mps * np.array([math.cos(e["int_course_rad"]), math.sin(e["int_course_rad"])])
    vel -= own_h_mps * np.array([math.cos(e["own_course_rad"]), math.sin(e["own_course_rad"])])
    speed2 = float(vel @ vel)
    assume(speed2 > 1e-6)
    t_cpa_s = -float(rel @ vel) / speed2
    miss_m = float(np.linalg.norm(rel + max(t_cpa_s, 0.0) * vel))
    assume(abs(t_cpa_s) > 0.01)
    assume(abs(miss_m - r_lat) > 0.01 + 1e-4 * r_lat)
    in_conflict = t_cpa_s > 0.0 and miss_m < r_lat

    # The cone inputs as cc_pn_aa computes them.
    mu_rad = e["int_course_rad"] - th
    nu = (e["own_speed_mps"] * math.cos(e["own_fpa_rad"])) / (
        e["int_speed_mps"] * math.cos(e["int_fpa_rad"])
    )
    # At nu = 1 exactly the cone degenerates to bounds almost exactly 2*pi apart around the apex
    # of zero relative velocity: empty, and dropped by cc_pn_aa's width filter (CORRECTIONS K7).
    assume(abs(nu - 1.0) > 1e-9)
    p = r_lat / math.sqrt(r**2 - r_lat**2)
    up, dn, _, _ = f_collisioncone4(mu_rad, nu, p, 0.0, 0.0, 0.0, corrected=corrected)
    inside = _inside_some_cone(up, dn, e["own_course_rad"] - th)
    assert inside == in_conflict, (up, dn, miss_m, t_cpa_s, nu)


@settings(max_examples=400, deadline=None)
@given(encounters(own_faster=False))
def test_corrected_cone_membership_is_exact_closest_approach(e: dict[str, float]) -> None:
    """Corrected layer (K10, K7): membership is exact for every speed ratio."""
    _membership_agrees_with_cpa(e, corrected=True)


@settings(max_examples=400, deadline=None)
@given(encounters(own_faster=True))
def test_thesis_cone_membership_is_exact_when_the_own_ship_is_faster(e: dict[str, float]) -> None:
    """Thesis-exact layer: the cone test is exact for nu >= 1 (FIXES K10)."""
    inv_nu = (e["int_speed_mps"] * math.cos(e["int_fpa_rad"])) / (
        e["own_speed_mps"] * math.cos(e["own_fpa_rad"])
    )
    assume(inv_nu <= 1.0)
    _membership_agrees_with_cpa(e, corrected=False)


# Finite output for finite input. Most scenes are aimed at a common point, so that many are in
# conflict; now and then one aircraft is stationary (which the adapters must refuse).

positions = st.floats(-500.0, 500.0)
heights = st.one_of(st.just(0.0), st.floats(-20.0, 20.0))
speeds = st.floats(5.0, 25.0)
rates = st.floats(-0.2, 0.2)
accels = st.floats(-2.0, 2.0)


@st.composite
def scenes(draw: st.DrawFn, n: int) -> dict[str, np.ndarray]:
    """Columns x, y, z, V, course, fpa, vdot, course rate, fpa rate of n aircraft."""

    def col(strategy: st.SearchStrategy[float]) -> np.ndarray:
        return np.array(draw(st.lists(strategy, min_size=n, max_size=n)), dtype=float)

    speed = col(speeds)
    course = col(angles)
    if draw(st.booleans()):
        # Aimed: every aircraft would reach the same point (within 40 m) at the same time.
        t_s = draw(st.floats(2.0, 30.0))
        aim_x, aim_y = draw(positions), draw(positions)
        x = aim_x - speed * t_s * np.cos(course) + col(st.floats(-40.0, 40.0))
        y = aim_y - speed * t_s * np.sin(course) + col(st.floats(-40.0, 40.0))
    else:
        x, y = col(positions), col(positions)
    if draw(st.booleans()) and draw(st.booleans()) and draw(st.booleans()):
        speed[draw(st.integers(0, n - 1))] = 0.0
    zero_rates = draw(st.booleans())
    return {
        "x": x,
        "y": y,
        "z": col(heights),
        "V": speed,
        "course": course,
        "fpa": col(st.floats(-0.08, 0.08)),
        "vdot": np.zeros(n) if zero_rates else col(accels),
        "course_rate": np.zeros(n) if zero_rates else col(rates),
        "fpa_rate": np.zeros(n) if zero_rates else col(rates),
    }


@st.composite
def cc_pn_aa_calls(draw: st.DrawFn) -> list[Any]:
    n = draw(st.integers(1, 7))
    s = draw(scenes(n + 1))
    own = {k: float(v[0]) for k, v in s.items()}
    intr = {k: v[1:].tolist() for k, v in s.items()}
    return [
        own["x"],
        own["y"],
        own["z"],
        own["V"],
        own["vdot"],
        -own["course"] + HALF_PI,
        own["fpa"],
        intr["x"],
        intr["y"],
        intr["z"],
        intr["V"],
        intr["vdot"],
        [-c + HALF_PI for c in intr["course"]],
        intr["fpa"],
        [-r for r in intr["course_rate"]],
        intr["fpa_rate"],
        draw(st.floats(10.0, 60.0)),
        draw(st.floats(3.0, 20.0)),
        draw(st.integers(0, 1)),
        draw(st.integers(0, 1)),
        draw(st.integers(0, 1)),
        draw(st.integers(0, 2)),
        draw(st.integers(0, 2)),
        [0.0] * n,
    ]


def _outcome(call: Callable[[], tuple[Any, ...]]) -> tuple[tuple[Any, ...], str | None]:
    """The call's outputs, or its ThesisCodeError message (any other exception propagates)."""
    try:
        return call(), None
    except ThesisCodeError as exc:
        return (), str(exc)


def _check_cc_pn_aa(args: list[Any], *, corrected: bool) -> None:
    out, error = _outcome(partial(cc_pn_aa, *args, corrected=corrected))
    if error is not None:
        assert error
        return
    n = len(args[7])
    assert len(out) == 12
    assert all(isinstance(v, float) and math.isfinite(v) for v in out[:3]), out[:3]
    violation, evasion, evasionv, flag, flagv = out[3:8]
    assert violation in (0, 1)
    assert evasion in (0, 1)
    assert evasionv in (0, 1)
    assert flag in (0, 1, 2)
    assert flagv in (0, 1, 2)
    assert out[9] in (0, 1)
    for listed in out[10:12]:
        assert all(1 <= k <= n for k in listed), listed
        if corrected:
            assert list(listed) == sorted(set(listed))
    if not out[9]:
        assert out[:3] == (0.0, 0.0, 0.0) or all(v == 0.0 for v in out[:3])


@settings(max_examples=200, deadline=None)
@given(cc_pn_aa_calls())
def test_thesis_cc_pn_aa_is_finite_or_raises_thesis_code_error(args: list[Any]) -> None:
    _check_cc_pn_aa(args, corrected=False)


@settings(max_examples=200, deadline=None)
@given(cc_pn_aa_calls())
def test_corrected_cc_pn_aa_is_finite_or_raises_thesis_code_error(args: list[Any]) -> None:
    _check_cc_pn_aa(args, corrected=True)


@st.composite
def mult_uas_aa_calls(draw: st.DrawFn) -> tuple[list[Any], list[Any]]:
    """Two consecutive calls (the second 0.1-1 s later), so the persistent flags take part."""
    n = draw(st.integers(2, 6))
    m = draw(st.integers(0, 3))
    s = draw(scenes(n + m))
    head = [
        draw(st.floats(10.0, 60.0)),
        draw(st.floats(3.0, 20.0)),
        draw(st.floats(100.0, 600.0)),
        draw(st.floats(0.01, 0.5)),
    ]
    later_s = draw(st.floats(0.1, 1.0))
    order = ("V", "x", "y", "z", "course", "fpa", "vdot", "course_rate", "fpa_rate")

    def call(t_s: float) -> list[Any]:
        moved = dict(s)
        ground_mps = s["V"] * np.cos(s["fpa"])
        moved["x"] = s["x"] + ground_mps * np.cos(s["course"]) * t_s
        moved["y"] = s["y"] + ground_mps * np.sin(s["course"]) * t_s
        moved["z"] = s["z"] + s["V"] * np.sin(s["fpa"]) * t_s
        args = [*head, *(moved[k][:n] for k in order)]
        if m:
            args += [moved[k][n:] for k in order]
        return args

    return call(0.0), call(later_s)


def _check_mult(calls: tuple[list[Any], list[Any]], *, corrected: bool) -> None:
    f = MultUasAA(corrected=corrected)
    for args in calls:
        n_uas = args[4].shape[0]
        block = n_uas - 1 + (args[13].shape[0] if len(args) > 13 else 0)
        out, error = _outcome(partial(f, *args))
        if error is not None:
            assert error
            return
        assert len(out) == 14
        for k, value in enumerate(out[:13]):
            arr = np.asarray(value, dtype=float)
            assert np.all(np.isfinite(arr)), (k, arr)
        for k in (6, 7, 8, 9, 11, 12):
            assert np.asarray(out[k]).shape == (n_uas * block,), k
        for name, value in out[13].items():
            assert np.all(np.isfinite(value)), (name, value)
        assert set(np.asarray(out[10]).tolist()) <= {0.0, 1.0}
        assert set(out[13]["flag"]) <= {0.0, 1.0, 2.0}
        assert set(out[13]["flagv"]) <= {0.0, 1.0, 2.0}


@settings(max_examples=150, deadline=None)
@given(mult_uas_aa_calls())
def test_thesis_mult_uas_aa_is_finite_or_raises_thesis_code_error(
    calls: tuple[list[Any], list[Any]],
) -> None:
    _check_mult(calls, corrected=False)


@settings(max_examples=150, deadline=None)
@given(mult_uas_aa_calls())
def test_corrected_mult_uas_aa_is_finite_or_raises_thesis_code_error(
    calls: tuple[list[Any], list[Any]],
) -> None:
    _check_mult(calls, corrected=True)
