"""The link's session against the simulated vehicle, in virtual time (conformance tests)."""

from __future__ import annotations

import math

import pytest
from autopilot_helpers import HOME, calm, harness
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from testkit.typed import MavMessage

from sim.vehicle.harness import SessionHarness
from swarm_ca.io.autopilot import (
    AvoidanceChanged,
    AvoidanceState,
    CommandRejected,
    Firmware,
    LinkStatus,
    ModeChanged,
    ModeSource,
    PlaneGuidedTargets,
    SessionConfig,
    Setpoint,
    VehicleSession,
    VelocityNed,
)

S = AvoidanceState
M = mavlink


def setpoint_writes(h: SessionHarness, since_s: float = 0.0) -> list[tuple[float, MavMessage]]:
    return [(t, m) for t, m, seq in h.written if seq is not None and t >= since_s]


def fly(h: SessionHarness, sp: Setpoint, duration_s: float, period_s: float = 0.1) -> None:
    end = h.now_s + duration_s
    while h.now_s < end - 1e-9:
        h.session.offer(sp, h.now_s)
        h.run(period_s)


def _state(session: VehicleSession) -> AvoidanceState:
    """``session.state``, read afresh: mypy keeps it narrowed across the calls that change it."""
    return session.state


@pytest.mark.parametrize(
    ("name", "firmware", "mission", "guided"),
    [
        ("copter", Firmware.ARDUCOPTER, "AUTO", "GUIDED"),
        ("plane", Firmware.ARDUPLANE, "AUTO", "GUIDED"),
        ("px4", Firmware.PX4, "AUTO.MISSION", "OFFBOARD"),
    ],
)
def test_telemetry_and_firmware_from_the_stream(
    name: str, firmware: Firmware, mission: str, guided: str
) -> None:
    h = harness(name, system_id=9)
    tel = h.session.telemetry
    assert tel is not None
    assert (tel.firmware, tel.mode, tel.armed, tel.system_id) == (firmware, mission, True, 9)
    truth = h.core.truth()
    # One 10 Hz sample old at most: 1.4 m at 14 m/s.
    assert (tel.lat_deg, tel.lon_deg) == pytest.approx((truth.lat_deg, truth.lon_deg), abs=2e-5)
    assert tel.alt_rel_home_m == pytest.approx(50.0, abs=0.05)
    assert tel.home_alt_msl_m == pytest.approx(HOME.alt_msl_m, abs=0.01)
    assert tel.vel_ned_mps == pytest.approx((0.0, 14.0, 0.0), abs=0.02)
    assert tel.course_rad == pytest.approx(0.0, abs=1e-3)  # ENU: east
    assert tel.yaw_rad == pytest.approx(math.pi / 2, abs=1e-3)
    assert tel.position_monotonic_s <= h.now_s
    assert h.session.modes is not None
    assert h.session.modes.guided == guided


def test_streams_are_requested_with_set_message_interval_after_the_first_heartbeat() -> None:
    h = harness("copter", warmup_s=0.2)
    asked = {
        (round(m.param1), m.param2)
        for _, m, _ in h.written
        if m.get_type() == "COMMAND_LONG" and m.command == 511
    }
    assert {(33, 100_000.0), (30, 100_000.0), (74, 100_000.0), (42, 1_000_000.0)} <= asked
    assert h.core.stream_interval_s(33) == pytest.approx(0.1)


@pytest.mark.parametrize("name", ["copter", "px4"])
def test_enter_stream_and_hand_back(name: str) -> None:
    h = harness(name, preset=calm())
    sp = VelocityNed((5.0, 0.0, 0.0))
    h.session.offer(sp, h.now_s)
    t0 = h.now_s
    assert h.session.enter(h.now_s) is None
    took = h.run_until(lambda: h.session.state is S.ACTIVE, timeout_s=2.0)
    assert took <= (0.04 if name == "copter" else 0.5)  # PX4: setpoints flow first
    fly(h, sp, 6.0)
    assert h.core.truth().vel_ned_mps[0] == pytest.approx(5.0, abs=0.2)
    rate = len(setpoint_writes(h, t0 + 1.0)) / (h.now_s - t0 - 1.0)
    assert rate == pytest.approx(10.0, abs=0.6)  # fixed 10 Hz, one write per decision
    assert h.session.end(h.now_s) is None
    assert h.run_until(lambda: h.session.state is S.IDLE, timeout_s=1.0) <= 0.05
    assert h.core.mode_name == ("AUTO" if name == "copter" else "AUTO.MISSION")
    t_end = h.now_s
    h.session.offer(sp, h.now_s)  # ignored: not avoiding
    h.run(6.0)
    assert not setpoint_writes(h, t_end)
    # The mission resumes: flying east again towards the waypoint.
    assert h.core.truth().vel_ned_mps[1] > 10.0


def test_plane_targets_are_guided_commands_only_once_guided_and_only_on_change() -> None:
    h = harness("plane", preset=calm())
    sp = PlaneGuidedTargets(
        course_deg=0.0, airspeed_mps=16.0, alt_rel_home_m=60.0, lateral_accel_mps2=4.0
    )
    h.session.offer(sp, h.now_s)
    h.session.enter(h.now_s)
    t0 = h.now_s
    h.run_until(lambda: h.session.state is S.ACTIVE, timeout_s=1.0)
    first = min(t for t, _ in setpoint_writes(h))
    assert first >= t0 + 0.005  # nothing before GUIDED (ArduPlane would answer FAILED)
    fly(h, sp, 20.0)
    writes = setpoint_writes(h)
    kinds = {(m.get_type(), m.command, m.frame) for _, m in writes}
    assert kinds == {
        ("COMMAND_INT", 43002, 0),
        ("COMMAND_INT", 43000, 0),
        ("COMMAND_INT", 43001, 3),
    }
    heading = [m for _, m in writes if m.command == 43002]
    assert all(m.param1 == 0 and m.param2 == 0.0 and m.param3 == 4.0 for m in heading)
    alt = [m for _, m in writes if m.command == 43001]
    assert all(m.param3 == 0.0 and m.z == 60.0 for m in alt)  # p3 = 0, frame 3
    assert 19 <= len(heading) <= 23  # unchanged target: keep-alive at 1 Hz, not 10 Hz
    tr = h.core.truth()
    assert abs(math.remainder(math.degrees(tr.yaw_rad), 360.0)) < 3.0
    assert tr.airspeed_mps == pytest.approx(16.0, abs=0.2)
    assert tr.alt_msl_m - HOME.alt_msl_m == pytest.approx(60.0, abs=1.0)
    assert not [e for e in h.events if isinstance(e, CommandRejected)]


def test_plane_altitude_target_stays_ours_and_is_reset_by_the_mode_change() -> None:
    """MAVLINK.md: after CHANGE_ALTITUDE other altitude targets are ignored until a mode change.

    The link only ever uses CHANGE_ALTITUDE, so a stray SET_POSITION_TARGET_GLOBAL_INT from
    someone else cannot move our altitude, and the next encounter starts clean.
    """
    h = harness("plane", preset=calm())
    sp = PlaneGuidedTargets(course_deg=90.0, airspeed_mps=14.0, alt_rel_home_m=70.0)
    h.session.offer(sp, h.now_s)
    h.session.enter(h.now_s)
    fly(h, sp, 2.0)
    stray = M.MAVLink_set_position_target_global_int_message(
        0, 1, 1, 6, 0x0DF8, 0, 0, 150.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    for _ in range(100):
        h.core.receive_data(stray.pack(h.packer), h.now_s)
        h.session.offer(sp, h.now_s)
        h.run(0.1)
    assert h.core.truth().alt_msl_m - HOME.alt_msl_m == pytest.approx(70.0, abs=1.0)
    h.session.end(h.now_s)
    h.run(1.0)
    sp2 = PlaneGuidedTargets(course_deg=90.0, airspeed_mps=14.0, alt_rel_home_m=55.0)
    h.session.offer(sp2, h.now_s)
    assert h.session.enter(h.now_s) is None
    fly(h, sp2, 15.0)
    assert h.core.truth().alt_msl_m - HOME.alt_msl_m == pytest.approx(55.0, abs=1.0)


@pytest.mark.parametrize("name", ["copter", "plane", "px4"])
def test_external_mode_change_yields_and_the_link_does_not_retake(name: str) -> None:
    h = harness(name, preset=calm())
    sp = (
        PlaneGuidedTargets(course_deg=0.0, airspeed_mps=15.0)
        if name == "plane"
        else VelocityNed((3.0, 0.0, 0.0))
    )
    h.session.offer(sp, h.now_s)
    h.session.enter(h.now_s)
    fly(h, sp, 2.0)
    assert h.session.state is S.ACTIVE
    rtl = h.core.personality.rtl_mode
    h.core.pilot_set_mode(rtl)  # the test plays the pilot: RTL mid-avoidance
    t_switch = h.now_s
    h.run(0.1)
    assert _state(h.session) is S.YIELDED
    yielded = [e for e in h.events if isinstance(e, AvoidanceChanged) and e.state is S.YIELDED]
    assert yielded
    assert rtl in yielded[0].reason
    changed = [e for e in h.events if isinstance(e, ModeChanged) and e.mode == rtl]
    assert changed[0].by is ModeSource.OTHER
    n_cmds = len(
        [1 for _, m, _ in h.written if m.get_type() == "COMMAND_LONG" and m.command == 176]
    )
    fly(h, sp, 5.0)  # the caller goes on deciding ...
    assert not setpoint_writes(h, t_switch + 0.02)  # ... but nothing is commanded
    assert h.core.mode_name == rtl
    refused = h.session.enter(h.now_s)
    assert refused is not None
    assert refused.state is S.YIELDED
    assert n_cmds == len(
        [1 for _, m, _ in h.written if m.get_type() == "COMMAND_LONG" and m.command == 176]
    )  # no mode command either
    h.session.end_encounter(h.now_s)
    assert _state(h.session) is S.IDLE


def test_guid_timeout_when_the_caller_stops_deciding() -> None:
    h = harness("copter", preset=calm(), config=SessionConfig(hold_s=0.5))
    sp = VelocityNed((4.0, 0.0, 0.0))
    h.session.offer(sp, h.now_s)
    h.session.enter(h.now_s)
    fly(h, sp, 6.0)
    t_last_offer = h.now_s - 0.1
    h.run(8.0)  # the caller hangs
    writes = setpoint_writes(h)
    assert max(t for t, _ in writes) <= t_last_offer + 0.5 + 0.01  # hold_s, then silence
    tr = h.core.truth()
    assert math.hypot(*tr.vel_ned_mps[:2]) < 0.2  # GUID_TIMEOUT stopped the copter
    assert h.session.state is S.ACTIVE
    assert h.core.mode_name == "GUIDED"


def test_px4_offboard_loss_is_a_yield() -> None:
    h = harness("px4", preset=calm(), config=SessionConfig(hold_s=0.3))
    sp = VelocityNed((2.0, 0.0, 0.0))
    h.session.offer(sp, h.now_s)
    h.session.enter(h.now_s)
    fly(h, sp, 2.0)
    h.run(2.0)  # no decisions: setpoints stop after 0.3 s, PX4 fails safe after 1 s
    assert h.core.mode_name == "AUTO.LOITER"
    assert h.session.state is S.YIELDED


def test_entry_is_refused_outside_the_mission_mode_and_times_out_without_setpoints() -> None:
    h = harness("copter")
    h.core.pilot_set_mode("LOITER")
    h.run(1.1)
    out = h.session.enter(h.now_s)
    assert out is not None
    assert out.state is S.IDLE
    assert "LOITER" in out.reason
    p = harness("px4")
    assert p.session.enter(p.now_s) is None  # no setpoint offered: OFFBOARD never asked
    p.run(3.5)
    assert p.session.state is S.IDLE
    assert p.session.machine is not None
    assert "timed out" in p.session.machine.last_reason


def test_mode_command_is_retried_until_answered() -> None:
    h = harness("copter")
    h.core.config.preset.link.__class__  # noqa: B018 - the ideal link; lose the uplink instead
    lost: list[bytes] = []
    real = h.core.receive_data

    def drop_first(data: bytes, now_s: float) -> None:
        if (not lost and b"\xb0\x00" in data[:12]) or (data[7:10] == b"\x4c\x00\x00" and not lost):
            lost.append(data)
            return
        real(data, now_s)

    h.core.receive_data = drop_first  # type: ignore[method-assign]
    h.session.offer(VelocityNed((1.0, 0.0, 0.0)), h.now_s)
    h.session.enter(h.now_s)
    h.run_until(lambda: h.session.state is S.ACTIVE, timeout_s=2.0)
    tries = [m for _, m, _ in h.written if m.get_type() == "COMMAND_LONG" and m.command == 176]
    assert len(tries) == 2
    assert tries[1].confirmation == 1


def test_bad_telemetry_is_rejected_and_counted() -> None:
    h = harness("copter")
    before = h.session.telemetry
    bad = M.MAVLink_global_position_int_message(0, 95 * 10**7, 0, 0, 0, 0, 0, 0, 0)
    bad._header = M.MAVLink_header(33, srcSystem=1, srcComponent=1)
    h.session.handle(bad, h.now_s)
    assert h.session.rejected == {"position_out_of_range": 1}
    assert h.session.telemetry is before


def test_wrong_setpoint_kind_is_rejected() -> None:
    h = harness("copter")
    assert h.session.offer(PlaneGuidedTargets(course_deg=10.0), h.now_s) is None
    assert h.session.offer(VelocityNed((math.nan, 0.0, 0.0)), h.now_s) is None
    assert sum(h.session.rejected.values()) == 2


def test_link_loss_and_return_are_events() -> None:
    h = harness("copter")
    real = h.core.data_to_send
    h.core.data_to_send = lambda now_s: (real(now_s), [])[1]  # type: ignore[method-assign]
    h.run(3.5)
    h.core.data_to_send = real  # type: ignore[method-assign]
    h.run(1.5)
    status = [e.connected for e in h.events if isinstance(e, LinkStatus)]
    assert status == [True, False, True]


def test_boot_clock_maps_time_of_validity_through_latency_jitter() -> None:
    from dataclasses import replace

    from sim.vehicle import ideal
    from sim.vehicle.plant import LinkImpairments

    preset = replace(ideal(), link=LinkImpairments(downlink_latency_s=0.0, downlink_jitter_s=0.03))
    h = harness("copter", preset=preset, warmup_s=5.0, step_s=0.001)
    tel = h.session.telemetry
    assert tel is not None
    sample_s = tel.position_boot_ms * 1e-3  # the vehicle booted at t = 0
    # Messages leave in order, so each is late by the largest jitter of those before it; the
    # lower envelope still finds the offset to within a few milliseconds (not 30).
    assert h.now_s - sample_s > 0.0
    assert tel.position_monotonic_s == pytest.approx(sample_s, abs=0.01)


def test_adsb_traffic_heard_through_the_vehicle() -> None:
    from sim.vehicle import GeoPoint, TrafficTarget

    tr = TrafficTarget(0x00A1B2, "INTRUDR", GeoPoint(35.02, -117.0, 700.0), 270.0, 50.0)
    h = harness("copter", traffic=(tr,), warmup_s=1.5)
    rep = h.session.adsb[0x00A1B2]
    assert rep.callsign == "INTRUDR"
    assert rep.alt_m == pytest.approx(700.0, abs=0.01)
    assert (rep.heading_deg, rep.hor_speed_mps) == (270.0, 50.0)
    assert rep.lat_deg == pytest.approx(35.02, abs=1e-5)
    assert rep.vehicle_id == 1


def test_plane_attitude_targets_stream_at_the_fixed_rate() -> None:
    from swarm_ca.io.autopilot import AttitudeTarget

    h = harness("plane", preset=calm())
    sp = AttitudeTarget(roll_rad=math.radians(30.0), pitch_rad=0.0, thrust=0.3)
    h.session.offer(sp, h.now_s)
    h.session.enter(h.now_s)
    fly(h, sp, 2.0)
    writes = setpoint_writes(h)
    assert {m.get_type() for _, m in writes} == {"SET_ATTITUDE_TARGET"}
    assert all(m.type_mask == 0b00000111 for _, m in writes)
    assert len(writes) == pytest.approx(20, abs=2)  # 10 Hz: it times out on the autopilot
    assert math.degrees(h.core.truth().roll_rad) == pytest.approx(30.0, abs=1.0)
