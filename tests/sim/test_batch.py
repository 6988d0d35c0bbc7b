"""Monte-Carlo batches: separation, the route measures, the return to the route."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sim.batch import _partner_closing, fly_batch, random_two_ship
from swarm_ca.core import AvoidanceParams, Snapshot, Traffic
from swarm_ca.io.encounter import partner_closing
from swarm_ca.io.world import TrackTable

PARAMS = AvoidanceParams()


def test_without_avoidance_nobody_leaves_the_route_and_most_aimed_pairs_lose_separation() -> None:
    enc = random_two_ship(200, seed=3)
    r = fly_batch(enc, duration_s=60.0, params=PARAMS, avoidance=False)
    assert float(r.max_deviation_m.max()) < 1e-6
    assert float(r.coverage_lost.max()) < 1e-9
    assert r.separation_lost.mean() > 0.3  # misses within 60 m of 30 m R, 15 m of 10 m VO
    assert not r.avoid_steps.any()


def test_avoidance_keeps_separation_and_the_return_gives_back_route_coverage() -> None:
    enc = random_two_ship(200, seed=3)
    kept = fly_batch(enc, duration_s=60.0, params=PARAMS)
    back = fly_batch(enc, duration_s=60.0, params=PARAMS, route_return=True)
    assert kept.separation_lost.sum() <= 2
    # The batch's abrupt return law loses separation in a few more encounters (bench_sim counts
    # them), never a near collision.
    assert not kept.near_collision.any()
    assert not back.near_collision.any()
    avoided = kept.avoid_steps > 0
    assert avoided.sum() > 50
    # Returning gives back most of the route coverage lost.
    assert back.coverage_lost[avoided].mean() < 0.6 * kept.coverage_lost[avoided].mean()
    assert np.median(back.max_deviation_m[avoided]) < np.median(kept.max_deviation_m[avoided])


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-500, 500),
    st.floats(-500, 500),
    st.floats(-30, 30),
    st.floats(0, 25),
    st.floats(-math.pi, math.pi),
    st.floats(0, 25),
    st.floats(-math.pi, math.pi),
)
def test_the_vectorised_hold_test_is_the_shells(
    x: float, y: float, z: float, v0: float, c0: float, v1: float, c1: float
) -> None:
    pos = np.array([[0.0, 0.0, 0.0], [x, y, z]])
    speed, course, fpa = np.array([v0, v1]), np.array([c0, c1]), np.zeros(2)
    # Away from the rule's boundaries, where the two roundings may differ.
    rel_v = (v1 * math.cos(c1) - v0 * math.cos(c0), v1 * math.sin(c1) - v0 * math.sin(c0))
    assume(abs(x * rel_v[0] + y * rel_v[1]) > 1e-6)
    assume(abs(math.sqrt(x * x + y * y + z * z) - PARAMS.dmax_m) > 1e-6)
    batch = _partner_closing(pos, speed, course, fpa, 1, 2, PARAMS.dmax_m)
    snap = Snapshot.of(Traffic.create([1, 2], pos, speed, course))
    table = TrackTable((), (), 0)
    for own, other in ((1, 2), (2, 1)):
        shell = partner_closing(
            snap, table, own_id=own, partners=frozenset({(0, other)}), dmax_m=PARAMS.dmax_m
        )
        assert bool(batch[own - 1]) == shell
