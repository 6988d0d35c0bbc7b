"""The pure conversion from avoidance decisions to autopilot setpoints (ENU core -> NED/true)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_ca.io.autopilot import (
    AttitudeTarget,
    Firmware,
    OwnState,
    PlaneGuidedTargets,
    Setpoint,
    VelocityNed,
    setpoint_for,
    setpoint_from_kestrel,
)
from swarm_ca.io.autopilot.setpoints import validate_setpoint

EAST = OwnState(course_rad=0.0, fpa_rad=0.0, speed_mps=14.0, alt_rel_home_m=50.0)


@pytest.mark.parametrize("fw", [Firmware.ARDUCOPTER, Firmware.PX4])
def test_multirotor_straight_is_velocity_along_course(fw: Firmware) -> None:
    sp = setpoint_for(fw, EAST)
    assert isinstance(sp, VelocityNed)
    assert sp.vel_ned_mps == pytest.approx((0.0, 14.0, 0.0))


def test_ccw_course_rate_turns_left_and_climb_rate_climbs() -> None:
    sp = setpoint_for(
        Firmware.ARDUCOPTER,
        EAST,
        course_rate_radps=0.2,
        fpa_rate_radps=0.1,
        accel_mps2=1.0,
        lead_s=1.0,
    )
    assert isinstance(sp, VelocityNed)
    n, e, d = sp.vel_ned_mps
    assert n > 0  # heading east, a counter-clockwise turn goes north (left)
    assert d < 0  # climbing
    assert math.sqrt(n * n + e * e + d * d) == pytest.approx(15.0)
    assert math.atan2(n, e) == pytest.approx(0.2)


def test_velocity_vector_from_the_core_is_flown_directly() -> None:
    sp = setpoint_for(Firmware.PX4, EAST, velocity_enu_mps=(1.0, 2.0, 3.0))
    assert sp == VelocityNed((2.0, 1.0, -3.0))
    assert VelocityNed.from_enu((1.0, 2.0, 3.0)) == sp


def test_plane_targets() -> None:
    sp = setpoint_for(
        Firmware.ARDUPLANE,
        EAST,
        course_rate_radps=-0.2,
        fpa_rate_radps=0.05,
        accel_mps2=2.0,
        lead_s=2.0,
    )
    assert isinstance(sp, PlaneGuidedTargets)
    assert sp.course_deg == pytest.approx(90.0 + math.degrees(0.4))  # clockwise: right turn
    assert sp.airspeed_mps == pytest.approx(18.0)
    assert sp.lateral_accel_mps2 == pytest.approx(14.0 * 0.2)  # V * turn rate
    assert sp.alt_rel_home_m == pytest.approx(50.0 + 14.0 * math.sin(0.1) * 2.0)


def test_plane_targets_are_clipped_to_the_envelope() -> None:
    sp = setpoint_for(Firmware.ARDUPLANE, EAST, accel_mps2=-20.0, course_rate_radps=5.0)
    assert isinstance(sp, PlaneGuidedTargets)
    assert sp.airspeed_mps == 9.0
    assert sp.lateral_accel_mps2 == pytest.approx(9.80665)  # 45 deg bank
    straight = setpoint_for(Firmware.ARDUPLANE, EAST)
    assert isinstance(straight, PlaneGuidedTargets)
    assert straight.lateral_accel_mps2 == 1.0  # floor, so the course can still be held


def test_plane_attitude_form_rolls_into_the_turn() -> None:
    sp = setpoint_for(Firmware.ARDUPLANE, EAST, course_rate_radps=0.1, plane_form="attitude")
    assert isinstance(sp, AttitudeTarget)
    assert sp.roll_rad == pytest.approx(-math.atan(14.0 * 0.1 / 9.80665))  # left
    w, x, y, z = sp.quaternion()
    assert w * w + x * x + y * y + z * z == pytest.approx(1.0)


def test_kestrel_triple_maps_like_the_rates() -> None:
    k = setpoint_from_kestrel(
        Firmware.ARDUPLANE,
        EAST,
        heading_rate_cmd_radps=0.2,
        pitch_cmd_rad=0.0,
        speed_cmd_mps=16.0,
        lead_s=1.0,
    )
    r = setpoint_for(Firmware.ARDUPLANE, EAST, course_rate_radps=-0.2, accel_mps2=2.0)
    assert k == r


def test_unknown_firmware_and_non_finite_decisions_raise() -> None:
    with pytest.raises(ValueError, match="firmware"):
        setpoint_for(Firmware.UNKNOWN, EAST)
    with pytest.raises(ValueError, match="finite"):
        setpoint_for(Firmware.ARDUCOPTER, EAST, course_rate_radps=math.nan)


@pytest.mark.parametrize(
    "sp",
    [
        VelocityNed((math.nan, 0.0, 0.0)),
        VelocityNed((500.0, 0.0, 0.0)),
        PlaneGuidedTargets(course_deg=math.inf),
        AttitudeTarget(0.0, 0.0, thrust=2.0),
    ],
)
def test_unusable_setpoints_are_named(sp: Setpoint) -> None:
    assert validate_setpoint(sp) is not None


finite = st.floats(-10.0, 10.0, allow_nan=False)


@given(
    course=st.floats(-math.pi, math.pi),
    fpa=st.floats(-0.5, 0.5),
    speed=st.floats(0.0, 30.0),
    rate=finite,
    gamma_rate=finite,
    accel=finite,
)
@settings(max_examples=200, deadline=None)
def test_setpoints_are_finite_and_usable(
    course: float, fpa: float, speed: float, rate: float, gamma_rate: float, accel: float
) -> None:
    own = OwnState(course, fpa, speed, 30.0)
    for fw in (Firmware.ARDUCOPTER, Firmware.PX4, Firmware.ARDUPLANE):
        sp = setpoint_for(
            fw, own, course_rate_radps=rate, fpa_rate_radps=gamma_rate, accel_mps2=accel, lead_s=0.5
        )
        if isinstance(sp, VelocityNed) and math.hypot(*sp.vel_ned_mps) > 100:
            continue
        assert validate_setpoint(sp) is None
        if isinstance(sp, PlaneGuidedTargets):
            assert sp.course_deg is not None
            assert 0.0 <= sp.course_deg < 360.0


@given(
    course=st.floats(-math.pi, math.pi), rot=st.floats(-math.pi, math.pi), rate=st.floats(-0.5, 0.5)
)
@settings(max_examples=100, deadline=None)
def test_multirotor_setpoint_rotates_with_the_scene(course: float, rot: float, rate: float) -> None:
    a = setpoint_for(Firmware.ARDUCOPTER, OwnState(course, 0.0, 10.0), course_rate_radps=rate)
    b = setpoint_for(Firmware.ARDUCOPTER, OwnState(course + rot, 0.0, 10.0), course_rate_radps=rate)
    assert isinstance(a, VelocityNed)
    assert isinstance(b, VelocityNed)
    angle_a = math.atan2(a.vel_ned_mps[0], a.vel_ned_mps[1])
    angle_b = math.atan2(b.vel_ned_mps[0], b.vel_ned_mps[1])
    assert math.remainder(angle_b - angle_a - rot, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_own_state_from_telemetry_velocity() -> None:
    own = OwnState.from_velocity((0.0, 10.0, -1.0), alt_rel_home_m=30.0)
    assert own.course_rad == pytest.approx(0.0)
    assert own.fpa_rad == pytest.approx(math.atan2(1.0, 10.0))
    assert own.speed_mps == pytest.approx(math.sqrt(101.0))
    assert own.alt_rel_home_m == 30.0
