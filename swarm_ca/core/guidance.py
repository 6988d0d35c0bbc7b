"""Guidance-bound choice and proportional navigation on a cone bound (rad, rad/s, m/s, m/s^2).

The avoidance command steers the velocity vector out of the cone that contains it by
proportional navigation on the rate of one of the cone's bounds, a = N V alpha_dot_pn
(Smith 2009, Eq. (4)); which bound is chosen by the signs and magnitudes of the two bound rates
(Tables 3-1 and 3-2 as the App. H code implements them) and latched for the encounter.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core.angles import TWO_PI, wrap_mpi2pi

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


class Bound(IntEnum):
    """The latched guidance bound (the thesis's ``flag``/``flagv``)."""

    NONE = 0
    UPPER = 1
    LOWER = 2


def heading_inside(
    up_rad: FloatArray, dn_rad: FloatArray, heading_rad: FloatArray, *, test: str
) -> BoolArray:
    """Whether the heading (or flight-path angle) lies inside each cone.

    Parameters
    ----------
    up_rad, dn_rad : ndarray of shape (n,)
        Absolute cone bounds.
    heading_rad : ndarray of shape (n,)
        Own course (horizontal plane) or flight-path angle (vertical plane), in [-pi, pi].
    test : {"complete", "thesis_h", "thesis_v"}
        ``complete``: the arc [dn, up] contains the heading modulo 2*pi (CORRECTIONS K12);
        ``thesis_h``/``thesis_v``: the App. H horizontal and vertical tests, which miss cones
        that straddle the wrap (FIXES K12).

    References
    ----------
    Smith 2009, App. H ``cc_pn_aa`` ("horizontal/vertical evasive maneuver").
    """
    up_norm = wrap_mpi2pi(up_rad) - heading_rad
    dn_norm = wrap_mpi2pi(dn_rad) - heading_rad
    dn_norm = np.where(up_norm < dn_norm, dn_norm - TWO_PI, dn_norm)
    straddles = (up_norm >= 0.0) & (dn_norm <= 0.0)
    if test == "complete":
        return np.asarray(
            straddles
            | ((up_norm >= -TWO_PI) & (dn_norm <= -TWO_PI))
            | ((up_norm >= TWO_PI) & (dn_norm <= TWO_PI)),
            dtype=np.bool_,
        )
    if test == "thesis_h":
        return np.asarray(
            straddles
            | ((up_norm <= -3.0 * math.pi / 2.0) & (dn_norm <= -TWO_PI))
            | ((up_norm >= TWO_PI) & (dn_norm >= 3.0 * math.pi / 2.0)),
            dtype=np.bool_,
        )
    if test == "thesis_v":
        return np.asarray(straddles, dtype=np.bool_)
    raise ValueError(f"unknown inside test {test!r}")


def select_bound(
    up_rate_radps: FloatArray, dn_rate_radps: FloatArray, *, vertical: bool | BoolArray
) -> IntArray:
    """Guidance bound by Table 3-1 (horizontal) or the App. H rows of Table 3-2 (vertical).

    Columns are the sign patterns of the two bound rates, tested in the listing's order; rows
    compare their magnitudes. In the horizontal plane, bounds moving apart (opposite signs)
    steer on the faster bound and bounds moving together on the slower one. The vertical code
    picks the opposite row to Table 3-2 in the opposite-sign columns (FIXES K1), in every layer.
    ``vertical`` is one plane for every cone or a per-cone mask (True: vertical).

    Returns
    -------
    ndarray of int
        ``Bound.UPPER`` (1) or ``Bound.LOWER`` (2); 0 where no column applies (NaN rates).

    References
    ----------
    Smith 2009, Tables 3-1 and 3-2; App. H ``cc_pn_aa``.
    """
    u, d = up_rate_radps, dn_rate_radps
    up_slower = np.abs(u) <= np.abs(d)
    col1 = (u >= 0.0) & (d <= 0.0)
    col2 = (u <= 0.0) & (d >= 0.0)
    col3 = (u >= 0.0) & (d >= 0.0)
    col4 = (u <= 0.0) & (d <= 0.0)
    # Horizontal: bounds moving apart (columns 1, 2) steer on the faster bound, together (3, 4)
    # on the slower. Vertical (K1 rows): columns 1 and 4 on the slower, 2 and 3 on the faster.
    slower_v = col1 | (col4 & ~col2 & ~col3)
    slower_h = (col3 | col4) & ~col1 & ~col2
    if isinstance(vertical, bool):
        slower = slower_v if vertical else slower_h
    else:
        slower = np.where(vertical, slower_v, slower_h)
    pick_up = np.where(slower, up_slower, ~up_slower)
    out = np.where(pick_up, int(Bound.UPPER), int(Bound.LOWER))
    return np.where(col1 | col2 | col3 | col4, out, 0).astype(np.int64)


def pn_command(
    angle_rad: FloatArray,
    angle_rate_radps: FloatArray,
    heading_rad: FloatArray,
    speed_mps: FloatArray,
    *,
    nav_gain: float,
) -> tuple[FloatArray, FloatArray]:
    """Proportional navigation on the chosen bound, split along and across the velocity.

    a = N V alpha_dot_pn (Eq. (4)) perpendicular to the bound; its components are the rate of
    the velocity direction, -a/V cos(alpha_pn - alpha), and the along-track acceleration,
    -a sin(alpha_pn - alpha) (the terms of Eqs. (5)-(7)).

    Returns
    -------
    (rate_radps, accel_mps2)

    References
    ----------
    Smith 2009, Eqs. (4)-(7).
    """
    accel = nav_gain * speed_mps * angle_rate_radps
    rate = -accel / speed_mps * np.cos(angle_rad - heading_rad)
    along = -accel * np.sin(angle_rad - heading_rad)
    return rate, along


def tie_break(
    chosen: IntArray,
    up_rad: FloatArray,
    dn_rad: FloatArray,
    up_rate_radps: FloatArray,
    dn_rate_radps: FloatArray,
    heading_rad: FloatArray,
    *,
    vertical: bool | BoolArray,
    rel_tol: float | FloatArray,
) -> IntArray:
    """Deterministic choice when the two bound rates are equal in magnitude (production rule).

    On an exactly symmetric encounter the two bounds move at the same rate and the table's
    choice, hence the turn direction, is decided by rounding. Within ``rel_tol`` (relative)
    this rule picks the bound whose command turns right (clockwise, the rules of the air for a
    head-on encounter) in the horizontal plane and climbs in the vertical plane; vertical senses
    are then set by the coordination by vehicle id. If both bounds command the same hand the
    table's choice stands. ``vertical`` is one plane for every cone or a per-cone mask;
    ``rel_tol`` one tolerance or one per cone, a negative one meaning "never a tie".
    """
    mag_u = np.abs(up_rate_radps)
    mag_d = np.abs(dn_rate_radps)
    tie = np.abs(mag_u - mag_d) <= rel_tol * np.maximum(mag_u, mag_d)
    if not isinstance(rel_tol, float):
        tie &= np.asarray(rel_tol) >= 0.0
    # Sign of the PN rate command per bound: -rate * cos(bound - heading).
    s_up = -up_rate_radps * np.cos(up_rad - heading_rad)
    s_dn = -dn_rate_radps * np.cos(dn_rad - heading_rad)
    # The preferred hand: climbing (positive) vertically, turning right (negative) horizontally.
    if isinstance(vertical, bool):
        good_up = s_up > 0.0 if vertical else s_up < 0.0
        good_dn = s_dn > 0.0 if vertical else s_dn < 0.0
    else:
        good_up = np.where(vertical, s_up > 0.0, s_up < 0.0)
        good_dn = np.where(vertical, s_dn > 0.0, s_dn < 0.0)
    prefer_up = good_up & ~good_dn
    prefer_dn = good_dn & ~good_up
    out = np.where(tie & prefer_up, int(Bound.UPPER), chosen)
    return np.asarray(np.where(tie & prefer_dn, int(Bound.LOWER), out), dtype=np.int64)
