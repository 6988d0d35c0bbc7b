"""Valid messages of every kind, as Structs and as raw msgpack maps, for the io tests."""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import Callable
from typing import Any

import msgspec

from swarm_ca.io.keys import Category
from swarm_ca.io.messages import (
    SCHEMA_VERSION,
    AnyMessage,
    Command,
    Intent,
    Track,
    TrackReport,
    VehicleState,
)

FLEET = "alpha"
T0_NS = 1_700_000_000_000_000_000
SESSION = 0x1234_5678_9ABC_DEF1
GCS_ID = 900


def header(sender_id: int, *, seq: int = 0, stamp_ns: int = T0_NS) -> dict[str, Any]:
    return {
        "schema": SCHEMA_VERSION,
        "sender_id": sender_id,
        "seq": seq,
        "stamp_ns": stamp_ns,
        "session": SESSION,
    }


def state(vehicle_id: int = 7, *, stamp_ns: int = T0_NS, seq: int = 0) -> VehicleState:
    return VehicleState(
        **header(vehicle_id, seq=seq, stamp_ns=stamp_ns),
        vehicle_id=vehicle_id,
        lat_deg=39.78,
        lon_deg=-84.05,
        alt_msl_m=350.0,
        vel_ned_mps=(20.0, 3.0, -1.0),
        accel_mps2=0.5,
        course_rate_radps=0.1,
        fpa_rate_radps=-0.02,
        mode="AUTO",
        in_avoidance=False,
    )


def track(track_id: int = 1, *, stamp_ns: int = T0_NS) -> Track:
    return Track(
        track_id=track_id,
        lat_deg=39.79,
        lon_deg=-84.06,
        alt_msl_m=400.0,
        vel_ned_mps=(-30.0, 0.0, 0.0),
        pos_sigma_h_m=15.0,
        pos_sigma_v_m=20.0,
        vel_sigma_h_mps=2.0,
        vel_sigma_v_mps=1.0,
        t_valid_ns=stamp_ns,
        source="adsb",
        icao_address=0xA1B2C3,
    )


def report(sensor_id: int = 100, *, stamp_ns: int = T0_NS, n_tracks: int = 2) -> TrackReport:
    return TrackReport(
        **header(sensor_id, stamp_ns=stamp_ns),
        sensor_id=sensor_id,
        tracks=tuple(track(i + 1, stamp_ns=stamp_ns) for i in range(n_tracks)),
    )


def intent(vehicle_id: int = 7, *, stamp_ns: int = T0_NS) -> Intent:
    return Intent(
        **header(vehicle_id, stamp_ns=stamp_ns),
        vehicle_id=vehicle_id,
        in_conflict=True,
        conflict_vehicle_ids=(3, 9),
        conflict_track_ids=(1,),
        sense=-1,
        bound_h=2,
        bound_v=1,
        violation=1,
        evasion_h=1,
        evasion_v=0,
    )


def command(vehicle_id: int = 7, *, stamp_ns: int = T0_NS, gcs_id: int = GCS_ID) -> Command:
    return Command(
        **header(gcs_id, stamp_ns=stamp_ns),
        vehicle_id=vehicle_id,
        valid_until_ns=stamp_ns + 500_000_000,
        in_conflict=True,
        course_rate_radps=0.2,
        fpa_rate_radps=0.0,
        accel_mps2=0.0,
        heading_rate_cmd_radps=0.2,
        pitch_cmd_rad=0.05,
        speed_cmd_mps=22.0,
        vel_setpoint_ned_mps=(18.0, 10.0, 0.0),
        sense=1,
        bound_h=1,
        bound_v=0,
        violation=1,
        evasion_h=1,
        evasion_v=0,
    )


# One valid example per category; the key id is the one the message must arrive on.
EXAMPLES: dict[Category, tuple[AnyMessage, int]] = {
    Category.STATE: (state(7), 7),
    Category.TRACK: (report(100), 100),
    Category.INTENT: (intent(7), 7),
    Category.CMD: (command(7), 7),
}


def raw(message: AnyMessage) -> dict[str, Any]:
    """The message as the plain msgpack map it travels as (to be mutated by tests)."""
    decoded: dict[str, Any] = msgspec.msgpack.decode(msgspec.msgpack.encode(message))
    return decoded


def pack(obj: object) -> bytes:
    return msgspec.msgpack.encode(obj)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


class FakeClock:
    """A settable UTC clock in ns."""

    def __init__(self, now_ns: int = T0_NS) -> None:
        self.now_ns = now_ns

    def __call__(self) -> int:
        return self.now_ns

    def advance(self, dt_ns: int) -> None:
        self.now_ns += dt_ns


async def eventually(
    predicate: Callable[[], bool], *, timeout_s: float = 15.0, interval_s: float = 0.02
) -> float:
    """Poll ``predicate`` until true; return the seconds it took, fail after ``timeout_s``."""
    start = time.monotonic()
    while not predicate():
        if time.monotonic() - start > timeout_s:
            raise AssertionError(f"condition not met within {timeout_s} s")
        await asyncio.sleep(interval_s)
    return time.monotonic() - start
