"""Monte-Carlo statistics of DESIGN.md §7: paired risk ratios and rates, with confidence intervals.

An encounter set is flown twice with the same seeds, with and without avoidance, so every
encounter gives a pair of outcomes (event with avoidance, event without). The counts of the four
kinds of pair are what every statistic here is made of:

- *resolved*: an event without avoidance, none with it;
- *unresolved*: an event in both runs;
- *induced*: an event only with avoidance (the avoidance caused it);
- neither.

Rules
-----
1. The risk ratio is P(event with avoidance) / P(event without) = (unresolved + induced) /
   (resolved + unresolved), the figure of merit of collision-avoidance safety studies.
2. Its interval is a percentile bootstrap over encounters, resampling the pairs (the four counts
   are multinomial): the two runs are not independent samples, and a ratio's interval from two
   separate binomial intervals would ignore that. The generator is seeded: the same counts always
   give the same interval. With no event at all under avoidance the bootstrap cannot draw one,
   so the upper bound is then the Wilson upper bound of that rate (rule 3) over the rate without
   avoidance.
3. A single rate (events per encounter, induced events per encounter) gets the Wilson score
   interval, which stays inside [0, 1] and is sensible at 0 events.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np
from numpy.typing import NDArray

BoolArray = NDArray[np.bool_]

Z_95 = NormalDist().inv_cdf(0.975)
"""The standard normal quantile of 0.975 (1.96)."""


@dataclass(frozen=True, slots=True)
class PairedCounts:
    """The four kinds of encounter pair (module docstring)."""

    resolved: int
    unresolved: int
    induced: int
    neither: int

    @classmethod
    def of(cls, with_avoidance: BoolArray, without: BoolArray) -> PairedCounts:
        """Counts from per-encounter events of the two runs (same encounters, same order)."""
        w = np.asarray(with_avoidance, dtype=np.bool_)
        o = np.asarray(without, dtype=np.bool_)
        if w.shape != o.shape or w.ndim != 1:
            raise ValueError("the two runs must give one event flag per encounter each")
        return cls(
            resolved=int((o & ~w).sum()),
            unresolved=int((o & w).sum()),
            induced=int((w & ~o).sum()),
            neither=int((~o & ~w).sum()),
        )

    @property
    def n(self) -> int:
        """Encounters."""
        return self.resolved + self.unresolved + self.induced + self.neither

    @property
    def with_avoidance(self) -> int:
        """Encounters with the event when flown with avoidance."""
        return self.unresolved + self.induced

    @property
    def without(self) -> int:
        """Encounters with the event when flown without avoidance."""
        return self.resolved + self.unresolved


@dataclass(frozen=True, slots=True)
class Estimate:
    """A point estimate and its confidence interval."""

    value: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.value:.4f} [{self.low:.4f}, {self.high:.4f}]"


def risk_ratio(
    counts: PairedCounts, *, level: float = 0.95, resamples: int = 20_000, seed: int = 0
) -> Estimate:
    """Rule 1's ratio with rule 2's interval; NaN when no encounter has the event without."""
    if counts.without == 0:
        return Estimate(math.nan, math.nan, math.nan)
    value = counts.with_avoidance / counts.without
    if counts.with_avoidance == 0:
        z = NormalDist().inv_cdf(1.0 - (1.0 - level) / 2.0)
        upper = wilson(0, counts.n, z=z).high / (counts.without / counts.n)
        return Estimate(0.0, 0.0, upper)
    cells = np.array([counts.resolved, counts.unresolved, counts.induced, counts.neither])
    rng = np.random.default_rng(seed)
    draws = rng.multinomial(counts.n, cells / counts.n, size=resamples)
    num = draws[:, 1] + draws[:, 2]
    den = draws[:, 0] + draws[:, 1]
    ratios = num[den > 0] / den[den > 0]
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(ratios, [tail, 1.0 - tail])
    return Estimate(value, float(low), float(high))


def wilson(k: int, n: int, *, z: float = Z_95) -> Estimate:
    """Rule 3: the rate k / n with its Wilson score interval (z = 1.96: 95 %)."""
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n > 0, got k={k}, n={n}")
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denom
    return Estimate(p, max(centre - half, 0.0), min(centre + half, 1.0))
