"""The pymavlink link against simulated vehicles in real processes over UDP/TCP loopback."""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from pymavlink import mavutil

from sim.vehicle.spawn import VehicleProcess, free_port
from swarm_ca.io.autopilot import (
    AutopilotLink,
    AvoidanceState,
    Firmware,
    ModeChanged,
    ModeSource,
    PlaneGuidedTargets,
    Setpoint,
    Telemetry,
    VelocityNed,
    open_link,
)
from swarm_ca.io.autopilot.pymavlink_link import open_hub

pytestmark = pytest.mark.integration
S = AvoidanceState


async def _telemetry(link: AutopilotLink, timeout_s: float = 10.0) -> Telemetry:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        tel = link.telemetry()
        if tel is not None:
            return tel
        await asyncio.sleep(0.05)
    raise AssertionError("no telemetry")


async def _decide(link: AutopilotLink, sp: Setpoint, duration_s: float) -> None:
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        link.set_setpoint(sp)
        await asyncio.sleep(0.1)


def test_copter_over_udp_enter_stream_end() -> None:
    port = free_port()
    with VehicleProcess(
        [
            "--personality",
            "copter",
            "--sysid",
            "5",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--leg",
            "35,-117,90,2000",
            "--start-in-auto",
        ]
    ):
        asyncio.run(_copter(f"udpout:127.0.0.1:{port}"))


async def _copter(url: str) -> None:
    link = await open_link(url, vehicle_id=105, timeout_s=15.0)
    try:
        assert (link.vehicle_id, link.firmware) == (105, Firmware.ARDUCOPTER)
        first = await _telemetry(link)
        assert first.mode == "AUTO"
        assert first.system_id == 5
        events: list[object] = []
        link.subscribe(events.append)
        link.set_setpoint(VelocityNed((4.0, 0.0, 0.0)))
        out = await link.enter_avoidance()
        assert out.state is S.ACTIVE
        await _decide(link, VelocityNed((4.0, 0.0, 0.0)), 1.5)
        tel = link.telemetry()
        assert tel is not None
        assert tel.mode == "GUIDED"
        assert tel.vel_ned_mps[0] == pytest.approx(4.0, abs=0.05)
        out = await link.end_avoidance()
        assert out.state is S.IDLE
        assert [e.by for e in events if isinstance(e, ModeChanged)] == [ModeSource.US] * 2
        lat = link.latency()
        assert lat.count >= 10
        assert lat.percentile(99) < 0.05
    finally:
        await link.close()


def test_plane_over_tcp_turns_on_guided_targets() -> None:
    import socket

    port = free_port(socket.SOCK_STREAM)
    with VehicleProcess(
        [
            "--personality",
            "plane",
            "--sysid",
            "2",
            "--mavlink",
            f"tcpin:127.0.0.1:{port}",
            "--leg",
            "35,-117,0,3000",
            "--start-in-auto",
        ]
    ):
        asyncio.run(_plane(f"tcp:127.0.0.1:{port}"))


async def _plane(url: str) -> None:
    link = await open_link(url, timeout_s=15.0)
    try:
        assert link.firmware is Firmware.ARDUPLANE
        await _telemetry(link)
        sp = PlaneGuidedTargets(
            course_deg=90.0, airspeed_mps=15.0, alt_rel_home_m=50.0, lateral_accel_mps2=8.0
        )
        link.set_setpoint(sp)
        assert (await link.enter_avoidance()).state is S.ACTIVE
        await _decide(link, sp, 4.0)
        tel = link.telemetry()
        assert tel is not None
        assert tel.yaw_rad is not None
        assert math.degrees(tel.yaw_rad) == pytest.approx(90.0, abs=10.0)
        assert (await link.end_avoidance()).state is S.IDLE
    finally:
        await link.close()


def test_pilot_takes_over_mid_avoidance_and_the_link_yields() -> None:
    port = free_port()
    with VehicleProcess(
        [
            "--personality",
            "copter",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--leg",
            "35,-117,90,2000",
            "--start-in-auto",
        ]
    ):
        asyncio.run(_pilot(port))


async def _pilot(port: int) -> None:
    link = await open_link(f"udpout:127.0.0.1:{port}", timeout_s=15.0)
    pilot = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190
    )
    try:
        await _telemetry(link)
        sp = VelocityNed((2.0, 0.0, 0.0))
        link.set_setpoint(sp)
        assert (await link.enter_avoidance()).state is S.ACTIVE
        await _decide(link, sp, 0.5)
        pilot.mav.command_long_send(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0)  # RTL
        await _decide(link, sp, 1.0)
        assert link.yielded
        tel = link.telemetry()
        assert tel is not None
        assert tel.mode == "RTL"
        await _decide(link, sp, 1.5)  # the agent goes on deciding: the link does not retake
        tel = link.telemetry()
        assert tel is not None
        assert tel.mode == "RTL"
        assert (await link.enter_avoidance()).state is S.YIELDED
        link.end_encounter()
        assert link.avoidance_state is S.IDLE
    finally:
        pilot.close()
        await link.close()


def test_ground_station_hub_serves_two_system_ids_on_one_link() -> None:
    port = free_port()
    procs = [
        VehicleProcess(
            [
                "--personality",
                "copter",
                "--sysid",
                str(s),
                "--mavlink",
                f"udpout:127.0.0.1:{port}",
                "--leg",
                f"35,-117,{c},2000",
                "--start-in-auto",
            ]
        )
        for s, c in ((1, 0), (2, 180))
    ]
    try:
        asyncio.run(_hub(port, procs))
    finally:
        for p in procs:
            p.stop()


async def _hub(port: int, procs: list[VehicleProcess]) -> None:
    hub = await open_hub(f"udpin:127.0.0.1:{port}", vehicle_ids={1: 101, 2: 102})
    try:
        for p in procs:
            p.start()
        a = await hub.wait_vehicle(101, timeout_s=15.0)
        b = await hub.wait_vehicle(102, timeout_s=15.0)
        await _telemetry(a)
        await _telemetry(b)
        assert sorted(hub.vehicle_ids()) == [101, 102]
        a.set_setpoint(VelocityNed((0.0, 3.0, 0.0)))
        assert (await a.enter_avoidance()).state is S.ACTIVE
        await _decide(a, VelocityNed((0.0, 3.0, 0.0)), 1.0)
        ta, tb = a.telemetry(), b.telemetry()
        assert ta is not None
        assert tb is not None
        assert (ta.mode, tb.mode) == ("GUIDED", "AUTO")
        assert ta.vel_ned_mps[1] == pytest.approx(3.0, abs=0.05)
        assert tb.vel_ned_mps[0] == pytest.approx(-14.0, abs=0.05)
        assert (await a.end_avoidance()).state is S.IDLE
    finally:
        await hub.close()
