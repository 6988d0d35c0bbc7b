"""Cone aggregation (union_arcs) and the guidance-bound choice (select_bound, tie_break).

union_arcs is checked against a literal scalar port of the oracle's ``union_cones`` subfunction
(``../shared/oracle/cc_pn_aa.m``, CORRECTIONS K14), select_bound against the listing's if-chains
(Tables 3-1/3-2 as coded, FIXES K1). Angles in radians, rates in rad/s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_ca.core.aggregation import ConeList, rank_order_desc_ties, segment_order, union_arcs
from swarm_ca.core.angles import mod_2pi
from swarm_ca.core.guidance import Bound, select_bound, tie_break

TWO_PI = 2.0 * math.pi
EPS = float(np.finfo(float).eps)
PROPERTY = settings(max_examples=150, deadline=None)
UP, DN = int(Bound.UPPER), int(Bound.LOWER)


# ------------------------------------------------------------------------- literal ports
def octave_mod(x: float, y: float = TWO_PI) -> float:
    """GNU Octave's ``mod`` (liboctave lo-mappers.h), scalar."""
    if y == 0.0:
        return x
    q = x / y
    nint = math.floor(q + 0.5) if q >= 0.0 else -math.floor(-q + 0.5)
    if round(y) != y and nint != 0 and abs((q - nint) / nint) < EPS:
        r = 0.0
    else:
        r = x - y * math.floor(q)
    if x != y:
        r = math.copysign(r, y)
    return r


def union_cones(
    up: list[float], dn: list[float], updot: list[float], dndot: list[float]
) -> tuple[list[float], list[float], list[float], list[float], bool]:
    """``union_cones`` of cc_pn_aa.m, line by line (0-based indices)."""
    up0, dn0, updot0, dndot0 = list(up), list(dn), list(updot), list(dndot)
    up, dn, updot, dndot = list(up), list(dn), list(updot), list(dndot)
    n = len(up)
    s = [octave_mod(d) for d in dn]
    w = [octave_mod(u - d) for u, d in zip(up, dn, strict=True)]
    o = sorted(range(n), key=lambda i: s[i])  # MATLAB's sort is stable
    s = [s[i] for i in o]
    w = [w[i] for i in o]
    e = [a + b for a, b in zip(s, w, strict=True)]
    cs: list[float] = []
    ce: list[float] = []
    sm: list[int] = []
    em: list[int] = []
    mem: list[list[int]] = []
    for i in range(n):
        if cs and s[i] <= ce[-1]:
            mem[-1].append(o[i])
            if e[i] > ce[-1]:
                ce[-1] = e[i]
                em[-1] = o[i]
        else:
            cs.append(s[i])
            ce.append(e[i])
            sm.append(o[i])
            em.append(o[i])
            mem.append([o[i]])
    # The last component may wrap past 2*pi onto the first ones.
    while len(cs) > 1 and ce[-1] >= cs[0] + TWO_PI:
        mem[-1] = mem[-1] + mem[0]
        if ce[0] + TWO_PI > ce[-1]:
            ce[-1] = ce[0] + TWO_PI
            em[-1] = em[0]
        del cs[0], ce[0], sm[0], em[0], mem[0]
    if any(b - a >= TWO_PI for a, b in zip(cs, ce, strict=True)):
        return up, dn, updot, dndot, True
    for c in range(len(cs)):
        for m in mem[c]:
            dn[m] = dn0[sm[c]]
            dndot[m] = dndot0[sm[c]]
            up[m] = up0[em[c]]
            updot[m] = updot0[em[c]]
    return up, dn, updot, dndot, False


Arc = tuple[float, float, float, float]  # dn, up, dn rate, up rate


def _cone_list(segments: list[list[Arc]]) -> ConeList:
    seg = [k for k, arcs in enumerate(segments) for _ in arcs]
    arcs = [a for arcs in segments for a in arcs]
    col = [np.array([a[i] for a in arcs], dtype=np.float64) for i in range(4)]
    return ConeList(
        seg=np.array(seg, dtype=np.int64),
        pair=np.arange(len(arcs), dtype=np.int64),
        up_rad=col[1],
        dn_rad=col[0],
        up_rate_radps=col[3],
        dn_rate_radps=col[2],
    )


def _expected(arcs: list[Arc]) -> tuple[list[Arc], bool]:
    """The oracle's result for one own-ship (cc_pn_aa calls union_cones for 2+ cones only)."""
    if len(arcs) < 2:
        return list(arcs), False
    dn, up, dnd, upd = (list(c) for c in zip(*arcs, strict=True))
    up2, dn2, upd2, dnd2, full = union_cones(up, dn, upd, dnd)
    return list(zip(dn2, up2, dnd2, upd2, strict=True)), full


def _got(cones: ConeList, full: np.ndarray, k: int) -> tuple[list[Arc], bool]:
    m = cones.seg == k
    arcs = list(
        zip(
            cones.dn_rad[m].tolist(),
            cones.up_rad[m].tolist(),
            cones.dn_rate_radps[m].tolist(),
            cones.up_rate_radps[m].tolist(),
            strict=True,
        )
    )
    return arcs, bool(full[k])


def test_octave_mod_port_matches_octave() -> None:
    # Reference values printed by GNU Octave 7.3 (``printf('%.17g', mod(x, 2*pi))``).
    cases = [
        (-1.0000000000000001e-17, 6.2831853071795862),
        (6.2831853071795862, 0.0),
        (-6.2831853071795862, 0.0),
        (12.566370614359172, 0.0),
        (12.566370614359176, 3.5527136788005009e-15),
        (-12.566370614359178, 6.2831853071795809),
        (18.849555921538759, 0.0),
        (1e-300, 1e-300),
        (-1e-300, 6.2831853071795862),
        (7.5, 1.2168146928204138),
        (-7.5, 5.0663706143591725),
        (1000000.0, 5.9256211401661858),
        (-9.4247779607693793, 3.1415926535897931),
        (6.2831853071795845, 6.2831853071795845),
    ]
    for x, want in cases:
        assert octave_mod(x) == want, x
    xs = np.array([c[0] for c in cases])
    assert mod_2pi(xs).tolist() == [c[1] for c in cases]


@PROPERTY
@given(st.floats(-50.0, 50.0, allow_subnormal=False) | st.integers(-8, 8).map(lambda k: k * TWO_PI))
def test_mod_2pi_is_octave_mod(x: float) -> None:
    assert float(mod_2pi(np.array([x]))[0]) == octave_mod(x)
    # Scalars too, as a 0-d array: mod_2pi is typed for float64 arrays (and converts any input
    # with np.asarray first, so a float and its 0-d array are computed alike).
    assert float(mod_2pi(np.asarray(x, dtype=np.float64))) == octave_mod(x)


@PROPERTY
@given(st.integers(-(10**6), 10**6).filter(bool), st.integers(-8, 8))
def test_mod_2pi_near_a_multiple_is_octave_mod(k: int, ulps: int) -> None:
    # Within a few ulps of k * 2*pi, where Octave's relative test |(q - n) / n| < eps decides.
    x = float(k * TWO_PI)
    for _ in range(abs(ulps)):
        x = math.nextafter(x, math.copysign(math.inf, ulps))
    assert float(mod_2pi(np.array([x]))[0]) == octave_mod(x)


# ------------------------------------------------------------------------ arc strategies
rates = st.floats(-2.0, 2.0, allow_subnormal=False)
angles = st.floats(-3.0 * math.pi, 3.0 * math.pi, allow_subnormal=False)
widths = st.floats(1e-4, TWO_PI - 1e-4)
# Dyadic angles in [0, 2*pi): mod and sums are exact, so touching arcs really touch.
dyadic = st.integers(0, 50).map(lambda k: k / 8.0)


@st.composite
def arc_sets(draw: st.DrawFn, max_size: int = 7) -> list[Arc]:
    kind = draw(st.sampled_from(["random", "dyadic", "chain"]))
    n = draw(st.integers(0, max_size))
    arcs: list[Arc] = []
    for k in range(n):
        if kind == "random":
            dn = draw(angles)
            up = dn + draw(widths)
            # Any representation mod 2*pi.
            up += TWO_PI * draw(st.integers(-1, 1))
        elif kind == "dyadic":
            dn = draw(dyadic)
            up = draw(dyadic)
            if up == dn:
                up = dn + 0.125
        else:
            # Each arc starts where the previous one ends (touching), or just before or after.
            dn = arcs[-1][1] if arcs else draw(dyadic)
            dn += draw(st.sampled_from([0.0, 0.0, -0.25, 0.25]))
            up = dn + draw(st.integers(1, 12)) / 8.0
            if k and draw(st.booleans()):
                up -= TWO_PI
        arcs.append((dn, up, draw(rates), draw(rates)))
    return arcs


# ------------------------------------------------------------------------------ union_arcs
@PROPERTY
@given(arc_sets())
def test_union_arcs_is_the_oracle_union(arcs: list[Arc]) -> None:
    u = union_arcs(_cone_list([arcs]), 1)
    got, got_full = _got(u.cones, u.full, 0)
    want, want_full = _expected(arcs)
    assert got_full == want_full
    if not want_full:
        # Bit for bit: every bound and rate comes from the member that supplies it.
        assert got == want


@PROPERTY
@given(st.lists(arc_sets(max_size=5), min_size=0, max_size=6))
def test_union_arcs_of_several_own_ships_is_each_alone(segments: list[list[Arc]]) -> None:
    u = union_arcs(_cone_list(segments), len(segments))
    assert u.full.shape == (len(segments),)
    for k, arcs in enumerate(segments):
        alone = union_arcs(_cone_list([arcs]), 1)
        got, got_full = _got(u.cones, u.full, k)
        assert got_full == bool(alone.full[0])
        want, want_full = _expected(arcs)
        assert got_full == want_full
        if not got_full:
            assert got == _got(alone.cones, alone.full, 0)[0]
            assert got == want
    np.testing.assert_array_equal(u.cones.pair, np.arange(sum(map(len, segments))))


@settings(max_examples=60, deadline=None)
@given(st.lists(arc_sets(max_size=7), min_size=6, max_size=14))
def test_union_arcs_of_a_fleet_is_each_own_ship_alone(drawn: list[list[Arc]]) -> None:
    # Enough cones (the drawn own-ships, 40 times over) for segment_order's packed sort.
    segments = drawn * 40
    u = union_arcs(_cone_list(segments), len(segments))
    for k, arcs in enumerate(segments):
        want, want_full = _expected(arcs)
        got, got_full = _got(u.cones, u.full, k)
        assert got_full == want_full
        if not got_full:
            assert got == want


def test_union_arcs_own_ships_without_cones() -> None:
    u = union_arcs(_cone_list([[], [(0.5, 1.0, 0.1, 0.2)], []]), 3)
    assert u.full.tolist() == [False, False, False]
    assert _got(u.cones, u.full, 1)[0] == [(0.5, 1.0, 0.1, 0.2)]
    empty = union_arcs(_cone_list([]), 0)
    assert len(empty.cones) == 0


# Hand-computed cases: (dn, up, dn rate, up rate) per cone, in, and out.
HAND = {
    "touching arcs merge": (
        [(0.5, 1.0, 0.1, 0.2), (1.0, 1.5, 0.3, 0.4)],
        [(0.5, 1.5, 0.1, 0.4), (0.5, 1.5, 0.1, 0.4)],
        False,
    ),
    "disjoint arcs stay": (
        [(0.5, 1.0, 0.1, 0.2), (1.25, 1.5, 0.3, 0.4)],
        [(0.5, 1.0, 0.1, 0.2), (1.25, 1.5, 0.3, 0.4)],
        False,
    ),
    "nested arc takes the outer bounds": (
        [(1.0, 1.5, 0.3, 0.4), (0.5, 2.0, 0.1, 0.2)],
        [(0.5, 2.0, 0.1, 0.2), (0.5, 2.0, 0.1, 0.2)],
        False,
    ),
    "split cone's two pieces stay apart": (
        [(0.5, 1.0, 0.1, 0.2), (2.0, 2.5, 0.3, 0.4)],
        [(0.5, 1.0, 0.1, 0.2), (2.0, 2.5, 0.3, 0.4)],
        False,
    ),
    "split cone bridged by another intruder": (
        [(0.5, 1.0, 0.1, 0.2), (2.0, 2.5, 0.3, 0.4), (0.75, 2.25, 0.5, 0.6)],
        [(0.5, 2.5, 0.1, 0.4)] * 3,
        False,
    ),
    "wrap across zero": (
        [(-0.5, 0.25, 0.1, 0.2), (0.125, 1.0, 0.3, 0.4)],
        [(-0.5, 1.0, 0.1, 0.4), (-0.5, 1.0, 0.1, 0.4)],
        False,
    ),
    "wrap across two pi, other representation": (
        [(6.0, 6.5, 0.1, 0.2), (0.125, 1.0, 0.3, 0.4)],
        [(6.0, 1.0, 0.1, 0.4), (6.0, 1.0, 0.1, 0.4)],
        False,
    ),
    "equal starts: the first in the sweep supplies dn": (
        [(1.0, 1.5, 0.1, 0.2), (1.0, 2.0, 0.3, 0.4)],
        [(1.0, 2.0, 0.1, 0.4), (1.0, 2.0, 0.1, 0.4)],
        False,
    ),
    "equal ends: the first in the sweep supplies up": (
        [(0.5, 1.5, 0.1, 0.2), (1.0, 1.5, 0.3, 0.4)],
        [(0.5, 1.5, 0.1, 0.2), (0.5, 1.5, 0.1, 0.2)],
        False,
    ),
    "full circle": ([(0.0, 4.0, 0.1, 0.2), (3.5, 6.5, 0.3, 0.4)], None, True),
    "full circle from three arcs": (
        [(0.0, 2.5, 0.1, 0.2), (2.0, 4.5, 0.3, 0.4), (4.0, 6.5, 0.5, 0.6)],
        None,
        True,
    ),
    "almost full circle": (
        [(0.0, 4.0, 0.1, 0.2), (3.5, 6.0, 0.3, 0.4)],
        [(0.0, 6.0, 0.1, 0.4), (0.0, 6.0, 0.1, 0.4)],
        False,
    ),
    "single cone untouched": ([(5.0, 1.0, 0.1, 0.2)], [(5.0, 1.0, 0.1, 0.2)], False),
}


@pytest.mark.parametrize("name", list(HAND))
def test_union_arcs_hand_computed(name: str) -> None:
    arcs, want, want_full = HAND[name]
    u = union_arcs(_cone_list([arcs]), 1)
    got, full = _got(u.cones, u.full, 0)
    assert full == want_full
    assert _expected(arcs)[1] == want_full
    if want is not None:
        assert got == want
        assert _expected(arcs)[0] == want


# ----------------------------------------------------------------------------- select_bound
def table_as_coded(u: float, d: float, *, vertical: bool) -> int:
    """The flag == 0 branch of cc_pn_aa.m's horizontal and vertical loops (0: no column)."""
    up_slower = abs(u) <= abs(d)
    if u >= 0 and d <= 0:
        if vertical:
            return UP if up_slower else DN
        return DN if up_slower else UP
    if u <= 0 and d >= 0:
        return DN if up_slower else UP
    if u >= 0 and d >= 0:
        if vertical:
            return DN if up_slower else UP
        return UP if up_slower else DN
    if u <= 0 and d <= 0:
        return UP if up_slower else DN
    return 0


# (up rate, down rate, horizontal choice, vertical choice). Horizontal (Table 3-1): bounds moving
# apart steer on the faster bound, bounds moving together on the slower one. Vertical as coded
# (FIXES K1): columns 1 and 4 on the slower bound, 2 and 3 on the faster.
TABLE = [
    # Column 1: up >= 0, dn <= 0.
    (0.1, -0.2, DN, UP),
    (0.2, -0.1, UP, DN),
    (0.1, -0.1, DN, UP),
    # Column 2: up <= 0, dn >= 0.
    (-0.1, 0.2, DN, DN),
    (-0.2, 0.1, UP, UP),
    (-0.1, 0.1, DN, DN),
    # Column 3: both >= 0.
    (0.1, 0.2, UP, DN),
    (0.2, 0.1, DN, UP),
    (0.1, 0.1, UP, DN),
    # Column 4: both <= 0.
    (-0.1, -0.2, UP, UP),
    (-0.2, -0.1, DN, DN),
    (-0.1, -0.1, UP, UP),
    # Zeros fall into the first column that admits them.
    (0.0, 0.0, DN, UP),
    (0.0, 0.2, DN, DN),
    (0.2, 0.0, UP, DN),
    (0.0, -0.2, DN, UP),
    (-0.2, 0.0, UP, UP),
    (-0.0, 0.0, DN, UP),
]


@pytest.mark.parametrize(("u", "d", "horizontal", "vertical"), TABLE)
def test_select_bound_table_rows(u: float, d: float, horizontal: int, vertical: int) -> None:
    assert table_as_coded(u, d, vertical=False) == horizontal
    assert table_as_coded(u, d, vertical=True) == vertical
    assert select_bound(np.array([u]), np.array([d]), vertical=False).tolist() == [horizontal]
    assert select_bound(np.array([u]), np.array([d]), vertical=True).tolist() == [vertical]


def test_select_bound_vectorised_over_the_table_and_nan() -> None:
    u = np.array([r[0] for r in TABLE] + [math.nan, 0.1])
    d = np.array([r[1] for r in TABLE] + [0.1, math.nan])
    assert select_bound(u, d, vertical=False).tolist() == [r[2] for r in TABLE] + [0, 0]
    assert select_bound(u, d, vertical=True).tolist() == [r[3] for r in TABLE] + [0, 0]


@PROPERTY
@given(st.lists(st.tuples(rates | st.just(0.0), rates | st.just(0.0)), max_size=20))
def test_select_bound_is_the_listing(pairs: list[tuple[float, float]]) -> None:
    u = np.array([p[0] for p in pairs], dtype=np.float64)
    d = np.array([p[1] for p in pairs], dtype=np.float64)
    for vertical in (False, True):
        want = [table_as_coded(a, b, vertical=vertical) for a, b in pairs]
        assert select_bound(u, d, vertical=vertical).tolist() == want


# ------------------------------------------------------------------------------ tie_break
def _tie(
    chosen: int,
    up: float,
    dn: float,
    u: float,
    d: float,
    *,
    vertical: bool,
    heading: float = 0.0,
    rel_tol: float = 1e-9,
) -> int:
    return int(
        tie_break(
            np.array([chosen]),
            np.array([up]),
            np.array([dn]),
            np.array([u]),
            np.array([d]),
            np.array([heading]),
            vertical=vertical,
            rel_tol=rel_tol,
        )[0]
    )


def _pn_sign(angle: float, rate: float, heading: float = 0.0) -> int:
    """Sign of the PN rate command on a bound: -N V rate / V cos(bound - heading)."""
    v = -rate * math.cos(angle - heading)
    return (v > 0) - (v < 0)


@pytest.mark.parametrize("chosen", [UP, DN])
@pytest.mark.parametrize("heading", [0.0, 2.0, -3.0])
def test_tie_break_turns_right_on_an_exact_tie(chosen: int, heading: float) -> None:
    # A cone symmetric about the heading whose bounds move apart at equal rates.
    up, dn, u, d = heading + 0.3, heading - 0.3, 0.05, -0.05
    assert _pn_sign(up, u, heading) == -1  # the upper bound's command turns clockwise
    assert _tie(chosen, up, dn, u, d, vertical=False, heading=heading) == UP
    # Bounds moving the other way: now the lower bound turns right.
    assert _pn_sign(dn, -d, heading) == -1
    assert _tie(chosen, up, dn, -u, -d, vertical=False, heading=heading) == DN


@pytest.mark.parametrize("chosen", [UP, DN])
def test_tie_break_climbs_on_an_exact_vertical_tie(chosen: int) -> None:
    up, dn, u, d = 0.2, -0.2, -0.05, 0.05
    assert _pn_sign(up, u) == 1
    assert _tie(chosen, up, dn, u, d, vertical=True) == UP
    assert _tie(chosen, up, dn, -u, -d, vertical=True) == DN


@pytest.mark.parametrize("rel", [1e-6, 1e-8, 3e-9])
def test_tie_break_leaves_a_near_tie_to_the_table(rel: float) -> None:
    u, d = 0.05, -0.05 * (1.0 + rel)
    for chosen in (UP, DN):
        assert _tie(chosen, 0.3, -0.3, u, d, vertical=False) == chosen
        assert _tie(chosen, 0.3, -0.3, -u, -d, vertical=True) == chosen


def test_tie_break_acts_within_its_tolerance() -> None:
    u, d = 0.05, -0.05 * (1.0 + 5e-10)
    assert _tie(DN, 0.3, -0.3, u, d, vertical=False) == UP
    assert _tie(DN, 0.3, -0.3, u, d, vertical=False, rel_tol=1e-10) == DN


def test_tie_break_keeps_the_table_when_both_bounds_turn_the_same_hand() -> None:
    # Both bounds ahead, both moving counter-clockwise at the same rate: both commands turn
    # right (or, reversed, both left); the rule has nothing to prefer.
    for chosen in (UP, DN):
        assert _tie(chosen, 0.3, -0.3, 0.05, 0.05, vertical=False) == chosen
        assert _tie(chosen, 0.3, -0.3, -0.05, -0.05, vertical=False) == chosen
        assert _tie(chosen, 0.3, -0.3, 0.05, 0.05, vertical=True) == chosen


@PROPERTY
@given(
    st.lists(
        st.tuples(
            st.sampled_from([UP, DN]), angles, angles, rates | st.just(0.0), rates, st.booleans()
        ),
        min_size=1,
        max_size=20,
    ),
    st.sampled_from([1e-9, 0.5]),
)
def test_plane_masks_are_each_plane_alone(
    rows: list[tuple[int, float, float, float, float, bool]], rel_tol: float
) -> None:
    # The decision passes a per-cone plane mask: each cone gets its own plane's answer.
    chosen, up, dn, u, d, vertical = (np.array(c) for c in zip(*rows, strict=True))
    d = np.where(np.arange(len(rows)) % 3 == 0, -u, d)  # a share of exact ties
    heading = np.zeros(len(rows))
    for plane in (False, True):
        sel = vertical == plane
        want = select_bound(u[sel], d[sel], vertical=plane)
        assert select_bound(u, d, vertical=vertical)[sel].tolist() == want.tolist()
        args = (chosen, up, dn, u, d, heading)
        got = tie_break(*args, vertical=vertical, rel_tol=rel_tol)[sel]
        alone = tie_break(*(a[sel] for a in args), vertical=plane, rel_tol=rel_tol)
        assert got.tolist() == alone.tolist()


@PROPERTY
@given(
    st.lists(
        st.tuples(
            st.sampled_from([UP, DN]),
            angles,
            angles,
            rates | st.just(0.0),
            rates | st.just(0.0),
            st.booleans(),
            st.sampled_from([-1.0, 0.0, 1e-9, 0.1, 0.5]),
        ),
        min_size=1,
        max_size=20,
    )
)
def test_per_cone_tolerances_are_each_cone_alone(
    rows: list[tuple[int, float, float, float, float, bool, float]],
) -> None:
    # The decision passes one tolerance per cone (the common hand widens the horizontal ones);
    # a negative tolerance never finds a tie, not even between two zero rates.
    chosen, up, dn, u, d, vertical, tol = (np.array(c) for c in zip(*rows, strict=True))
    d = np.where(np.arange(len(rows)) % 3 == 0, -u, d)  # a share of exact ties
    heading = np.zeros(len(rows))
    got = tie_break(chosen, up, dn, u, d, heading, vertical=vertical, rel_tol=tol)
    for i in range(len(rows)):
        if tol[i] < 0.0:
            assert got[i] == chosen[i]
        else:
            one = (chosen[i], up[i], dn[i], u[i], d[i])
            assert got[i] == _tie(*one, vertical=bool(vertical[i]), rel_tol=float(tol[i]))


# ------------------------------------------------------------------------------ the sorts
@st.composite
def sort_inputs(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    """Own-ship numbers and keys around the size where segment_order packs its keys.

    Keys spread over ranges where packing loses nothing or rounds neighbours together, with a
    share of exact ties (and -0.0 beside 0.0), drawn through numpy from a hypothesis seed.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(0, 1500))
    key = rng.uniform(0.0, draw(st.sampled_from([1e-9, 1.0, 7.0, 6.3e5])), n)
    tied = rng.random(n) < draw(st.sampled_from([0.0, 0.0, 0.002, 0.3]))
    if n:
        key[tied] = rng.choice(key, int(tied.sum()))
        if draw(st.booleans()):
            key[rng.integers(0, n, 2)] = [0.0, -0.0]
    seg = np.sort(rng.integers(0, draw(st.sampled_from([1, 10, 4000])), n))
    return seg, key


@PROPERTY
@given(sort_inputs())
def test_segment_order_is_lexsort(inputs: tuple[np.ndarray, np.ndarray]) -> None:
    seg, key = inputs
    np.testing.assert_array_equal(segment_order(seg, key), np.lexsort((key, seg)))


def test_segment_order_falls_back_on_what_it_cannot_pack() -> None:
    rng = np.random.default_rng(3)
    seg = np.sort(rng.integers(0, 50, 800))
    for bad in (-1e-300, np.nan, np.inf):
        key = rng.uniform(0.0, 7.0, 800)
        key[rng.integers(0, 800, 5)] = bad
        np.testing.assert_array_equal(segment_order(seg, key), np.lexsort((key, seg)))
    # Distinct keys that the packing rounds together: 2**-40 apart near 8, segments near 4000.
    key = 7.0 + np.arange(800) * 2.0**-40
    seg = np.full(800, 4000)
    np.testing.assert_array_equal(segment_order(seg, key), np.arange(800))


@PROPERTY
@given(sort_inputs(), st.booleans())
def test_rank_order_desc_ties_is_lexsort(inputs: tuple[np.ndarray, np.ndarray], neg: bool) -> None:
    key = -inputs[1] if neg else inputs[1]
    want = np.lexsort((-np.arange(key.shape[0]), key))
    np.testing.assert_array_equal(rank_order_desc_ties(key), want)
