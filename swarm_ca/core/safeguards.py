"""Safeguards of the production layer against uncertain, late tracks (local ENU, m, m/s, rad).

Pure per-pair geometry and the range-opening manoeuvre that :mod:`swarm_ca.core.fleet` applies
as its production rules 8-10 (the rules block lives there). Pair arrays have one row per
own-ship/intruder pair; positions and velocities are ``ndarray of shape (P, 3)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core.arrays import columns

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def velocity_enu(speed_mps: FloatArray, course_rad: FloatArray, fpa_rad: FloatArray) -> FloatArray:
    """ENU velocities (n, 3) of speeds, courses (counter-clockwise from east) and fpas (up)."""
    cos_g = np.cos(fpa_rad)
    return columns(
        speed_mps * cos_g * np.cos(course_rad),
        speed_mps * cos_g * np.sin(course_rad),
        speed_mps * np.sin(fpa_rad),
    )


def enters_cylinder(
    rel_pos_m: FloatArray, rel_vel_mps: FloatArray, r_lat_m: FloatArray, vo_m: FloatArray
) -> BoolArray:
    """Per pair: a point at ``rel_pos`` moving at ``rel_vel`` is inside the cylinder now or later.

    The cylinder is centred on the origin: horizontal radius ``r_lat``, half-height ``vo``
    (open bounds, as the separation test). The point is inside at time t >= 0 when
    ``|p_h + w_h t| < R`` (a quadratic in t) and ``|p_z + w_z t| < VO`` (linear in t) on a common
    interval.

    Parameters
    ----------
    rel_pos_m, rel_vel_mps : ndarray of shape (P, 3)
    r_lat_m, vo_m : ndarray of shape (P,)

    Returns
    -------
    ndarray of bool, shape (P,)
    """
    with np.errstate(all="ignore"):
        p, w = rel_pos_m, rel_vel_mps
        # The quadratic in the time unit 1/s, s the larger horizontal speed component, so that
        # |w_h|^2 cannot underflow to "at rest" (a speed of 1e-293 m/s still moves).
        s = np.maximum(np.abs(w[:, 0]), np.abs(w[:, 1]))
        moving = s > 0.0
        scale = np.where(moving, s, 1.0)
        u0, u1 = w[:, 0] / scale, w[:, 1] / scale
        a = u0**2 + u1**2
        b = 2.0 * (p[:, 0] * u0 + p[:, 1] * u1)
        c = p[:, 0] ** 2 + p[:, 1] ** 2 - r_lat_m**2
        disc = b * b - 4.0 * a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        # Horizontal interval: between the roots while moving; always or never at rest.
        h_lo = np.where(moving, (-b - root) / (2.0 * a) / scale, np.where(c < 0.0, -np.inf, np.inf))
        h_hi = np.where(moving, (-b + root) / (2.0 * a) / scale, np.where(c < 0.0, np.inf, -np.inf))
        h_lo = np.where(moving & (disc <= 0.0), np.inf, h_lo)
        climbing = w[:, 2] != 0.0
        t_a = (-vo_m - p[:, 2]) / w[:, 2]
        t_b = (vo_m - p[:, 2]) / w[:, 2]
        level_inside = np.abs(p[:, 2]) < vo_m
        v_lo = np.where(climbing, np.minimum(t_a, t_b), np.where(level_inside, -np.inf, np.inf))
        v_hi = np.where(climbing, np.maximum(t_a, t_b), np.where(level_inside, np.inf, -np.inf))
        lo = np.maximum(np.maximum(h_lo, v_lo), 0.0)
        hi = np.minimum(h_hi, v_hi)
        return np.asarray(lo < hi, dtype=np.bool_)


def depth_inside(rel_pos_m: FloatArray, r_lat_m: FloatArray, vo_m: FloatArray) -> FloatArray:
    """Per pair: how deep the origin lies inside the cylinder about ``rel_pos`` (0 outside).

    ``min(1 - r_h / R, 1 - |dz| / VO)``, clipped at 0: the fraction of the nearer face's
    distance still to go.
    """
    rh = np.hypot(rel_pos_m[:, 0], rel_pos_m[:, 1])
    depth = np.minimum(1.0 - rh / r_lat_m, 1.0 - np.abs(rel_pos_m[:, 2]) / vo_m)
    return np.asarray(np.maximum(depth, 0.0), dtype=np.float64)


_TIE_RAD = 1e-9
COINCIDENT_M = 1e-3
"""Offsets below this count as none in the escape manoeuvre: horizontally, straight above or
below; vertically, level (a bearing or a side over a sub-millimetre offset is rounding)."""


def escape_rates(
    rel_pos_m: FloatArray,
    course_rad: FloatArray,
    fpa_rad: FloatArray,
    sense: IntArray,
    *,
    fpa_target_rad: float,
    time_constant_s: float,
) -> tuple[FloatArray, FloatArray, IntArray]:
    """The range-opening manoeuvre of own-ships inside an intruder's protected volume.

    Horizontally the course turns toward the bearing away from the intruder (the direction of
    own velocity that opens the horizontal range fastest), to the right when it flies straight
    at the intruder, not at all when the intruder is within ``COINCIDENT_M`` horizontally;
    vertically the flight-path angle goes
    to ``sense * fpa_target`` and never against the sense. Both are proportional commands that
    reach their target in ``time_constant_s``; the command limits then saturate them.

    Parameters
    ----------
    rel_pos_m : ndarray of shape (k, 3)
        Intruder minus own-ship position.
    course_rad, fpa_rad : ndarray of shape (k,)
        Own course (counter-clockwise from east) and flight-path angle.
    sense : ndarray of int, shape (k,)
        Latched vertical sense (+1 climb, -1 descend, 0 none). Without one the own-ship moves
        away from the intruder vertically, and climbs when level with it (within
        ``COINCIDENT_M``).
    fpa_target_rad : float
    time_constant_s : float

    Returns
    -------
    (course_rate_radps, fpa_rate_radps, sense)
        Commands and the vertical sense flown.
    """
    dx, dy, dz = rel_pos_m[:, 0], rel_pos_m[:, 1], rel_pos_m[:, 2]
    rh = np.hypot(dx, dy)
    away = np.arctan2(-dy, -dx)
    delta = np.remainder(away - course_rad + np.pi, 2.0 * np.pi) - np.pi
    # Heading straight at the intruder: both turns open the range alike; turn right, as the
    # production tie rule does, rather than by the rounding of the bearing.
    delta = np.where(np.abs(np.abs(delta) - np.pi) <= _TIE_RAD, -np.pi, delta)
    # Straight above or below, to the precision of any position source: no horizontal
    # direction opens the range (and a bearing over a sub-millimetre offset is rounding).
    course_rate = np.where(rh > COINCIDENT_M, delta / time_constant_s, 0.0)
    flown = np.where(sense != 0, sense, np.where(dz > COINCIDENT_M, -1, 1)).astype(np.int64)
    gap = np.maximum(fpa_target_rad - flown * fpa_rad, 0.0)
    fpa_rate = flown * gap / time_constant_s
    return course_rate, fpa_rate, flown
