"""Monte-Carlo statistics: paired counts, the risk ratio's bootstrap interval, Wilson rates."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.stats import PairedCounts, risk_ratio, wilson


def test_paired_counts_sort_every_encounter_into_one_kind() -> None:
    with_ = np.array([False, True, True, False, False])
    without = np.array([True, True, False, False, True])
    c = PairedCounts.of(with_, without)
    assert (c.resolved, c.unresolved, c.induced, c.neither) == (2, 1, 1, 1)
    assert (c.n, c.with_avoidance, c.without) == (5, 2, 3)
    with pytest.raises(ValueError, match="one event flag per encounter"):
        PairedCounts.of(with_, without[:4])


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    # Wilson score intervals at 95 % (Newcombe 1998, Table I, and direct evaluation).
    [
        (0, 10, 0.0, 0.2775),
        (5, 10, 0.2366, 0.7634),
        (10, 10, 0.7225, 1.0),
        (29, 10_000, 0.00202, 0.00417),
    ],
)
def test_wilson_intervals_match_the_closed_form(k: int, n: int, low: float, high: float) -> None:
    e = wilson(k, n)
    assert e.value == k / n
    assert e.low == pytest.approx(low, abs=5e-5)
    assert e.high == pytest.approx(high, abs=5e-5)


def test_wilson_rejects_impossible_counts() -> None:
    with pytest.raises(ValueError, match="0 <= k <= n"):
        wilson(3, 2)


def test_risk_ratio_is_seeded_and_undefined_without_events_without_avoidance() -> None:
    c = PairedCounts(resolved=1595, unresolved=5, induced=0, neither=8400)
    a, b = risk_ratio(c, seed=3), risk_ratio(c, seed=3)
    assert a == b
    assert a.value == pytest.approx(5 / 1600)
    assert math.isnan(risk_ratio(PairedCounts(0, 0, 4, 10)).value)


@given(st.integers(0, 200), st.integers(0, 200), st.integers(0, 200), st.integers(0, 2000))
def test_the_risk_ratio_interval_holds_its_estimate(
    resolved: int, unresolved: int, induced: int, neither: int
) -> None:
    c = PairedCounts(resolved, unresolved, induced, neither)
    e = risk_ratio(c, resamples=2_000)
    if c.without == 0:
        assert math.isnan(e.value)
        return
    assert 0.0 <= e.low <= e.high
    # A percentile interval need not hold the estimate exactly; it does within resampling error
    # unless the ratio is degenerate (all events resolved, or none).
    slack = 0.05 * (1.0 + e.value)
    assert e.low - slack <= e.value <= e.high + slack


def test_with_no_event_under_avoidance_the_upper_bound_is_wilsons() -> None:
    c = PairedCounts(resolved=325, unresolved=0, induced=0, neither=1675)
    e = risk_ratio(c)
    assert (e.value, e.low) == (0.0, 0.0)
    assert e.high == pytest.approx(wilson(0, 2000).high / (325 / 2000))
    assert 0.0 < e.high < 0.02
