"""Angle wrapping on the circle, as the thesis listings do it (radians, vectorised).

The thesis (Smith 2009, App. H) wraps with single or repeated 2*pi corrections rather than with a
modulo; the exact sequence of floating-point additions decides ties between touching cone bounds,
so these functions repeat it operation for operation.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

TWO_PI = 2.0 * math.pi

FloatArray = NDArray[np.float64]


def wrap_mpi2pi(angle_rad: FloatArray) -> FloatArray:
    """Wrap into [-pi, pi] with at most one 2*pi correction (thesis ``wrap_mpi2pi``).

    References
    ----------
    Smith 2009, App. H, ``wrap_mpi2pi``.
    """
    # Adding 0.0 leaves every value unchanged, so the arithmetic form equals the branches.
    a = np.asarray(angle_rad, dtype=np.float64)
    return np.asarray((a - TWO_PI * (a > math.pi)) + TWO_PI * (a < -math.pi), dtype=np.float64)


def wrap_pos(angle_rad: FloatArray) -> FloatArray:
    """Add 2*pi until non-negative, one addition at a time (thesis ``wrap_pos``).

    Non-finite entries are returned unchanged (the thesis loop would never end on -inf).
    """
    out = np.array(angle_rad, dtype=np.float64, copy=True)
    todo = (out < 0.0) & np.isfinite(out)
    while todo.any():
        np.add(out, TWO_PI, out=out, where=todo)
        todo = out < 0.0
    return out


def wrap_neg(angle_rad: FloatArray) -> FloatArray:
    """Subtract 2*pi until non-positive, one subtraction at a time (thesis ``wrap_neg``)."""
    out = np.array(angle_rad, dtype=np.float64, copy=True)
    todo = (out > 0.0) & np.isfinite(out)
    while todo.any():
        np.subtract(out, TWO_PI, out=out, where=todo)
        todo = out > 0.0
    return out


def mod_2pi(angle_rad: FloatArray) -> FloatArray:
    """``mod(angle, 2*pi)`` with GNU Octave's semantics, in [0, 2*pi).

    Octave computes ``x - y*floor(x/y)`` and returns exactly 0 when ``x/y`` is within one
    machine epsilon (relative) of a non-zero integer; the oracle's arc tests depend on both.
    """
    x = np.asarray(angle_rad, dtype=np.float64)
    q = x / TWO_PI
    nearest = np.rint(q)
    # Octave's test as written, |(q - n) / n| < eps for n != 0 (|a / b| is |a| / |b| exactly).
    # |q - n| < eps |n| decides the same: eps |n| is exact, and a quotient |q - n| / |n| that
    # rounds up to eps would need |n| > 2**53, where q is an integer and q - n is 0.
    near = np.abs(q - nearest) < _EPS * np.abs(nearest)
    out = x - TWO_PI * np.floor(q)
    return np.where(near | (x == 0.0), 0.0, out)


_EPS = float(np.finfo(np.float64).eps)
