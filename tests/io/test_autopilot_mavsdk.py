"""The MAVSDK-Python 4.x link against the simulated PX4 (and ArduCopter) in real processes.

Verified against simulations only: no PX4 build is available here.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

import pytest
from pymavlink import mavutil

from sim.vehicle.spawn import VehicleProcess, free_port
from swarm_ca.io.autopilot import (
    AutopilotLink,
    AvoidanceState,
    Firmware,
    Telemetry,
    VelocityNed,
    open_link,
)
from swarm_ca.io.autopilot.mavsdk_link import mavsdk_url

pytestmark = pytest.mark.integration
S = AvoidanceState


def test_mavsdk_url_spelling() -> None:
    assert mavsdk_url("udpin:127.0.0.1:14540") == "udpin://127.0.0.1:14540"
    assert mavsdk_url("tcp:127.0.0.1:5760") == "tcpout://127.0.0.1:5760"
    assert mavsdk_url("/dev/ttyUSB0,57600") == "serial:///dev/ttyUSB0:57600"
    assert mavsdk_url("udpin://0.0.0.0:1") == "udpin://0.0.0.0:1"


def _telemetry(link: AutopilotLink) -> Telemetry:
    """The link's telemetry, once it has some (the caller waited for the first report)."""
    tel = link.telemetry()
    assert tel is not None
    return tel


async def _until(cond: Callable[[], bool], timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError("condition not reached")
        await asyncio.sleep(0.05)


@pytest.mark.parametrize(
    ("personality", "firmware", "mission_mode"),
    [
        ("px4", Firmware.PX4, "AUTO.MISSION"),
        ("copter", Firmware.ARDUCOPTER, "AUTO.MISSION"),  # GUIDED reported as OFFBOARD
    ],
)
def test_mavsdk_offboard_enter_stream_resume_and_yield(
    personality: str, firmware: Firmware, mission_mode: str
) -> None:
    sdk_port, pilot_port = free_port(), free_port()
    with VehicleProcess(
        [
            "--personality",
            personality,
            "--sysid",
            "3",
            "--mavlink",
            f"udpout:127.0.0.1:{sdk_port}",
            "--mavlink",
            f"udpin:127.0.0.1:{pilot_port}",
            "--leg",
            "35,-117,90,2000",
            "--start-in-auto",
        ]
    ):
        asyncio.run(_offboard(sdk_port, pilot_port, firmware, mission_mode))


async def _offboard(sdk_port: int, pilot_port: int, firmware: Firmware, mission_mode: str) -> None:
    link = await open_link(f"mavsdk+udpin:127.0.0.1:{sdk_port}", timeout_s=20.0)
    pilot = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{pilot_port}", source_system=255, source_component=190
    )
    try:
        assert link.firmware is firmware
        assert link.vehicle_id == 3
        await _until(lambda: (t := link.telemetry()) is not None and t.mode == mission_mode)
        sp = VelocityNed((3.0, 0.0, 0.0))
        link.set_setpoint(sp)
        out = await link.enter_avoidance()
        assert out.state is S.ACTIVE, out.reason
        for _ in range(20):
            link.set_setpoint(sp)
            await asyncio.sleep(0.1)
        tel = link.telemetry()
        assert tel is not None
        assert tel.mode == "OFFBOARD"
        assert tel.vel_ned_mps[0] == pytest.approx(3.0, abs=0.1)
        out = await link.end_avoidance()
        assert out.state is S.IDLE, out.reason
        await _until(lambda: _telemetry(link).mode == mission_mode)
        # Mission resumed: flying east along the leg again.
        await _until(lambda: _telemetry(link).vel_ned_mps[1] > 10.0)
        assert link.latency().count >= 1
        # Second encounter: a pilot switches to RTL mid-avoidance.
        link.set_setpoint(sp)
        assert (await link.enter_avoidance()).state is S.ACTIVE
        rtl = 6 if firmware is Firmware.ARDUCOPTER else 4
        sub = 0 if firmware is Firmware.ARDUCOPTER else 5
        for _ in range(3):
            pilot.mav.command_long_send(3, 1, 176, 0, 1, rtl, sub, 0, 0, 0, 0)
            await asyncio.sleep(0.1)
        await _until(lambda: link.yielded)
        link.set_setpoint(sp)
        assert (await link.enter_avoidance()).state is S.YIELDED
    finally:
        pilot.close()
        await link.close()


def test_mavsdk_refuses_arduplane() -> None:
    from swarm_ca.io.autopilot import LinkError

    port = free_port()
    args = ["--personality", "plane", "--mavlink", f"udpout:127.0.0.1:{port}"]
    with VehicleProcess(args), pytest.raises(LinkError, match="ArduPlane"):
        asyncio.run(open_link(f"mavsdk+udpin:127.0.0.1:{port}", timeout_s=20.0))
