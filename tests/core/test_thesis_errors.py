"""States on which the thesis code stops, or would compute with complex or undefined values.

The adapters raise :class:`~swarm_ca.core.thesis.ThesisCodeError` there, naming the cause; the
corrected mode defines most of them. Reference numbers were computed with the Octave oracle
(``/work/shared/oracle``, ``mult_uas_aa``/``cc_pn_aa`` with ``ccaa_fixes('none')`` or
``ccaa_fixes('all')``) and are pasted where a test uses them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.typing import ArrayLike
from oracle_vectors import load_cases, mult_uas_aa_args

from swarm_ca.core.thesis import MultUasAA, ThesisCodeError, cc_pn_aa

HALF_PI = math.pi / 2.0
RL_M, VO_M, DMAX_M, DT_S = 30.0, 10.0, 400.0, 0.1
MULT_OUT = (
    "alphadotc",
    "gammadotc",
    "vdotc",
    "pdcKOUT",
    "tcKOUT",
    "vcKOUT",
    "r",
    "rh",
    "rv",
    "rdot",
    "conflict",
    "cflct_array",
    "cflct_arrayv",
)
STATE = ("violation", "evasion", "evasionv", "flag", "flagv", "pdcK", "tcK", "vcK")


def _mult_args(
    speed_mps: list[float],
    x_m: list[float],
    y_m: list[float],
    z_m: list[float],
    course_rad: list[float],
    fpa_rad: list[float] | None = None,
) -> list[Any]:
    n = len(speed_mps)
    zeros = [0.0] * n
    return [
        RL_M,
        VO_M,
        DMAX_M,
        DT_S,
        speed_mps,
        x_m,
        y_m,
        z_m,
        course_rad,
        zeros if fpa_rad is None else fpa_rad,
        zeros,
        zeros,
        zeros,
    ]


def _noncoop(
    speed_mps: float, x_m: float, y_m: float, z_m: float, course_rad: float
) -> list[list[float]]:
    return [[speed_mps], [x_m], [y_m], [z_m], [course_rad], [0.0], [0.0], [0.0], [0.0]]


def _ccpn(
    intruders: list[tuple[float, float, float, float, float]],
    *,
    corrected: bool,
    own_speed_mps: float = 14.0,
) -> tuple[Any, ...]:
    """cc_pn_aa for an own-ship at the origin heading east; intruders (x, y, z, V, course)."""
    n = len(intruders)
    col = list(zip(*intruders, strict=True))
    zeros = [0.0] * n
    return cc_pn_aa(
        0.0,
        0.0,
        0.0,
        own_speed_mps,
        0.0,
        HALF_PI,
        0.0,
        list(col[0]),
        list(col[1]),
        list(col[2]),
        list(col[3]),
        zeros,
        [-c + HALF_PI for c in col[4]],
        zeros,
        zeros,
        zeros,
        RL_M,
        VO_M,
        0,
        0,
        0,
        0,
        0,
        zeros,
        corrected=corrected,
    )


def _assert_close(got: Any, want: Any, name: str) -> None:
    g = np.asarray(got, dtype=float).ravel()
    w = np.asarray(want, dtype=float).ravel()
    assert g.shape == w.shape, f"{name}: {g} != {w}"
    np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-12, err_msg=name)


def _assert_mult(out: tuple[Any, ...], want: dict[str, list[float]]) -> None:
    for k, name in enumerate(MULT_OUT):
        if name in want:
            _assert_close(out[k], want[name], name)
    for name in STATE:
        if "state." + name in want:
            _assert_close(out[13][name], want["state." + name], "state." + name)


# Growth of the persistent state (FIXES K6).

START = _mult_args([14.0, 14.0], [0.0, 100.0], [0.0, 1000.0], [0.0, 0.0], [0.0, 0.0])
# UAS 3 comes head-on at UAS 1, 3 m above, climbing at 0.02 rad; UAS 4 is far away.
PLUS_ONE = _mult_args(
    [14.0, 14.0, 12.0],
    [0.0, 100.0, 250.0],
    [0.0, 1000.0, 0.0],
    [0.0, 0.0, 3.0],
    [0.0, 0.0, math.pi],
    [0.0, 0.0, 0.02],
)
PLUS_TWO = _mult_args(
    [14.0, 14.0, 12.0, 16.0],
    [0.0, 100.0, 250.0, -100.0],
    [0.0, 1000.0, 0.0, -1000.0],
    [0.0, 0.0, 3.0, 0.0],
    [0.0, 0.0, math.pi, 0.0],
    [0.0, 0.0, 0.02, 0.01],
)

# Octave: clear mult_uas_aa; mult_uas_aa(START...); mult_uas_aa(PLUS_ONE...).
PLUS_ONE_THESIS: dict[str, list[float]] = {
    "alphadotc": [0.0, 0.0, -0.0041283231637051221],
    "gammadotc": [0.0, 0.0, -0.001455016256087813],
    "vdotc": [0.0, 0.0, -0.01510792259633402],
    "conflict": [0.0, 0.0, 1.0],
    "cflct_array": [3, 0, 0, 0, 1, 0],
    "cflct_arrayv": [3, 0, 0, 0, 1, 2],
    "state.violation": [0, 0, 0],
    "state.evasion": [0, 0, 1],
    "state.evasionv": [0, 0, 1],
    "state.flag": [0, 0, 1],
    "state.flagv": [0, 0, 1],
    "state.pdcK": [0.0, 0.0, 0.0041283231637051221],
    "state.tcK": [0.0, 0.0, 0.019854498374391218],
    "state.vcK": [14.0, 14.0, 11.998489207740366],
}
PLUS_ONE_CORRECTED: dict[str, list[float]] = {
    "alphadotc": [-0.045485047998072577, 0.0, -0.052698196694738748],
    "gammadotc": [0.0093452826762308715, 0.0, -0.060816983230216344],
    "vdotc": [-0.15010146579753783, 0.0, -0.24692242849998045],
    "conflict": [1.0, 0.0, 1.0],
    "cflct_array": [3, 0, 0, 0, 1, 0],
    "cflct_arrayv": [3, 0, 0, 0, 1, 2],
    "state.evasion": [1, 0, 1],
    "state.flag": [1, 0, 1],
    "state.flagv": [2, 0, 1],
    "state.pdcK": [0.045485047998072577, 0.0, 0.052698196694738748],
    "state.tcK": [0.00093452826762308722, 0.0, 0.013918301676978367],
    "state.vcK": [13.984989853420247, 14.0, 11.975307757150002],
}


@pytest.mark.parametrize("corrected", [False, True], ids=["thesis", "corrected"])
def test_growth_by_one_uas_initialises_as_mult_uas_aa(corrected: bool) -> None:
    """The new UAS's tcK/vcK start from its own gamma/V, then integrate this call's commands."""
    f = MultUasAA(corrected=corrected)
    f(*START)
    out = f(*PLUS_ONE)
    want = PLUS_ONE_CORRECTED if corrected else PLUS_ONE_THESIS
    _assert_mult(out, want)
    state = out[13]
    assert all(len(state[k]) == 3 for k in STATE)
    # UAS 3 is in conflict in both modes: tcK = gamma_3 + gammadotc_3 dt, vcK = V_3 + vdotc_3 dt.
    gamma_3_rad, speed_3_mps = PLUS_ONE[9][2], PLUS_ONE[4][2]
    assert state["tcK"][2] == pytest.approx(gamma_3_rad + out[1][2] * DT_S, rel=1e-12)
    assert state["vcK"][2] == pytest.approx(speed_3_mps + out[2][2] * DT_S, rel=1e-12)


@pytest.mark.parametrize("added", [2, 3])
def test_thesis_mode_refuses_growth_by_more_than_one_uas(added: int) -> None:
    f = MultUasAA()
    f(*START)
    args = PLUS_TWO if added == 2 else _grow_by_three()
    with pytest.raises(ThesisCodeError, match="K6"):
        f(*args)


def _grow_by_three() -> list[Any]:
    args = [list(a) if isinstance(a, list) else a for a in PLUS_TWO]
    for k, extra in zip(
        range(4, 13), (15.0, 500.0, 500.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0), strict=True
    ):
        args[k] = [*args[k], extra]
    return args


def test_corrected_mode_accepts_growth_by_two_uas() -> None:
    f = MultUasAA(corrected=True)
    f(*START)
    out = f(*PLUS_TWO)
    assert all(len(out[13][k]) == 4 for k in STATE)
    assert out[13]["tcK"][3] == pytest.approx(0.01)
    assert out[13]["vcK"][3] == pytest.approx(16.0)


# Complex p (FIXES O2): an intruder horizontally within R that is not a violation.

OVERHEAD = (20.0, 0.0, 15.0, 14.0, math.pi)
HEAD_ON = (300.0, 10.0, 3.0, 14.0, math.pi)


def test_thesis_cc_pn_aa_raises_on_complex_p() -> None:
    with pytest.raises(ThesisCodeError, match=r"complex p.*O2"):
        _ccpn([OVERHEAD, HEAD_ON], corrected=False)


def test_thesis_cc_pn_aa_raises_inside_the_cylinder_outside_the_sphere() -> None:
    """Horizontal range 29 m, dz = 9.5 m: r = 30.5 m > R, so the sphere test sees no violation."""
    with pytest.raises(ThesisCodeError, match="complex p"):
        _ccpn([(29.0, 0.0, 9.5, 14.0, math.pi)], corrected=False)


def test_corrected_cc_pn_aa_is_finite_with_an_intruder_within_r() -> None:
    out = _ccpn([OVERHEAD, HEAD_ON], corrected=True)
    # Octave, ccaa_fixes('all').
    assert out[0] == pytest.approx(0.048121611201332834, rel=1e-9)
    assert out[1] == pytest.approx(0.01008360174110132, rel=1e-9)
    assert out[2] == pytest.approx(-0.1915058538593378, rel=1e-9)
    assert out[3:8] == (0, 1, 1, 1, 2)
    assert out[9] == 1
    assert list(out[10]) == [1, 2]
    assert list(out[11]) == [2]


def test_mult_uas_aa_complex_p_raises_in_thesis_mode_and_runs_corrected() -> None:
    args: list[Any] = [
        *_mult_args([14.0, 14.0], [0.0, 20.0], [0.0, 0.0], [0.0, 15.0], [0.0, math.pi]),
        *_noncoop(14.0, 300.0, 10.0, 3.0, math.pi),
    ]
    with pytest.raises(ThesisCodeError, match=r"complex p.*O2"):
        MultUasAA()(*args)
    out = MultUasAA(corrected=True)(*args)
    # Octave, ccaa_fixes('all').
    _assert_mult(
        out,
        {
            "alphadotc": [-0.048121611201332834, 0.0],
            "gammadotc": [0.01008360174110132, 0.0],
            "vdotc": [-0.1915058538593378, 0.0],
            "conflict": [1.0, 0.0],
            "cflct_array": [2, -1, 0, 0],
            "cflct_arrayv": [-1, 0, 0, 0],
            "state.tcK": [0.0010083601741101322, 0.0],
        },
    )


# Intruder exactly abeam at the same height (FIXES K15): rRv = 0, so pv = 0/0.

ABEAM = _mult_args([14.0, 14.0], [0.0, 0.0], [0.0, 600.0], [0.0, 0.0], [0.0, HALF_PI])


def test_thesis_mode_raises_on_an_intruder_exactly_abeam() -> None:
    with pytest.raises(ThesisCodeError, match=r"N2_up.*K15"):
        MultUasAA()(*ABEAM)
    with pytest.raises(ThesisCodeError, match="K15"):
        _ccpn([(0.0, 600.0, 0.0, 14.0, HALF_PI)], corrected=False)


def test_corrected_mode_runs_with_an_intruder_exactly_abeam() -> None:
    out = MultUasAA(corrected=True)(*ABEAM)
    # Octave, ccaa_fixes('all'): no conflict, every command zero.
    _assert_mult(
        out,
        {
            "alphadotc": [0.0, 0.0],
            "gammadotc": [0.0, 0.0],
            "vdotc": [0.0, 0.0],
            "r": [600.0, 600.0],
            "conflict": [0.0, 0.0],
            "state.vcK": [14.0, 14.0],
        },
    )


# Undefined in both modes.


@pytest.mark.parametrize("corrected", [False, True], ids=["thesis", "corrected"])
def test_stationary_intruder_raises(corrected: bool) -> None:
    with pytest.raises(ThesisCodeError, match=r"stationary.*V_F = 0"):
        _ccpn([(200.0, 0.0, 3.0, 0.0, math.pi)], corrected=corrected)
    args: list[Any] = [
        *_mult_args([14.0, 14.0], [0.0, 100.0], [0.0, 800.0], [0.0, 0.0], [0.0, 0.0]),
        *_noncoop(0.0, 200.0, 0.0, 3.0, math.pi),
    ]
    with pytest.raises(ThesisCodeError, match="stationary"):
        MultUasAA(corrected=corrected)(*args)
    hovering = _mult_args([14.0, 0.0], [0.0, 200.0], [0.0, 0.0], [0.0, 3.0], [0.0, math.pi])
    with pytest.raises(ThesisCodeError, match="stationary"):
        MultUasAA(corrected=corrected)(*hovering)


@pytest.mark.parametrize("corrected", [False, True], ids=["thesis", "corrected"])
def test_coincident_positions_raise(corrected: bool) -> None:
    with pytest.raises(ThesisCodeError, match="coincident"):
        _ccpn([(0.0, 0.0, 0.0, 14.0, math.pi)], corrected=corrected)
    args = _mult_args([14.0, 14.0], [5.0, 5.0], [-3.0, -3.0], [2.0, 2.0], [0.0, math.pi])
    with pytest.raises(ThesisCodeError, match="coincident"):
        MultUasAA(corrected=corrected)(*args)


# One UAS or none: mult_uas_aa returns zeros at once.


@pytest.mark.parametrize("corrected", [False, True], ids=["thesis", "corrected"])
@pytest.mark.parametrize("n_uas", [0, 1])
def test_at_most_one_uas_returns_zeros_and_keeps_the_state(corrected: bool, n_uas: int) -> None:
    f = MultUasAA(corrected=corrected)
    fresh = f(
        *_mult_args([14.0] * n_uas, [0.0] * n_uas, [0.0] * n_uas, [0.0] * n_uas, [0.0] * n_uas)
    )
    assert len(fresh) == 14
    assert fresh[:13] == (0.0,) * 13
    assert fresh[13] == {}
    f(*PLUS_ONE)
    before = f.state
    assert before["evasion"][2] == 1.0
    out = f(*_mult_args([14.0] * n_uas, [0.0] * n_uas, [0.0] * n_uas, [0.0] * n_uas, [0.0] * n_uas))
    assert out[:13] == (0.0,) * 13
    assert out[13] == before
    assert f.state == before


# Inputs as Python lists, tuples or numpy arrays give identical results.


def _load(name: str, n: int) -> list[dict[str, Any]]:
    return load_cases(name)[:n]


CCPN_IN = (
    "x_O",
    "y_O",
    "z_O",
    "V_O",
    "vdot",
    "psi0",
    "gamma0",
    "x_F",
    "y_F",
    "z_F",
    "V_F",
    "vfdot",
    "psiF",
    "gammaF",
    "psidF",
    "gammadF",
    "Rl",
    "VO",
    "Fv",
    "Fe",
    "Fev",
    "Ff",
    "Ffv",
    "Fsv",
)
CCPN_VEC = {"x_F", "y_F", "z_F", "V_F", "vfdot", "psiF", "gammaF", "psidF", "gammadF", "Fsv"}
CONTAINERS: dict[str, Callable[[Any], ArrayLike]] = {
    "list": lambda v: np.asarray(v, dtype=float).ravel().tolist(),
    "tuple": lambda v: tuple(np.asarray(v, dtype=float).ravel().tolist()),
    "array": lambda v: np.asarray(v, dtype=float).ravel(),
    "column": lambda v: np.asarray(v, dtype=float).reshape(-1, 1),
}


def _flat_out(out: tuple[Any, ...]) -> list[np.ndarray]:
    return [np.asarray(v, dtype=float).ravel() for v in out[:13]]


def _same(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        np.testing.assert_array_equal(x, y, err_msg=f"output {k}")


def test_cc_pn_aa_gives_identical_results_for_lists_tuples_and_arrays() -> None:
    for case in _load("cc_pn_aa.json", 40):
        inp = case["inputs"]
        results = {}
        for name, wrap in CONTAINERS.items():
            args: list[Any] = [wrap(inp[k]) if k in CCPN_VEC else float(inp[k]) for k in CCPN_IN]
            results[name] = _flat_out(cc_pn_aa(*args))
        for name in ("list", "tuple", "column"):
            _same(results[name], results["array"])


def test_cc_pn_aa_accepts_a_bare_number_for_a_single_intruder() -> None:
    case = next(c for c in _load("cc_pn_aa.json", 375) if np.size(c["inputs"]["x_F"]) == 1)
    inp = case["inputs"]
    bare = cc_pn_aa(*(float(np.ravel(inp[k])[0]) for k in CCPN_IN))
    args: list[Any] = [
        np.ravel(inp[k]).astype(float) if k in CCPN_VEC else float(inp[k]) for k in CCPN_IN
    ]
    wrapped = cc_pn_aa(*args)
    _same(_flat_out(bare), _flat_out(wrapped))


def test_mult_uas_aa_gives_identical_results_for_lists_tuples_and_arrays() -> None:
    for case in _load("mult_uas_aa_random.json", 40):
        inp = case["inputs"]
        results = {}
        for name, wrap in CONTAINERS.items():
            out = MultUasAA()(*mult_uas_aa_args(inp, wrap))
            results[name] = [*_flat_out(out), *(np.asarray(out[13][k]) for k in STATE)]
        for name in ("list", "tuple", "column"):
            _same(results[name], results["array"])
