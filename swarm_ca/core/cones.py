"""Collision-cone bounds and bound rates in one plane, vectorised over intruders (radians, rad/s).

Chakravarthy and Ghose's collision cone with the bound rates of Smith et al. (App. B), as the
thesis function ``f_collisioncone4`` computes them. Bounds are measured from the line of sight,
counter-clockwise positive; a cone runs counter-clockwise from its lower bound ``dn`` to its upper
bound ``up``. An intruder has 0, 1 (single cone) or 2 (split cone) cones.

The speed ratio enters as ``inv_nu`` = 1/nu = (intruder speed in the plane) / (own speed in the
plane) and its rate as ``nudot_over_nu``; both stay finite for a stationary intruder (inv_nu = 0,
where the cone is the static obstacle's [-zeta, zeta]) and for an intruder flying exactly abeam
in the vertical plane (the thesis's nu_v = 1.6e16, FIXES K9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core.angles import TWO_PI, mod_2pi
from swarm_ca.core.arrays import columns

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

PI = math.pi
_COS_HALF_PI = math.cos(math.pi / 2.0)


@dataclass(frozen=True, slots=True)
class Cones:
    """Cone bounds of n intruders in one plane, relative to each intruder's line of sight.

    Attributes
    ----------
    up_rad, dn_rad, up_rate_radps, dn_rate_radps : ndarray of shape (n, 2)
        Upper and lower bounds and their rates; slot k is valid for k < ``count``.
    count : ndarray of shape (n,)
        Number of cones (0, 1 or 2).
    full_circle : ndarray of shape (n,)
        The single cone is the whole circle (2*pi, 0): every heading collides.
    defined : ndarray of shape (n,)
        False where no branch of the thesis code applies (NaN input); the thesis code stops
        there with "'N2_up' undefined".
    """

    up_rad: FloatArray
    dn_rad: FloatArray
    up_rate_radps: FloatArray
    dn_rate_radps: FloatArray
    count: IntArray
    full_circle: BoolArray
    defined: BoolArray


def _matlab_round_1e10(x: FloatArray) -> FloatArray:
    """MATLAB's ``round(x*1e10)/1e10`` (half away from zero, unlike numpy's round-half-even)."""
    y = x * 1e10
    return np.asarray(np.sign(y) * np.floor(np.abs(y) + 0.5) / 1e10, dtype=np.float64)


def collision_cone(
    mu_rad: FloatArray,
    inv_nu: FloatArray,
    p: FloatArray,
    mudot_radps: FloatArray,
    nudot_over_nu_ps: FloatArray,
    pdot_ps: FloatArray,
    *,
    exact_slow_ownship: bool,
) -> Cones:
    """Collision-cone bounds and bound rates for n intruders in one plane.

    Parameters
    ----------
    mu_rad : ndarray of shape (n,)
        Intruder course minus line-of-sight angle.
    inv_nu : ndarray of shape (n,)
        Intruder speed over own speed in the plane (1/nu of the thesis).
    p : ndarray of shape (n,)
        R / sqrt(r^2 - R^2) for a protection circle of radius R at range r.
    mudot_radps, nudot_over_nu_ps, pdot_ps : ndarray of shape (n,)
        Rates of mu, of log(nu) and of p.
    exact_slow_ownship : bool
        For nu < 1 intersect the two half-cones N21 and N22 exactly (CORRECTIONS K10) instead of
        the thesis test on zeta, which is exact only for nu >= 1.

    Returns
    -------
    Cones
        Bounds relative to the line of sight.

    References
    ----------
    Smith 2009, App. B and App. H ``f_collisioncone4``; Chakravarthy & Ghose 1998.
    """
    with np.errstate(all="ignore"):
        return cone_bounds(
            mu_rad,
            inv_nu,
            p,
            mudot_radps,
            nudot_over_nu_ps,
            pdot_ps,
            exact_slow_ownship=exact_slow_ownship,
        )


def cone_bounds(
    mu_rad: FloatArray,
    inv_nu: FloatArray,
    p: FloatArray,
    mudot_radps: FloatArray,
    nudot_over_nu_ps: FloatArray,
    pdot_ps: FloatArray,
    *,
    exact_slow_ownship: bool,
) -> Cones:
    """:func:`collision_cone` without its floating-point error state (the caller sets it)."""
    cos_mu = np.cos(mu_rad)
    sin_mu = np.sin(mu_rad)
    root = np.sqrt(p**2 + 1.0)
    pc_plus = p * cos_mu + sin_mu
    pc_minus = p * cos_mu - sin_mu
    a_big = pc_plus / root
    zeta = np.arcsin(p / root)
    at_big = pc_minus / root
    zetat = PI - zeta
    cz = np.cos(zeta)
    czt = np.cos(zetat)
    a_dot = pdot_ps * (cz * cos_mu - cz**2 * np.sin(zeta) * pc_plus) + (
        mudot_radps * cz * (cos_mu - p * sin_mu)
    )
    zeta_dot = pdot_ps * cz**2
    at_dot = pdot_ps * (-czt * cos_mu - czt**2 * np.sin(zetat) * pc_minus) + (
        mudot_radps * czt * (cos_mu + p * sin_mu)
    )

    a1 = a_big * inv_nu
    a2 = at_big * inv_nu
    asin_a1 = np.arcsin(a1)
    asin_a2 = np.arcsin(a2)
    n21 = _half_cone(a1, asin_a1, zeta, a_dot, zeta_dot, inv_nu, nudot_over_nu_ps)
    n22 = _half_cone(a2, asin_a2, zetat, at_dot, -zeta_dot, inv_nu, nudot_over_nu_ps)

    nu_ge_1 = (inv_nu >= 0.0) & (inv_nu <= 1.0)
    nu_lt_1 = ~nu_ge_1 & (inv_nu == inv_nu)
    in1 = (a1 > -1.0) & (a1 <= 1.0)
    in2 = (a2 > -1.0) & (a2 <= 1.0)
    none_cos = cos_mu * inv_nu >= 1.0
    none_big = (a1 > 1.0) | (a2 > 1.0)
    both = in1 & in2
    half_sum = 0.5 * np.abs(asin_a1 + asin_a2)
    exact = both & nu_lt_1 if exact_slow_ownship else np.zeros_like(both)
    single = both & ~exact & nu_ge_1 & (_matlab_round_1e10(zeta) >= _matlab_round_1e10(half_sum))
    split = both & ~exact & ~single & nu_lt_1 & (zeta >= 0.0) & (zeta <= half_sum)
    rest = ~both & ~none_big
    low1 = a1 <= -1.0
    low2 = a2 <= -1.0
    only22 = rest & low1 & in2
    only21 = rest & low2 & in1
    full = rest & low1 & low2
    defined = none_cos | none_big | both | only22 | only21 | full

    # Slot 0: single and split cones run from N21's lower to N22's upper bound; a half-cone
    # alone is itself; the full circle is (2*pi, 0), which is what N21 holds when A/nu <= -1.
    take21_up = only21 | full
    up0 = np.where(take21_up, n21.up, n22.up)
    up0_dot = np.where(take21_up, n21.up_dot, n22.up_dot)
    dn0 = np.where(only22, n22.dn, n21.dn)
    dn0_dot = np.where(only22, n22.dn_dot, n21.dn_dot)
    # Slot 1: the second piece of a split cone, [N22_dn -> N21_up] (thesis order).
    up = columns(up0, n21.up)
    dn = columns(dn0, n22.dn)
    up_dot = columns(up0_dot, n21.up_dot)
    dn_dot = columns(dn0_dot, n22.dn_dot)
    count = (single | only22 | only21 | full).astype(np.int64) + 2 * split
    if exact.any():
        _exact_intersection(exact, n21, n22, asin_a1, asin_a2, up, dn, up_dot, dn_dot, count)
    # The thesis returns "no cone" first when cos(mu)/nu >= 1 (the intruder recedes).
    count = np.where(none_cos, 0, count)
    full_circle = (count == 1) & (up[:, 0] == TWO_PI) & (dn[:, 0] == 0.0)
    return Cones(up, dn, up_dot, dn_dot, count, full_circle, defined)


def heading_may_collide(
    mu_rad: FloatArray,
    inv_nu: FloatArray,
    p: FloatArray,
    heading_rad: FloatArray,
    *,
    rel_tol: float,
) -> BoolArray:
    """Per intruder: the own heading (relative to the line of sight) may lie in the cone.

    The cone without the cone: in the line-of-sight frame, own speed 1, the intruder's velocity
    relative to the own-ship is w = inv_nu (cos mu, sin mu) - (cos eta, sin eta); it carries the
    intruder into the circle of half-angle atan(p) about the line of sight iff w_x < 0 and
    w_y^2 <= p^2 w_x^2. With ``exact_slow_ownship`` (CORRECTIONS K10) the pieces of
    :func:`collision_cone` that the decision keeps (wider than 1e-4 rad) contain eta exactly
    there, or its cone is the full circle (tests/core/test_cones.py). The test is widened by
    ``rel_tol`` so that rounding cannot turn a heading in a cone into a miss; non-finite inputs
    count as hits.
    """
    wx = inv_nu * np.cos(mu_rad) - np.cos(heading_rad)
    wy = inv_nu * np.sin(mu_rad) - np.sin(heading_rad)
    tol = rel_tol * (1.0 + np.abs(inv_nu))
    hit = (wx <= tol) & (wy * wy <= p * p * wx * wx * (1.0 + 1e3 * rel_tol) + tol * tol)
    unknown = ~(np.isfinite(wx) & np.isfinite(wy) & np.isfinite(p))
    return np.asarray(hit | unknown, dtype=np.bool_)


@dataclass(frozen=True, slots=True)
class _HalfCone:
    up: FloatArray
    dn: FloatArray
    up_dot: FloatArray
    dn_dot: FloatArray


def _half_cone(
    a: FloatArray,
    asin_a: FloatArray,
    zeta: FloatArray,
    a_dot: FloatArray,
    zeta_dot: FloatArray,
    inv_nu: FloatArray,
    nudot_over_nu: FloatArray,
) -> _HalfCone:
    """One of the two half-cones N21 (zeta) or N22 (zeta tilde), with the App. B rates.

    N2x is the arc where sin(eta + zeta) >= A/nu: [asin(A/nu) - zeta, +-pi - asin(A/nu) - zeta]
    (+pi for A/nu >= 0, -pi below), the whole circle (2*pi, 0) for A/nu <= -1, empty above 1.
    """
    # The listing recomputes asin(A/nu) as +-pi - up - zeta and dn + zeta before taking tan and
    # cos of it; the closed forms tan(asin x) = x / sqrt(1 - x^2), cos(asin x) = sqrt(1 - x^2)
    # are the same quantities without the rounding of the detour through pi.
    side = np.where(a >= 0.0, PI, -PI)
    dn = asin_a - zeta
    up = side - asin_a - zeta
    # (1 - a)(1 + a) keeps the precision near tangency (|A/nu| -> 1); the floor is cos(pi/2) in
    # floating point, what the listing divides by at exact tangency.
    cos_asin = np.maximum(np.sqrt((1.0 - a) * (1.0 + a)), _COS_HALF_PI)
    a_term = a_dot * inv_nu / cos_asin
    tan_term = a / cos_asin * nudot_over_nu
    up_dot = tan_term - a_term - zeta_dot
    dn_dot = a_term - tan_term - zeta_dot
    whole = a <= -1.0
    if whole.any():
        up = np.where(whole, TWO_PI, up)
        dn = np.where(whole, 0.0, dn)
        up_dot = np.where(whole, 0.0, up_dot)
        dn_dot = np.where(whole, 0.0, dn_dot)
    return _HalfCone(up, dn, up_dot, dn_dot)


def _exact_intersection(
    mask: BoolArray,
    n21: _HalfCone,
    n22: _HalfCone,
    asin_a1: FloatArray,
    asin_a2: FloatArray,
    up: FloatArray,
    dn: FloatArray,
    up_dot: FloatArray,
    dn_dot: FloatArray,
    count: IntArray,
) -> None:
    """N21 intersected with N22 exactly, for nu < 1 (CORRECTIONS K10).

    Every piece starts at N21_dn or N22_dn and ends at N21_up or N22_up, so the pieces carry the
    thesis's own bound values and rates. Order: the piece starting at N21_dn, then the one
    starting at N22_dn (the thesis's split order); ``up`` is moved by 2*pi so |up - dn| < 2*pi.
    """
    idx = mask.nonzero()[0]
    u1, d1, u1d, d1d = n21.up[idx], n21.dn[idx], n21.up_dot[idx], n21.dn_dot[idx]
    u2, d2, u2d, d2d = n22.up[idx], n22.dn[idx], n22.up_dot[idx], n22.dn_dot[idx]
    len1 = PI - 2.0 * asin_a1[idx]
    len2 = PI - 2.0 * asin_a2[idx]
    end1 = d1 + len1
    start2 = d1 + mod_2pi(d2 - d1)
    slot = np.zeros(idx.shape[0], dtype=np.int64)
    for piece_start, piece_dn, piece_dn_dot, shifted in (
        (d1, d1, d1d, start2 - TWO_PI + len2),
        (start2, d2, d2d, start2 + len2),
    ):
        end = np.minimum(end1, shifted)
        has = end > piece_start
        first_ends = end1 <= shifted
        pu = np.where(first_ends, u1, u2)
        pud = np.where(first_ends, u1d, u2d)
        width = pu - piece_dn
        pu = np.where(width >= TWO_PI, pu - TWO_PI, np.where(width <= -TWO_PI, pu + TWO_PI, pu))
        rows = idx[has]
        cols = slot[has]
        up[rows, cols] = pu[has]
        dn[rows, cols] = piece_dn[has]
        up_dot[rows, cols] = pud[has]
        dn_dot[rows, cols] = piece_dn_dot[has]
        slot = slot + has
    count[idx] = slot
