"""The operator's active cone bounds: hand-built encounters and agreement with fleet_step.

Frames as in the core: x east, y north, z up; courses counter-clockwise from east; SI units.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm_ca.core import AvoidanceParams, FleetMemory, Snapshot, Traffic, fleet_step
from swarm_ca.core.display import ActiveCones, active_cone_bounds

DEFAULT = AvoidanceParams()
TWO_PI = 2.0 * math.pi


def inside(angle_rad: float, dn_rad: float, up_rad: float, *, tol: float = 1e-9) -> bool:
    """The counter-clockwise arc dn -> up contains the angle (modulo 2*pi)."""
    return (angle_rad - dn_rad) % TWO_PI <= (up_rad - dn_rad) + tol


def angle_diff(a: float, b: float) -> float:
    """The difference of two angles, wrapped into [-pi, pi)."""
    return (a - b + math.pi) % TWO_PI - math.pi


def head_on(theta_rad: float = 0.0, *, half_range_m: float = 150.0, z_m: float = 100.0) -> Traffic:
    """Two aircraft closing head-on along the direction theta at equal speed and altitude."""
    u = np.array([math.cos(theta_rad), math.sin(theta_rad), 0.0])
    pos = np.array([[0.0, 0.0, z_m]]) + np.outer([-half_range_m, half_range_m], u)
    return Traffic.create([3, 8], pos, [20.0, 20.0], [theta_rad, theta_rad + math.pi])


def partners(ids: np.ndarray, owner: np.ndarray, partner: np.ndarray) -> list[tuple[int, int]]:
    return sorted(zip(ids[owner].tolist(), partner.tolist(), strict=True))


def row(cones: ActiveCones, vehicle_id: int) -> int:
    return int(np.searchsorted(cones.ids, vehicle_id))


# ----------------------------------------------------------------------------------- head-on
@pytest.mark.parametrize("theta_rad", [0.0, 0.7, math.pi / 2, 3.1, -3.1, -1.2])
def test_head_on_velocity_lies_between_bounds_symmetric_about_the_line_of_sight(
    theta_rad: float,
) -> None:
    ac = head_on(theta_rad)
    cones = active_cone_bounds(Snapshot.of(ac), [3, 8], params=DEFAULT)
    assert cones.in_conflict.tolist() == [True, True]
    assert cones.has_horizontal.tolist() == [True, True]
    assert cones.has_vertical.tolist() == [True, True]
    for vid, course, los in (
        (3, theta_rad, theta_rad),
        (8, theta_rad + math.pi, theta_rad + math.pi),
    ):
        k = row(cones, vid)
        dn, up = float(cones.course_dn_rad[k]), float(cones.course_up_rad[k])
        assert -math.pi <= dn < math.pi
        assert dn <= up < dn + TWO_PI
        assert inside(course, dn, up)
        # Symmetric about the line of sight (which is the course here): equal half-widths.
        assert angle_diff(up, los) == pytest.approx(-angle_diff(dn, los), abs=1e-9)
        assert 0.0 < angle_diff(up, los) < math.pi / 2
        # Level flight at one altitude: the vertical cone is symmetric about the horizon.
        fdn, fup = float(cones.fpa_dn_rad[k]), float(cones.fpa_up_rad[k])
        assert inside(0.0, fdn, fup)
        assert fup == pytest.approx(-fdn, abs=1e-9)
    # Both aircraft see the same geometry: the same cone width.
    widths = cones.course_up_rad - cones.course_dn_rad
    assert widths[0] == pytest.approx(widths[1], rel=1e-9)


def test_head_on_partners_are_each_other_as_in_fleet_step() -> None:
    snap = Snapshot.of(head_on(0.3))
    cones = active_cone_bounds(snap, [8, 3, 8], params=DEFAULT)
    assert cones.ids.tolist() == [3, 8]
    _, decision = fleet_step(FleetMemory.empty(), snap, DEFAULT)
    assert partners(cones.ids, cones.partner_owner, cones.partner_id) == [(3, 8), (8, 3)]
    assert partners(decision.ids, decision.partner_owner, decision.partner_id) == [(3, 8), (8, 3)]
    assert cones.partner_kind.tolist() == [0, 0]


def test_offset_encounter_bounds_still_hold_the_velocity_off_centre() -> None:
    ac = Traffic.create(
        [1, 2], [[-150.0, 0.0, 50.0], [150.0, 20.0, 50.0]], [20.0, 20.0], [0.0, math.pi]
    )
    cones = active_cone_bounds(Snapshot.of(ac), [1], params=DEFAULT)
    dn, up = float(cones.course_dn_rad[0]), float(cones.course_up_rad[0])
    assert inside(0.0, dn, up)
    # The intruder passes to the left: more of the cone lies left of the course than right.
    assert angle_diff(up, 0.0) > -angle_diff(dn, 0.0) > 0.0


def test_a_track_intruder_is_a_partner_of_kind_one() -> None:
    ac = Traffic.create([5], [[-150.0, 0.0, 80.0]], [20.0], [0.0])
    tr = Traffic.create(
        [1, 2], [[150.0, 0.0, 80.0], [0.0, 900.0, 80.0]], [20.0, 20.0], [math.pi, 0.0]
    )
    cones = active_cone_bounds(Snapshot.of(ac, tr), [5], params=DEFAULT)
    assert cones.in_conflict.tolist() == [True]
    assert cones.partner_kind.tolist() == [1]
    assert cones.partner_id.tolist() == [1]
    assert inside(0.0, float(cones.course_dn_rad[0]), float(cones.course_up_rad[0]))


# --------------------------------------------------------------------------- not in conflict
def test_an_aircraft_not_in_conflict_gets_no_bounds() -> None:
    # 3 and 8 head-on; 20 flies away from them, 300 m higher.
    ac = Traffic.create(
        [3, 8, 20],
        [[-150.0, 0.0, 100.0], [150.0, 0.0, 100.0], [0.0, 350.0, 400.0]],
        [20.0, 20.0, 20.0],
        [0.0, math.pi, math.pi / 2],
    )
    cones = active_cone_bounds(Snapshot.of(ac), [20, 3], params=DEFAULT)
    assert cones.ids.tolist() == [3, 20]
    assert cones.in_conflict.tolist() == [True, False]
    assert cones.has_horizontal.tolist() == [True, False]
    assert cones.has_vertical.tolist() == [True, False]
    assert math.isnan(cones.course_dn_rad[1])
    assert math.isnan(cones.fpa_up_rad[1])
    assert cones.ids[cones.partner_owner].tolist() == [3]


def test_beyond_dmax_there_is_a_cone_but_no_conflict_and_no_bounds() -> None:
    # Head-on at 600 m: the velocity is in the cone, but the DMAX gate (400 m) cancels it.
    cones = active_cone_bounds(Snapshot.of(head_on(half_range_m=300.0)), [3, 8], params=DEFAULT)
    assert cones.in_conflict.tolist() == [False, False]
    assert not cones.has_horizontal.any()
    assert cones.partner_id.size == 0


def test_no_own_ships_and_unknown_ids() -> None:
    snap = Snapshot.of(head_on())
    empty = active_cone_bounds(snap, [], params=DEFAULT)
    assert len(empty) == 0
    assert empty.partner_id.size == 0
    with pytest.raises(ValueError, match="not in the traffic"):
        active_cone_bounds(snap, [3, 99], params=DEFAULT)


# -------------------------------------------------------------------------- latched memory
def test_with_the_memory_the_step_used_the_evaluation_is_the_steps_own() -> None:
    params = DEFAULT
    memory = FleetMemory.empty()
    ac = head_on(0.0)
    dt_s = params.dt_s
    for _ in range(15):
        snap = Snapshot.of(ac)
        before = {int(v): memory.get(int(v)).flags for v in ac.ids}
        memory, decision = fleet_step(memory, snap, params)
        cones = active_cone_bounds(snap, ac.ids, flags=before, params=params)
        assert cones.in_conflict.tolist() == decision.in_conflict.tolist()
        assert not (cones.has_horizontal & ~cones.in_conflict).any()
        # Fly the commanded turn one step (constant speed).
        course = ac.course_rad + decision.course_rate_radps * dt_s
        vel = np.column_stack((np.cos(course), np.sin(course), np.zeros(2))) * 20.0
        ac = Traffic.create(ac.ids, ac.pos_enu_m + vel * dt_s, ac.speed_mps, course)


# ------------------------------------------------------------------------------ properties
def _finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def pairs(draw: st.DrawFn) -> Traffic:
    """Two aircraft within a few hundred metres, aimed near a common point."""
    ids = draw(st.lists(st.integers(1, 2**32 - 1), min_size=2, max_size=2, unique=True))
    aim = (draw(_finite(-40.0, 40.0)), draw(_finite(-40.0, 40.0)))
    scatter = draw(st.sampled_from([0.05, 0.3, math.pi]))
    pos = [
        (draw(_finite(-250.0, 250.0)), draw(_finite(-250.0, 250.0)), draw(_finite(-15.0, 15.0)))
        for _ in range(2)
    ]
    course = [
        math.atan2(aim[1] - p[1], aim[0] - p[0]) + draw(_finite(-scatter, scatter)) for p in pos
    ]
    return Traffic.create(
        ids,
        np.array(pos),
        [draw(_finite(0.0, 30.0)) for _ in range(2)],
        course,
        [draw(_finite(-0.3, 0.3)) for _ in range(2)],
    )


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pairs())
def test_bounds_agree_with_fleet_step_in_conflict(ac: Traffic) -> None:
    snap = Snapshot.of(ac)
    _, decision = fleet_step(FleetMemory.empty(), snap, DEFAULT)
    cones = active_cone_bounds(snap, ac.ids, params=DEFAULT)
    assert cones.ids.tolist() == ac.ids.tolist()
    # Rule 1: the same conflict decision, and bounds only in conflict.
    assert cones.in_conflict.tolist() == decision.in_conflict.tolist()
    assert not (cones.has_horizontal & ~cones.in_conflict).any()
    assert not (cones.has_vertical & ~cones.in_conflict).any()
    rh = float(np.hypot(*(ac.pos_enu_m[0, :2] - ac.pos_enu_m[1, :2])))
    for k in range(2):
        if cones.has_horizontal[k]:
            dn, up = float(cones.course_dn_rad[k]), float(cones.course_up_rad[k])
            assert -math.pi <= dn < math.pi
            assert dn <= up < dn + TWO_PI
            assert inside(float(ac.course_rad[k]), dn, up)
        if cones.has_vertical[k]:
            fpa = float(np.clip(ac.fpa_rad[k], -DEFAULT.max_abs_fpa_rad, DEFAULT.max_abs_fpa_rad))
            assert inside(fpa, float(cones.fpa_dn_rad[k]), float(cones.fpa_up_rad[k]))
        if cones.in_conflict[k] and not cones.has_horizontal[k]:
            # Rule 3: no usable horizontal cone only inside the protection circle, or when a
            # slower own-ship's cone covers every course.
            assert rh <= DEFAULT.r_lat_m or ac.speed_mps[k] < ac.speed_mps[1 - k]
    if cones.in_conflict.any():
        assert partners(cones.ids, cones.partner_owner, cones.partner_id) == partners(
            decision.ids, decision.partner_owner, decision.partner_id
        )
