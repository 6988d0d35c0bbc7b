"""Missions: upload/download protocol, AUTO flying them, the route pattern (virtual time)."""

from __future__ import annotations

import math

import pymap3d
import pytest
from testkit.typed import MavMessage
from vehicle_helpers import HOME, PERSONALITY, M, make, set_mode

from sim.vehicle import ARDUCOPTER, PX4_MULTICOPTER, GeoPoint, Route
from sim.vehicle.mission import MAV_CMD_DO_JUMP, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_WAYPOINT
from sim.vehicle.virtual import VirtualClient


def test_route_leg_is_centred_on_its_point_along_its_course() -> None:
    r = Route.leg(HOME, course_deg=30.0, length_m=1000.0, alt_rel_m=40.0)
    a = pymap3d.geodetic2ned(
        r.a.lat_deg, r.a.lon_deg, HOME.alt_msl_m, HOME.lat_deg, HOME.lon_deg, HOME.alt_msl_m
    )
    b = pymap3d.geodetic2ned(
        r.b.lat_deg, r.b.lon_deg, HOME.alt_msl_m, HOME.lat_deg, HOME.lon_deg, HOME.alt_msl_m
    )
    assert math.hypot(a[0], a[1]) == pytest.approx(500.0, abs=0.01)
    assert math.degrees(math.atan2(b[1] - a[1], b[0] - a[0])) == pytest.approx(30.0, abs=1e-4)
    assert (a[0] + b[0], a[1] + b[1]) == pytest.approx((0.0, 0.0), abs=0.01)


def test_route_mission_items() -> None:
    r = Route.leg(HOME, course_deg=0.0, length_m=1000.0, alt_rel_m=40.0)
    items = r.mission(home=HOME, with_home=True)
    assert [i.command for i in items] == [
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_NAV_TAKEOFF,
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_DO_JUMP,
    ]
    assert items[-1].param1 == 2
    assert items[-1].param2 == -1
    assert [i.seq for i in items] == list(range(5))
    px4 = r.mission(home=HOME, with_home=False)
    assert px4[-1].param1 == 1
    assert len(px4) == 4


@pytest.mark.parametrize("name", ["copter", "plane"])
def test_auto_flies_back_and_forth_and_mission_current_advances(name: str) -> None:
    c = make(PERSONALITY[name], course_deg=90.0, step_s=0.02)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 42, 1_000_000)
    seqs = []
    for _ in range(40):
        seqs += [m.seq for _, m in c.run(10.0) if m.get_type() == "MISSION_CURRENT"]
    changes = [s for k, s in enumerate(seqs) if k == 0 or s != seqs[k - 1]]
    assert changes[:3] == [3, 2, 3]  # B, A, B: the legs repeat (DO_JUMP)
    reached = [m.seq for _, m in c.received if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached[:2] == [3, 2]


def test_legs_meet_in_the_middle_at_the_same_time() -> None:
    cs = [
        make(ARDUCOPTER, course_deg=crs, system_id=k + 1, step_s=0.01)
        for k, crs in enumerate((0.0, 120.0, 240.0))
    ]
    t_mid = 1000.0 / 14.0
    for c in cs:
        c.run(t_mid)
    for c in cs:
        n, e, _ = c.core.truth().pos_ned_m
        assert math.hypot(n, e) < 1.0


def _upload(c: VirtualClient, items: list[tuple[int, float, float, float]]) -> MavMessage:
    c.send(c.mav.mission_count_encode(*c.target, len(items), 0))
    for _ in range(len(items)):
        _, req = c.wait_for("MISSION_REQUEST_INT", timeout_s=1.0)
        cmd, lat, lon, alt = items[req.seq]
        c.send(
            c.mav.mission_item_int_encode(
                *c.target,
                req.seq,
                6,
                cmd,
                0,
                1,
                0,
                0,
                0,
                0,
                round(lat * 1e7),
                round(lon * 1e7),
                alt,
                0,
            )
        )
    _, ack = c.wait_for("MISSION_ACK", timeout_s=1.0)
    return ack


def test_mission_upload_then_auto_flies_it_and_download_returns_it() -> None:
    c = make(ARDUCOPTER, route=False, step_s=0.01)
    wp = [
        (16, HOME.lat_deg, HOME.lon_deg, 0.0),
        (22, 0.0, 0.0, 20.0),
        (16, 35.001, -117.0, 20.0),
        (16, 35.001, -117.001, 20.0),
    ]
    ack = _upload(c, wp)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    c.send(c.mav.mission_request_list_encode(*c.target, 0))
    _, count = c.wait_for("MISSION_COUNT")
    assert count.count == 4
    c.send(c.mav.mission_request_int_encode(*c.target, 2, 0))
    _, item = c.wait_for("MISSION_ITEM_INT")
    assert (item.seq, item.x) == (2, round(35.001 * 1e7))
    set_mode(c, 4)
    c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    c.run(0.1)
    set_mode(c, 3)
    c.run(60.0)
    tr = c.core.truth()
    assert (tr.lat_deg, tr.lon_deg) == pytest.approx((35.001, -117.001), abs=2e-6)
    assert -tr.pos_ned_m[2] == pytest.approx(20.0, abs=0.5)


def test_upload_rerequests_a_missing_item_and_fence_is_unsupported() -> None:
    c = make(ARDUCOPTER, route=False)
    c.send(c.mav.mission_count_encode(*c.target, 2, 0))
    c.wait_for("MISSION_REQUEST_INT")
    _, again = c.wait_for("MISSION_REQUEST_INT", timeout_s=1.5)  # the item never came
    assert again.seq == 0
    c.send(c.mav.mission_count_encode(*c.target, 3, 1))
    _, ack = c.wait_for("MISSION_ACK")
    assert ack.type == M.MAV_MISSION_UNSUPPORTED


def test_mission_start_resumes_and_px4_mission_has_no_home_item() -> None:
    c = make(PX4_MULTICOPTER, step_s=0.01)
    assert c.core.mission_items[0].command == MAV_CMD_NAV_TAKEOFF
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 42, 200_000)
    seq = [m.seq for _, m in c.run(1.0) if m.get_type() == "MISSION_CURRENT"][-1]
    assert seq == 2  # heading for B (items: takeoff 0, A 1, B 2, jump 3)
    start = GeoPoint(HOME.lat_deg, HOME.lon_deg, HOME.alt_msl_m)
    assert start.alt_msl_m == 600.0
