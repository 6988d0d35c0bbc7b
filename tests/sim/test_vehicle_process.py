"""``python -m sim.vehicle`` as a process: transports, one banner line, clean signals, cheap."""

from __future__ import annotations

import os
import signal
import socket
import time

import pytest
from pymavlink import mavutil
from testkit.typed import MavMessage

from sim.vehicle.spawn import VehicleProcess, free_port

pytestmark = pytest.mark.integration


def _client(url: str) -> mavutil.mavfile:
    return mavutil.mavlink_connection(url, source_system=245, source_component=191)


def _hello(conn: mavutil.mavfile, *, timeout_s: float = 10.0) -> MavMessage:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        conn.mav.heartbeat_send(18, 8, 0, 0, 0)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None:
            return hb
    raise AssertionError("no heartbeat")


def test_udpin_vehicle_with_a_route_answers_pymavlink_and_stops_on_sigterm() -> None:
    port = free_port()
    vp = VehicleProcess(
        [
            "--personality",
            "copter",
            "--sysid",
            "7",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--leg",
            "35,-117,90,1000",
            "--start-in-auto",
        ]
    )
    conn = None
    try:
        vp.start()
        assert vp.banner.startswith("sim.vehicle: copter sysid 7 on udpin:127.0.0.1:")
        conn = _client(f"udpout:127.0.0.1:{port}")
        hb = _hello(conn)
        assert (hb.get_srcSystem(), hb.custom_mode) == (7, 3)  # AUTO
        conn.mav.command_long_send(7, 1, 511, 0, 33, 100_000, 0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None
        assert ack.result == 0
        gpi = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        assert gpi is not None
        assert gpi.vy == pytest.approx(1400, abs=5)
    finally:
        if conn is not None:
            conn.close()
        rc = vp.stop()
    assert rc == 0
    assert vp.proc is not None


@pytest.mark.parametrize("server", ["tcpin", "udpout"])
def test_tcp_server_and_udp_push(server: str) -> None:
    kind = socket.SOCK_STREAM if server == "tcpin" else socket.SOCK_DGRAM
    port = free_port(kind)
    vehicle_url = f"{server}:127.0.0.1:{port}"
    client_url = f"tcp:127.0.0.1:{port}" if server == "tcpin" else f"udpin:127.0.0.1:{port}"
    conn = None
    vp = VehicleProcess(["--personality", "plane", "--sysid", "3", "--mavlink", vehicle_url])
    try:
        if server == "udpout":
            conn = _client(client_url)
            vp.start()
        else:
            vp.start()
            conn = _client(client_url)
        hb = _hello(conn)
        assert (hb.get_srcSystem(), hb.type) == (3, 1)
    finally:
        if conn is not None:
            conn.close()
        rc = vp.stop()
    assert rc == 0


def test_sigint_is_clean_too() -> None:
    vp = VehicleProcess(["--mavlink", f"udpin:127.0.0.1:{free_port()}"]).start()
    try:
        os.kill(vp.pid, signal.SIGINT)
        assert vp.proc is not None
        assert vp.proc.wait(10) == 0
    finally:
        vp.stop()


def _cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_a_vehicle_streaming_telemetry_is_cheap() -> None:
    port = free_port()
    vp = VehicleProcess(
        [
            "--personality",
            "plane",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--leg",
            "35,-117,0,2000",
            "--start-in-auto",
            "--preset",
            "realistic",
        ]
    ).start()
    conn = None
    try:
        conn = _client(f"udpout:127.0.0.1:{port}")
        _hello(conn)
        for msg_id in (33, 30, 74):
            conn.mav.command_long_send(1, 1, 511, 0, msg_id, 100_000, 0, 0, 0, 0, 0)
        time.sleep(0.5)
        c0, t0 = _cpu_s(vp.pid), time.monotonic()
        end = t0 + 3.0
        while time.monotonic() < end:
            conn.recv_match(blocking=True, timeout=0.2)
        load = (_cpu_s(vp.pid) - c0) / (time.monotonic() - t0)
        # Ten of them must fit on two cores with room to spare.
        assert load < 0.08, f"one vehicle uses {load:.1%} of a core"
    finally:
        if conn is not None:
            conn.close()
        vp.stop()
