"""Protocol conformance of the simulated vehicle against shared MAVLINK.md (virtual time)."""

from __future__ import annotations

import itertools

import pytest
from vehicle_helpers import HOME, PERSONALITY, M, ack_of, make, set_mode, velocity

from sim.vehicle import ARDUCOPTER, ARDUPLANE, PX4_MULTICOPTER, AutopilotTimings
from sim.vehicle.personality import px4_custom_mode


# ----------------------------------------------------------------------------- HEARTBEAT
@pytest.mark.parametrize(
    ("name", "mav_type", "autopilot"), [("copter", 2, 3), ("plane", 1, 3), ("px4", 2, 12)]
)
def test_heartbeat_carries_type_autopilot_and_custom_mode(
    name: str, mav_type: int, autopilot: int
) -> None:
    c = make(PERSONALITY[name], system_id=42)
    _, hb = c.wait_for("HEARTBEAT", timeout_s=1.5)
    assert hb.get_srcSystem() == 42  # MAV_SYSID is configurable
    assert (hb.type, hb.autopilot) == (mav_type, autopilot)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED  # started in the air, armed
    assert hb.custom_mode == c.core.custom_mode


def test_heartbeats_at_one_hertz() -> None:
    c = make(ARDUCOPTER)
    got = [t for t, m in c.run(5.05) if m.get_type() == "HEARTBEAT"]
    assert len(got) == 6  # t = 0 .. 5
    assert all(abs((b - a) - 1.0) < 0.01 for a, b in itertools.pairwise(got))


# ----------------------------------------------------------------------------- streams
@pytest.mark.parametrize("name", ["copter", "plane"])
def test_nothing_streams_unless_requested(name: str) -> None:
    c = make(PERSONALITY[name])
    kinds = {m.get_type() for _, m in c.run(3.0)}
    assert kinds == {"HEARTBEAT"}


def test_set_message_interval_is_acked_at_once_and_starts_the_stream() -> None:
    c = make(ARDUCOPTER)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000)
    delay, ack = ack_of(c, M.MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert delay <= 0.033
    assert (ack.target_system, ack.target_component) == (245, 191)
    gpi = [m for _, m in c.run(2.0) if m.get_type() == "GLOBAL_POSITION_INT"]
    assert 19 <= len(gpi) <= 21  # 10 Hz


def test_mission_current_must_be_requested_too() -> None:
    c = make(ARDUCOPTER)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000)
    assert "MISSION_CURRENT" not in {m.get_type() for _, m in c.run(2.0)}
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 42, 500_000)
    assert "MISSION_CURRENT" in {m.get_type() for _, m in c.run(1.0)}


def test_copter_delivers_position_attitude_hud_together_at_200_hz() -> None:
    c = make(ARDUCOPTER)
    for msg_id in (33, 30, 74):
        c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 5_000)
    c.run(0.1)
    got = [m.get_type() for _, m in c.run(1.0)]
    for kind in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD"):
        assert 195 <= got.count(kind) <= 205


def test_plane_caps_telemetry_at_25_hz_but_acks_the_request() -> None:
    c = make(ARDUPLANE)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 5_000)  # 200 Hz asked
    _, ack = ack_of(c, M.MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    n = sum(m.get_type() == "GLOBAL_POSITION_INT" for _, m in c.run(2.0))
    assert 49 <= n <= 51  # 25 Hz delivered


def test_interval_minus_one_stops_a_stream() -> None:
    c = make(ARDUCOPTER)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000)
    c.run(0.5)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, -1)
    c.run(0.1)
    assert not [m for _, m in c.run(1.0) if m.get_type() == "GLOBAL_POSITION_INT"]


def test_request_message_sends_one_home_position_and_autopilot_version() -> None:
    c = make(ARDUCOPTER)
    c.command_long(M.MAV_CMD_REQUEST_MESSAGE, 242)
    c.command_long(M.MAV_CMD_REQUEST_MESSAGE, 148)
    got = [m for _, m in c.run(1.0)]
    homes = [m for m in got if m.get_type() == "HOME_POSITION"]
    assert len(homes) == 1
    assert homes[0].latitude == round(HOME.lat_deg * 1e7)
    assert homes[0].altitude == round(HOME.alt_msl_m * 1000)
    (ver,) = [m for m in got if m.get_type() == "AUTOPILOT_VERSION"]
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_global_position_int_units_and_frames() -> None:
    c = make(ARDUCOPTER, course_deg=90.0)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000)
    _, m = c.wait_for("GLOBAL_POSITION_INT")
    tr = c.core.truth()
    assert m.lat == pytest.approx(tr.lat_deg * 1e7, abs=1)
    assert m.alt == pytest.approx((HOME.alt_msl_m + 50.0) * 1000, abs=20)  # mm MSL
    assert m.relative_alt == pytest.approx(50_000, abs=20)  # mm above home
    assert (m.vx, m.vy, m.vz) == pytest.approx((0, 1400, 0), abs=2)  # cm/s NED, flying east
    assert m.hdg == pytest.approx(9000, abs=5)
    assert m.time_boot_ms == tr.boot_ms


# ----------------------------------------------------------------------------- modes
@pytest.mark.parametrize(
    ("name", "mode", "number"),
    [
        ("copter", "AUTO", 3),
        ("copter", "GUIDED", 4),
        ("copter", "LOITER", 5),
        ("copter", "RTL", 6),
        ("copter", "LAND", 9),
        ("copter", "BRAKE", 17),
        ("plane", "FBWA", 5),
        ("plane", "AUTO", 10),
        ("plane", "RTL", 11),
        ("plane", "LOITER", 12),
        ("plane", "TAKEOFF", 13),
        ("plane", "GUIDED", 15),
    ],
)
def test_mode_numbers(name: str, mode: str, number: int) -> None:
    c = make(PERSONALITY[name])
    if mode == "AUTO":
        set_mode(c, 4 if name == "copter" else 15)
    ack = set_mode(c, number)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert c.core.mode_name == mode
    c.run(0.01)
    hb = [m for _, m in c.received if m.get_type() == "HEARTBEAT"][-1]
    assert hb.custom_mode == number


def test_mode_change_ack_and_heartbeat_within_5_to_33_ms() -> None:
    c = make(ARDUCOPTER)
    c.run(0.3)
    t0 = c.now_s
    c.command_long(M.MAV_CMD_DO_SET_MODE, 1, 4)
    got = c.run(0.05)
    (t_ack,) = [t for t, m in got if m.get_type() == "COMMAND_ACK"]
    t_hb = [t for t, m in got if m.get_type() == "HEARTBEAT" and m.custom_mode == 4]
    assert 0.005 <= t_ack - t0 <= 0.033
    assert t_hb
    assert 0.005 <= t_hb[0] - t0 <= 0.033


def test_set_mode_message_also_changes_mode() -> None:
    c = make(ARDUCOPTER)
    c.send(c.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6))
    _, ack = ack_of(c, M.MAVLINK_MSG_ID_SET_MODE)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert c.core.mode_name == "RTL"


@pytest.mark.parametrize(
    ("p1", "p2", "result"), [(1, 99, M.MAV_RESULT_FAILED), (0, 4, M.MAV_RESULT_DENIED)]
)
def test_bad_mode_requests_are_refused(p1: int, p2: int, result: int) -> None:
    c = make(ARDUCOPTER)
    c.command_long(M.MAV_CMD_DO_SET_MODE, p1, p2)
    assert ack_of(c, M.MAV_CMD_DO_SET_MODE)[1].result == result
    assert c.core.mode_name == "AUTO"


def test_auto_without_a_mission_fails() -> None:
    c = make(ARDUCOPTER, route=False)
    assert set_mode(c, 3).result == M.MAV_RESULT_FAILED


def test_px4_custom_mode_encoding_and_offboard_needs_setpoints() -> None:
    c = make(PX4_MULTICOPTER)
    _, hb = c.wait_for("HEARTBEAT", timeout_s=1.5)
    assert hb.custom_mode == px4_custom_mode(4, 4) == (4 << 16) | (4 << 24)  # AUTO.MISSION
    assert c.core.mode_name == "AUTO.MISSION"
    ack = set_mode(c, 6)  # OFFBOARD, no setpoint yet
    assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
    for _ in range(5):
        c.send(
            c.mav.set_position_target_local_ned_encode(
                0, *c.target, 1, 0x0DC7, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        c.run(0.1)
    assert set_mode(c, 6).result == M.MAV_RESULT_ACCEPTED
    assert c.core.mode_name == "OFFBOARD"
    assert set_mode(c, 4, 3).result == M.MAV_RESULT_ACCEPTED
    assert c.core.mode_name == "AUTO.LOITER"


def test_px4_offboard_loss_fails_safe_to_hold() -> None:
    c = make(PX4_MULTICOPTER)
    for _ in range(3):
        c.send(
            c.mav.set_position_target_local_ned_encode(
                0, *c.target, 1, 0x0DC7, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        c.run(0.1)
    set_mode(c, 6)
    c.run(1.2)  # COM_OF_LOSS_T 1 s without setpoints
    assert c.core.mode_name == "AUTO.LOITER"
    assert c.core.mode_changes[-1][2] == "autopilot"


# ----------------------------------------------------------------------------- arming
def test_arming_fails_until_prearm_checks_pass_then_is_accepted() -> None:
    c = make(
        ARDUCOPTER,
        route=False,
        timings=AutopilotTimings(arm_ready_s=2.0),
    )
    c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack_of(c, M.MAV_CMD_COMPONENT_ARM_DISARM)[1].result == M.MAV_RESULT_FAILED
    assert not c.core.armed
    c.run(2.0)
    c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack_of(c, M.MAV_CMD_COMPONENT_ARM_DISARM)[1].result == M.MAV_RESULT_ACCEPTED
    assert c.core.armed


# ----------------------------------------------------------------------------- commands
def test_unknown_command_is_unsupported_and_other_systems_are_ignored() -> None:
    c = make(ARDUCOPTER, system_id=3)
    c.command_long(31999)
    assert ack_of(c, 31999)[1].result == M.MAV_RESULT_UNSUPPORTED
    c.send(c.mav.command_long_encode(9, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0))
    assert not [m for _, m in c.run(0.2) if m.get_type() == "COMMAND_ACK"]
    assert c.core.mode_name == "AUTO"


def test_garbage_bytes_do_not_stop_the_vehicle() -> None:
    c = make(ARDUCOPTER)
    c.core.receive_data(b"\xfd\x09garbage" * 20, c.now_s)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000)
    assert ack_of(c, M.MAV_CMD_SET_MESSAGE_INTERVAL)[1].result == M.MAV_RESULT_ACCEPTED


@pytest.mark.parametrize("frame", [1, 9])
def test_local_ned_frames_1_and_9_command_velocity_like_global(frame: int) -> None:
    c = make(ARDUCOPTER, course_deg=0.0)  # flying north, so body x = north
    set_mode(c, 4)
    for _ in range(30):
        c.send(
            c.mav.set_position_target_local_ned_encode(
                0, *c.target, frame, 0x0DC7, 0, 0, 0, 0.0, 3.0, 0, 0, 0, 0, 0, 0
            )
        )
        c.run(0.1)
    vn, ve, _ = c.core.truth().vel_ned_mps
    if frame == 1:
        assert (vn, ve) == pytest.approx((0.0, 3.0), abs=0.05)
    else:  # BODY_OFFSET_NED: y is to the right of the nose
        assert abs(vn) + abs(ve) == pytest.approx(3.0, abs=0.1)


def test_velocity_setpoints_are_ignored_outside_guided() -> None:
    c = make(ARDUCOPTER, course_deg=90.0)
    for _ in range(10):
        velocity(c, 5.0, 0.0, 0.0)
        c.run(0.1)
    assert c.core.truth().vel_ned_mps[1] == pytest.approx(14.0, abs=0.01)
    assert c.core.counters["setpoint_outside_guided"] == 10


def test_copter_position_target_0x0df8_and_reposition() -> None:
    c = make(ARDUCOPTER, step_s=0.01)
    set_mode(c, 4)
    lat, lon = round(35.001 * 1e7), round(-117.0 * 1e7)
    c.send(
        c.mav.set_position_target_global_int_encode(
            0, *c.target, 6, 0x0DF8, lat, lon, 50.0, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    c.run(100.0)
    assert c.core.truth().lat_deg == pytest.approx(35.001, abs=2e-6)
    c.command_long(M.MAV_CMD_DO_REPOSITION, -1, 1)
    assert ack_of(c, M.MAV_CMD_DO_REPOSITION)[1].result == M.MAV_RESULT_COMMAND_INT_ONLY
    set_mode(c, 3)
    c.command_int(
        M.MAV_CMD_DO_REPOSITION, frame=6, params=(-1, 1), x=round(35.002 * 1e7), y=lon, z=50.0
    )
    assert ack_of(c, M.MAV_CMD_DO_REPOSITION)[1].result == M.MAV_RESULT_ACCEPTED
    assert c.core.mode_name == "GUIDED"  # p2 = MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    c.run(20.0)
    assert c.core.truth().lat_deg == pytest.approx(35.002, abs=2e-6)


def test_copter_takeoff_needs_guided_and_armed() -> None:
    c = make(ARDUCOPTER, route=False)
    c.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20)
    assert ack_of(c, M.MAV_CMD_NAV_TAKEOFF)[1].result == M.MAV_RESULT_FAILED
    set_mode(c, 4)
    c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack_of(c, M.MAV_CMD_COMPONENT_ARM_DISARM)
    c.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20)
    assert ack_of(c, M.MAV_CMD_NAV_TAKEOFF)[1].result == M.MAV_RESULT_ACCEPTED


# ----------------------------------------------------------------------------- plane GUIDED
def test_plane_global_target_changes_altitude_only() -> None:
    c = make(ARDUPLANE, course_deg=0.0)
    set_mode(c, 15)
    far_lat = round(35.2 * 1e7)
    for _ in range(200):
        c.send(
            c.mav.set_position_target_global_int_encode(
                0, *c.target, 6, 0x0DF8, far_lat, round(-116.8 * 1e7), 80.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        c.run(0.1)
    tr = c.core.truth()
    assert tr.alt_msl_m - HOME.alt_msl_m == pytest.approx(80.0, abs=1.5)
    # lat/lon ignored: still orbiting where GUIDED began, not heading to 35.2 N.
    assert tr.lat_deg < 35.0 + 0.003


@pytest.mark.parametrize("command", [43000, 43001, 43002])
def test_plane_guided_commands_fail_outside_guided_and_need_command_int(command: int) -> None:
    c = make(ARDUPLANE)
    c.command_int(command, frame=3, params=(0, 20.0), z=80.0)
    assert ack_of(c, command)[1].result == M.MAV_RESULT_FAILED
    set_mode(c, 15)
    c.command_long(command, 0, 20.0)
    assert ack_of(c, command)[1].result == M.MAV_RESULT_COMMAND_INT_ONLY


@pytest.mark.parametrize(
    ("p1", "p2", "result"),
    [
        (0, 18.0, M.MAV_RESULT_ACCEPTED),
        (1, 18.0, M.MAV_RESULT_DENIED),
        (2, 18.0, M.MAV_RESULT_DENIED),
        (0, 45.0, M.MAV_RESULT_DENIED),
    ],
)
def test_plane_change_speed_airspeed_only(p1: int, p2: float, result: int) -> None:
    c = make(ARDUPLANE)
    set_mode(c, 15)
    c.command_int(43000, params=(p1, p2))
    assert ack_of(c, 43000)[1].result == result


@pytest.mark.parametrize(
    ("p1", "p2", "result"),
    [
        (0, 90.0, M.MAV_RESULT_ACCEPTED),
        (1, 90.0, M.MAV_RESULT_ACCEPTED),
        (4, 90.0, M.MAV_RESULT_ACCEPTED),
        (2, 90.0, M.MAV_RESULT_DENIED),
        (0, 360.0, M.MAV_RESULT_DENIED),
        (0, -5.0, M.MAV_RESULT_DENIED),
    ],
)
def test_plane_change_heading_parameters(p1: int, p2: float, result: int) -> None:
    c = make(ARDUPLANE)
    set_mode(c, 15)
    c.command_int(43002, params=(p1, p2, 3.0))
    assert ack_of(c, 43002)[1].result == result


@pytest.mark.parametrize(
    ("frame", "z", "result"),
    [
        (3, 80.0, M.MAV_RESULT_ACCEPTED),
        (0, 680.0, M.MAV_RESULT_ACCEPTED),
        (3, 0.0, M.MAV_RESULT_DENIED),
        (3, -1.0, M.MAV_RESULT_DENIED),
        (1, 80.0, M.MAV_RESULT_DENIED),
    ],
)
def test_plane_change_altitude_parameters(frame: int, z: float, result: int) -> None:
    c = make(ARDUPLANE)
    set_mode(c, 15)
    c.command_int(43001, frame=frame, z=z)
    assert ack_of(c, 43001)[1].result == result


def test_plane_change_altitude_owns_the_target_until_next_mode_change() -> None:
    c = make(ARDUPLANE)
    set_mode(c, 15)
    c.command_int(43001, frame=3, z=70.0)
    ack_of(c, 43001)
    for _ in range(150):  # later altitude targets of another kind are ignored
        c.send(
            c.mav.set_position_target_global_int_encode(
                0, *c.target, 6, 0x0DF8, 0, 0, 120.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        c.run(0.1)
    alt = c.core.truth().alt_msl_m - HOME.alt_msl_m
    assert alt == pytest.approx(70.0, abs=1.5)
    assert c.core.counters["altitude_target_ignored"] == 150
    c.command_int(43001, frame=3, z=60.0)  # a later CHANGE_ALTITUDE replaces it
    c.run(15.0)
    assert c.core.truth().alt_msl_m - HOME.alt_msl_m == pytest.approx(60.0, abs=1.5)
    set_mode(c, 12)
    set_mode(c, 15)  # a mode change releases it
    for _ in range(150):
        c.send(
            c.mav.set_position_target_global_int_encode(
                0, *c.target, 6, 0x0DF8, 0, 0, 90.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        c.run(0.1)
    assert c.core.truth().alt_msl_m - HOME.alt_msl_m == pytest.approx(90.0, abs=1.5)


# ----------------------------------------------------------------------------- ADS-B
def test_configured_traffic_is_forwarded_as_adsb_vehicle() -> None:
    from sim.vehicle import GeoPoint, TrafficTarget

    tr = TrafficTarget(0xABC123, "N123", GeoPoint(35.01, -117.0, 700.0), 180.0, 40.0)
    c = make(ARDUCOPTER, traffic=(tr,))
    got = [m for _, m in c.run(2.5) if m.get_type() == "ADSB_VEHICLE"]
    assert len(got) == 3  # 1 Hz, unasked
    m = got[-1]
    assert m.ICAO_address == 0xABC123
    assert m.callsign.rstrip("\x00") == "N123"
    assert m.altitude == pytest.approx(700_000, abs=5)  # mm
    assert m.heading == 18000  # cdeg
    assert m.hor_velocity == 4000  # cm/s
    assert m.lat < round(35.01 * 1e7)  # flying south
    assert m.flags & M.ADSB_FLAGS_VALID_COORDS
