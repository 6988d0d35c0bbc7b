"""Timing facts of shared MAVLINK.md as configured responses of the realistic plant (virtual time).

Each response is measured exactly as the fact states it, on ``realistic().calm()`` (the realistic
responses without wind, noise or link impairments); tolerances are the ±20-40 ms of the SITL
measurements plus the plant's own discretisation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Unpack

import pytest
from testkit.typed import VehicleConfigExtras
from vehicle_helpers import (
    HOME,
    M,
    ack_of,
    angle_diff_deg,
    calm,
    heading_deg,
    make,
    set_mode,
    velocity,
)

from sim.vehicle import ARDUCOPTER, ARDUPLANE
from sim.vehicle.virtual import VirtualClient


def _first_time(
    c: VirtualClient, cond: Callable[[], bool], *, within_s: float, dt: float = 0.01
) -> float | None:
    t0 = c.now_s
    while c.now_s - t0 < within_s:
        c.run(dt)
        if cond():
            return c.now_s - t0
    return None


def test_copter_takeoff_reaches_95_percent_of_20_m_in_about_13_s() -> None:
    c = make(ARDUCOPTER, preset=calm(), route=False, step_s=0.01)
    set_mode(c, 4)
    c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack_of(c, M.MAV_CMD_COMPONENT_ARM_DISARM)
    c.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20.0)
    t = _first_time(c, lambda: -c.core.truth().pos_ned_m[2] >= 19.0, within_s=30.0, dt=0.05)
    assert t is not None
    assert 11.5 <= t <= 14.5


def _hover(c: VirtualClient) -> None:
    set_mode(c, 4)
    for _ in range(80):  # stop and settle
        velocity(c, 0.0, 0.0, 0.0)
        c.run(0.1)


def test_copter_velocity_response_from_hover() -> None:
    c = make(ARDUCOPTER, preset=calm(), step_s=0.005)
    _hover(c)
    t0 = c.now_s
    t_05 = t_90 = None
    while c.now_s - t0 < 4.0:
        velocity(c, 5.0, 0.0, 0.0)  # 10 Hz
        for _ in range(10):
            c.run(0.01)
            vn = c.core.truth().vel_ned_mps[0]
            if t_05 is None and vn >= 0.5:
                t_05 = c.now_s - t0
            if t_90 is None and vn >= 4.5:
                t_90 = c.now_s - t0
    assert t_05 is not None
    assert t_05 == pytest.approx(0.55, abs=0.1)
    assert t_90 is not None
    assert t_90 == pytest.approx(2.3, abs=0.2)


@pytest.mark.parametrize(("speed", "expect_s"), [(2.0, 4.5)])
def test_copter_stops_by_itself_after_guid_timeout(speed: float, expect_s: float) -> None:
    c = make(ARDUCOPTER, preset=calm(), step_s=0.005)
    _hover(c)
    for _ in range(40):
        velocity(c, speed, 0.0, 0.0)
        c.run(0.1)
    t_last = c.now_s - 0.1
    assert c.core.truth().vel_ned_mps[0] == pytest.approx(speed, abs=0.05)
    c.run(2.8 - 0.1)
    assert c.core.truth().vel_ned_mps[0] > 0.9 * speed  # still flying the last setpoint
    t = _first_time(c, lambda: math.hypot(*c.core.truth().vel_ned_mps[:2]) < 0.3, within_s=5.0)
    assert t is not None
    assert (c.now_s - t_last) == pytest.approx(expect_s, abs=0.5)
    assert c.core.mode_name == "GUIDED"  # GUID_TIMEOUT stops the copter, it keeps the mode


def test_mode_switch_back_to_auto_resumes_the_mission_within_0_3_to_0_6_s() -> None:
    c = make(ARDUCOPTER, preset=calm(), course_deg=90.0, step_s=0.005)
    set_mode(c, 4)
    for _ in range(60):  # fly north, away from the leg (which runs east)
        velocity(c, 5.0, 0.0, 0.0)
        c.run(0.1)
    t0 = c.now_s
    set_mode(c, 3)
    # Resumed = the velocity turns toward the current waypoint (east) by 0.5 m/s.
    ve0 = c.core.truth().vel_ned_mps[1]
    t = _first_time(c, lambda: c.core.truth().vel_ned_mps[1] - ve0 >= 0.5, within_s=2.0, dt=0.005)
    assert t is not None
    assert 0.3 <= c.now_s - t0 <= 0.6


def _plane_guided(**kw: Unpack[VehicleConfigExtras]) -> VirtualClient:
    c = make(ARDUPLANE, preset=calm(), course_deg=0.0, speed_mps=15.0, step_s=0.005, **kw)
    c.run(2.0)  # straight and level on the leg
    c.command_long(M.MAV_CMD_DO_SET_MODE, 1, 15)
    c.run(0.02)
    return c


def test_plane_change_heading_120_degrees() -> None:
    c = _plane_guided()
    h0 = heading_deg(c)
    c.command_int(43002, params=(1, (h0 + 120.0) % 360.0, 3.7))
    t10 = _first_time(c, lambda: abs(angle_diff_deg(heading_deg(c), h0)) >= 10.0, within_s=5.0)
    assert t10 is not None
    assert t10 == pytest.approx(1.5, abs=0.4)
    target = (h0 + 120.0) % 360.0
    t_in = _first_time(
        c, lambda: abs(angle_diff_deg(heading_deg(c), target)) <= 10.0, within_s=15.0
    )
    assert t_in is not None
    assert t10 + t_in == pytest.approx(9.0, abs=1.0)


def test_plane_change_speed_plus_1_mps_after_about_1_s() -> None:
    c = _plane_guided()
    v0 = c.core.truth().airspeed_mps
    c.command_int(43000, params=(0, v0 + 3.0))
    t = _first_time(c, lambda: c.core.truth().airspeed_mps >= v0 + 1.0, within_s=5.0)
    assert t is not None
    assert t == pytest.approx(1.0, abs=0.25)


def test_plane_change_altitude_p3_zero_climbs_small_p3_creeps() -> None:
    fast = _plane_guided()
    fast.command_int(43001, frame=3, params=(0, 0, 0.0), z=80.0)
    fast.run(10.0)
    slow = _plane_guided()
    slow.command_int(43001, frame=3, params=(0, 0, 0.5), z=80.0)
    slow.run(10.0)
    climb_fast = fast.core.truth().alt_msl_m - HOME.alt_msl_m - 50.0
    climb_slow = slow.core.truth().alt_msl_m - HOME.alt_msl_m - 50.0
    assert climb_fast >= 25.0
    assert climb_slow < 1.0  # "the plane barely climbs"


def test_plane_attitude_target_roll_and_timeout() -> None:
    c = _plane_guided()
    # GUIDED navigation to come back to: hold the present heading (wings level).
    c.command_int(43002, params=(1, round(heading_deg(c), 2) % 360.0, 5.0))
    half = math.radians(30.0) / 2
    q = [math.cos(half), math.sin(half), 0.0, 0.0]  # 30 deg right roll
    t0 = c.now_s
    t_roll = None
    while c.now_s - t0 < 3.0:
        c.send(c.mav.set_attitude_target_encode(0, *c.target, 0b00000111, q, 0, 0, 0, 0.5))
        for _ in range(10):
            c.run(0.01)
            if t_roll is None and math.degrees(c.core.truth().roll_rad) >= 10.0:
                t_roll = c.now_s - t0
    assert t_roll is not None
    assert t_roll == pytest.approx(0.3, abs=0.1)
    t_last = c.now_s - 0.1
    t = _first_time(c, lambda: math.degrees(c.core.truth().roll_rad) < 28.0, within_s=6.0)
    assert t is not None
    assert c.now_s - t_last == pytest.approx(3.3, abs=0.3)


def test_plane_reposition_switches_to_guided_and_turns_after_about_1_2_s() -> None:
    c = make(ARDUPLANE, preset=calm(), course_deg=0.0, speed_mps=15.0, step_s=0.005)
    c.run(2.0)
    h0 = heading_deg(c)
    c.command_int(
        M.MAV_CMD_DO_REPOSITION,
        frame=6,
        params=(-1, 1),
        x=round(35.0 * 1e7),
        y=round(-116.98 * 1e7),
        z=50.0,
    )
    # "Starts changing" measured like the CHANGE_HEADING fact: 10 degrees off the old heading.
    t = _first_time(c, lambda: abs(angle_diff_deg(heading_deg(c), h0)) >= 10.0, within_s=5.0)
    assert c.core.mode_name == "GUIDED"
    assert t is not None
    assert t == pytest.approx(1.2, abs=0.4)


def test_plane_takeoff_mode_then_arm_airborne_about_4_s_later() -> None:
    c = make(ARDUPLANE, preset=calm(), route=False, step_s=0.005)
    set_mode(c, 13)
    c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack_of(c, M.MAV_CMD_COMPONENT_ARM_DISARM)
    t = _first_time(c, lambda: -c.core.truth().pos_ned_m[2] > 0.5, within_s=10.0)
    assert t is not None
    assert t == pytest.approx(4.0, abs=1.0)
    c.run(30.0)
    assert -c.core.truth().pos_ned_m[2] == pytest.approx(c.core.config.takeoff_alt_m, abs=3.0)
