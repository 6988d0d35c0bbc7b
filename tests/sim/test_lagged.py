"""sim.lagged: the agents' own logic flying simulated multirotors in virtual time."""

from __future__ import annotations

from dataclasses import replace

import pytest

from sim.demo import Leg
from sim.lagged import Trial, demo_legs, fly
from sim.vehicle.plant import ideal, realistic
from swarm_ca.core import AvoidanceParams


def test_alone_on_its_leg_it_never_avoids_and_stays_on_the_line() -> None:
    res = fly(Trial([Leg(1, "solo", (0.0, 0.0), 30.0)], ideal(), duration_s=20.0))
    assert res.pairs == {}
    assert res.avoiding_s == {1: 0.0}
    assert res.deviation_m[1] < 0.5


def test_far_apart_legs_are_not_an_encounter() -> None:
    legs = [Leg(1, "a", (0.0, 0.0), 0.0), Leg(2, "b", (2000.0, 0.0), 180.0)]
    res = fly(Trial(legs, ideal(), duration_s=20.0))
    assert res.avoiding_s == {1: 0.0, 2: 0.0}
    assert res.pairs[(1, 2)].min_lateral_m > 1900.0


def test_ideal_three_ship_is_resolved_as_through_the_real_stack() -> None:
    # The real stack's ideal three-ship: pairs 43.6-46.9 m apart, route deviation 25-28 m
    # (README); the agents here exchange the same messages through no network.
    res = fly(Trial(demo_legs(["three-ship"]), ideal(), seed=3))
    assert all(p.kept for p in res.pairs.values())
    for pair in res.pairs.values():
        assert 38.0 < pair.min_lateral_m < 60.0
    assert all(10.0 < d < 40.0 for d in res.deviation_m.values())
    assert all(a > 5.0 for a in res.avoiding_s.values())


def test_without_avoidance_the_three_ship_collides() -> None:
    # A volume too small to matter: the agents see no conflict and fly through the centre.
    tiny = replace(AvoidanceParams(), r_lat_m=0.01, vo_m=0.01)
    res = fly(Trial(demo_legs(["three-ship"]), ideal(), params=tiny, seed=3))
    assert not any(p.kept for p in res.pairs.values())
    assert max(p.min_lateral_m for p in res.pairs.values()) < 5.0


def test_a_trial_is_deterministic_for_its_seed() -> None:
    trial = Trial(demo_legs(["head-on"]), realistic(), seed=11, duration_s=28.0)
    assert fly(trial) == fly(trial)
    other = fly(replace(trial, seed=12))
    assert other != fly(trial)


@pytest.mark.parametrize("groups", [["head-on"], ["three-ship"]])
def test_realistic_plant_keeps_its_trials_finite_and_bounded(groups: list[str]) -> None:
    res = fly(Trial(demo_legs(groups), realistic(), seed=5))
    for pair in res.pairs.values():
        assert 0.0 <= pair.min_lateral_m <= pair.min_slant_m < 1e4
    assert all(0.0 <= d < 1e3 for d in res.deviation_m.values())


@pytest.mark.parametrize("seed", [11, 22])
def test_realistic_head_on_that_the_old_hold_lost_keeps_separation(seed: int) -> None:
    # Holding the first report out of conflict (before 426aa81) lost these two: 14.8 and
    # 21.4 m laterally, 15.7 and 22.1 m slant. Holding the last command resolves them laterally.
    res = fly(Trial(demo_legs(["head-on"]), realistic(), seed=seed))
    pair = res.pairs[(1, 2)]
    assert pair.kept
    assert pair.min_lateral_m > 40.0


def test_realistic_three_ship_that_restarted_its_climb_from_a_report_keeps_separation() -> None:
    # Seed 88: one tick out of conflict re-initialised aircraft 3's pitch integrator from a
    # gust's -4 degree report; with its climb latched it descended for 10 s into aircraft 5,
    # which climbed (a loss of separation with integrator_hold off). Rule 12 keeps the climb.
    trial = Trial(demo_legs(["three-ship"]), realistic(), seed=88)
    res = fly(trial)
    assert all(p.kept for p in res.pairs.values())
    assert min(p.min_slant_m for p in res.pairs.values()) > 35.0
    off = fly(replace(trial, params=replace(AvoidanceParams(), integrator_hold=False)))
    assert not off.pairs[(3, 5)].kept
