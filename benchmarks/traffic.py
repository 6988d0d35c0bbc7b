"""Synthetic traffic for the benchmarks: N aircraft at a chosen density (local ENU, m, m/s, rad)."""

from __future__ import annotations

import math

import numpy as np

from swarm_ca.core import Traffic

SPEED_MIN_MPS = 10.0
SPEED_MAX_MPS = 20.0


def traffic(n: int, *, neighbours: float = 5.0, dmax_m: float = 400.0, seed: int = 0) -> Traffic:
    """N aircraft, uniformly spread so that about ``neighbours`` lie within DMAX of each.

    Positions are uniform on a square whose side puts ``neighbours`` aircraft, on average, inside
    a horizontal circle of radius ``dmax_m``, within +-20 m of the origin's height; speeds are
    uniform in [SPEED_MIN_MPS, SPEED_MAX_MPS], courses uniform, flight-path angles within
    +-0.05 rad.
    """
    rng = np.random.default_rng(seed)
    side = math.sqrt(n * math.pi * dmax_m**2 / neighbours)
    pos = np.column_stack(
        (rng.uniform(0, side, n), rng.uniform(0, side, n), rng.uniform(-20, 20, n))
    )
    return Traffic.create(
        np.arange(1, n + 1),
        pos,
        rng.uniform(SPEED_MIN_MPS, SPEED_MAX_MPS, n),
        rng.uniform(-math.pi, math.pi, n),
        rng.uniform(-0.05, 0.05, n),
    )
