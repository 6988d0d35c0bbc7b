"""The bridge shell: publishing on a bus, its command line, and the bridges as real processes."""

from __future__ import annotations

import ast
import math
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import msgspec
import pymap3d
import pytest
import zenoh
from io_factories import FakeClock, free_port, track
from tracks_helpers import (
    T0_NS,
    Process,
    TrackSubscriber,
    swarm_ca,
)

from sim.vehicle.spawn import VehicleProcess
from sim.vehicle.spawn import free_port as free_udp_port
from swarm_ca.io.bus import InMemoryNetwork, Member
from swarm_ca.io.keys import Category, alive_key, track_key
from swarm_ca.io.messages import TrackReport, decode
from swarm_ca.io.shell_config import ConfigError
from swarm_ca.io.tracks.bridge import (
    MavlinkInput,
    TrackPublisher,
    check_mavlink_url,
    main,
    parse_icao_map,
    parse_listen,
    parse_uas_map,
)
from swarm_ca.io.tracks.odid import (
    BasicId,
    IdType,
    Location,
    Status,
    encode_basic_id,
    encode_location,
    encode_pack,
)
from swarm_ca.io.tracks.remote_id import encode_frame

FLEET = "tracks"


# ------------------------------------------------------------------ publisher


def test_the_publisher_sends_decodable_reports_and_holds_a_sensor_token() -> None:
    network = InMemoryNetwork(clock_ns=FakeClock())
    bus, other = network.bus(fleet=FLEET), network.bus(fleet=FLEET)
    publisher = TrackPublisher(bus, sensor_id=42)
    publisher.declare()
    assert Member("sensor", 42) in other.presence()
    publisher.publish((track(1), track(2)), now_ns=T0_NS)
    publisher.publish((), now_ns=T0_NS + 500_000_000)
    (key1, first), (key2, second) = bus.published
    assert key1 == key2 == track_key(FLEET, 42)
    one = decode(first, category=Category.TRACK, key_id=42)
    two = decode(second, category=Category.TRACK, key_id=42)
    assert isinstance(one, TrackReport)
    assert isinstance(two, TrackReport)
    assert [t.track_id for t in one.tracks] == [1, 2]
    assert two.tracks == ()
    assert (one.seq, two.seq) == (0, 1)
    assert one.session == two.session
    assert two.stamp_ns == T0_NS + 500_000_000


def test_a_track_that_would_get_the_report_rejected_is_left_out() -> None:
    network = InMemoryNetwork(clock_ns=FakeClock())
    bus = network.bus(fleet=FLEET)
    publisher = TrackPublisher(bus, sensor_id=42)
    sent = publisher.publish(
        (track(1), msgspec.structs.replace(track(2), lat_deg=95.0), track(3)), now_ns=T0_NS
    )
    assert [t.track_id for t in sent.tracks] == [1, 3]
    assert publisher.dropped_tracks == 1
    report = decode(bus.published[0][1], category=Category.TRACK, key_id=42)
    assert isinstance(report, TrackReport)
    assert [t.track_id for t in report.tracks] == [1, 3]


# ------------------------------------------------------------------ configuration


def test_maps_and_addresses_parse() -> None:
    assert parse_icao_map(["0xA1B2C3=3,abcdef=4", "0x000001=5"]) == {
        0xA1B2C3: 3,
        0xABCDEF: 4,
        1: 5,
    }
    assert parse_uas_map(["1596F1234ABCDEFG=3,X=Y=4"]) == {"1596F1234ABCDEFG": 3, "X=Y": 4}
    assert parse_listen("udp:127.0.0.1:14600") == ("127.0.0.1", 14600)
    assert check_mavlink_url("udpin:0.0.0.0:14550") == "udpin:0.0.0.0:14550"
    for bad_map in (["0xA1B2C3"], ["0x1000000=3"], ["0=3"], ["0xA1=0"], ["0xA1=1,0xA1=2"]):
        with pytest.raises(ConfigError, match="--icao-map"):
            parse_icao_map(bad_map)
    with pytest.raises(ConfigError, match="--uas-map"):
        parse_uas_map(["=3"])
    for bad_listen in ("tcp:127.0.0.1:1", "udp:127.0.0.1", "udp::5", "udp:h:99999"):
        with pytest.raises(ConfigError, match="--listen"):
            parse_listen(bad_listen)
    for bad_url in ("udpin:14550", "tcp:host:port", "/no/such/device,57600"):
        with pytest.raises(ConfigError, match="--mavlink"):
            check_mavlink_url(bad_url)


BASE = ["--fleet", FLEET, "--connect", "tcp/127.0.0.1:1"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["adsb", "--mavlink", "udpout:127.0.0.1:5", "--sensor-id", "0", *BASE], "--sensor-id"),
        (["adsb", "--mavlink", "udpout:127.0.0.1:5", "--sensor-id", "2", "--fleet", "a/b",
          "--connect", "tcp/127.0.0.1:1"], "--fleet"),
        (["adsb", "--mavlink", "bogus", "--sensor-id", "2", *BASE], "--mavlink"),
        (["adsb", "--mavlink", "/dev/null,57600", "--sensor-id", "2", *BASE], "--mavlink"),
        (["adsb", "--mavlink", "udpout:127.0.0.1:5", "--sensor-id", "2", "--icao-map", "0=1",
          *BASE], "--icao-map"),
        (["adsb", "--mavlink", "udpout:127.0.0.1:5", "--sensor-id", "2", "--rate-hz", "0",
          *BASE], "--rate-hz"),
        (["adsb", "--mavlink", "udpout:127.0.0.1:5", "--sensor-id", "2", "--fleet", FLEET],
         "--connect"),
        (["adsb", "--mavlink", "udpout:127.0.0.1:5", "--sensor-id", "2", "--fleet", FLEET,
          "--connect", "127.0.0.1:7447"], "--connect"),
        (["adsb", "--mavlink", "udpout:127.0.0.1:5", "--sensor-id", "2",
          "--geoid-undulation-m", "400", "--geometric-datum", "hae", *BASE], "geoid"),
        (["remoteid", "--listen", "udp:127.0.0.1:x", "--sensor-id", "2", *BASE], "--listen"),
        (["remoteid", "--listen", "udp:127.0.0.1:0", "--sensor-id", "2", "--uas-map", "A",
          *BASE], "--uas-map"),
        (["remoteid", "--sensor-id", "2", *BASE], "--listen"),
        (["adsb", "--sensor-id", "2", *BASE], "--mavlink"),
    ],
)  # fmt: skip
def test_a_bad_configuration_exits_2_naming_the_option(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_a_bus_nobody_listens_on_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    port = free_port()
    argv = ["remoteid", "--listen", "udp:127.0.0.1:0", "--sensor-id", "2", "--fleet", FLEET]
    assert main([*argv, "--connect", f"tcp/127.0.0.1:{port}"]) == 3
    assert f"tcp/127.0.0.1:{port}" in capsys.readouterr().err


# ------------------------------------------------------------------ processes


@pytest.fixture(scope="module")
def router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A ``swarm-ca router`` process on tcp/127.0.0.1:<free port>, multicast scouting off."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = Process(
        swarm_ca("router", "--listen", endpoint, "--no-multicast-scouting"),
        log=tmp_path_factory.mktemp("router") / "router.err",
    )
    proc.start(until="listening")
    try:
        yield endpoint
    finally:
        assert proc.stop() == 0


@pytest.fixture
def subscriber(router: str) -> Iterator[TrackSubscriber]:
    sub = TrackSubscriber(router, fleet=FLEET, sensor_id=7)
    try:
        yield sub
    finally:
        sub.close()


def sensor_alive(session: zenoh.Session, sensor_id: int) -> bool:
    key = alive_key(FLEET, "sensor", sensor_id)
    return any(r.ok is not None for r in session.liveliness().get(key, timeout=1.0))


TRAFFIC_START = (35.001, -117.002, 700.0)
TRAFFIC_COURSE_DEG, TRAFFIC_SPEED_MPS = 135.0, 30.0


@pytest.mark.integration
def test_adsb_from_a_simulated_vehicle_reaches_the_bus(
    router: str, subscriber: TrackSubscriber, tmp_path: Path
) -> None:
    port = free_udp_port()
    lat, lon, alt = TRAFFIC_START
    intruder_spec = f"0xABC123,TFC1,{lat},{lon},{alt},{TRAFFIC_COURSE_DEG},{TRAFFIC_SPEED_MPS}"
    vehicle = VehicleProcess(
        [
            "--mavlink", f"udpin:127.0.0.1:{port}",
            "--traffic", intruder_spec,
            "--traffic", "0x00C0DE,OWN,35.0,-117.0,650,0,10",
        ]
    )  # fmt: skip
    started_ns = time.time_ns()
    vehicle.start()
    bridge = Process(
        swarm_ca(
            "bridge", "adsb", "--mavlink", f"udpout:127.0.0.1:{port}", "--sensor-id", "7",
            "--fleet", FLEET, "--connect", router, "--icao-map", "0x00C0DE=3", "--rate-hz", "5",
        ),
        log=tmp_path / "bridge.err",
    )  # fmt: skip
    try:
        banner = bridge.start(until="publishing")
        assert track_key(FLEET, 7) in banner
        reports = subscriber.wait(
            lambda rs: sum(len(r.tracks) == 2 for r in rs) >= 3, timeout_s=10.0
        )
        assert sensor_alive(subscriber.session, 7)
        full = [r for r in reports if len(r.tracks) == 2]
        assert all(r.sender_id == r.sensor_id == 7 for r in reports)
        assert len({r.session for r in reports}) == 1
        for report in full:
            intruder, own = sorted(report.tracks, key=lambda t: t.track_id != 0xABC123)
            assert intruder.track_id == intruder.icao_address == 0xABC123
            assert intruder.vehicle_id_hint is None
            assert own.track_id == 0x00C0DE
            assert own.vehicle_id_hint == 3
            # Where the configured traffic flies: on its course from the start, 30 m/s.
            north, east, down = pymap3d.geodetic2ned(
                intruder.lat_deg, intruder.lon_deg, intruder.alt_msl_m, lat, lon, alt
            )
            flown_s = (intruder.t_valid_ns - started_ns) / 1e9
            assert 0.0 <= math.hypot(north, east) <= TRAFFIC_SPEED_MPS * (flown_s + 0.5)
            if math.hypot(north, east) > 5.0:
                bearing = math.degrees(math.atan2(east, north))
                assert bearing == pytest.approx(TRAFFIC_COURSE_DEG, abs=0.1)
            assert down == pytest.approx(0.0, abs=0.05)
            course = math.radians(TRAFFIC_COURSE_DEG)
            assert intruder.vel_ned_mps == pytest.approx(
                (30 * math.cos(course), 30 * math.sin(course), 0.0), abs=0.01
            )
            assert own.vel_ned_mps == pytest.approx((10.0, 0.0, 0.0), abs=0.01)
            assert 0 <= report.stamp_ns - intruder.t_valid_ns < 3 * 10**9
    finally:
        status = bridge.stop()
        vehicle.stop()
    assert status == 0, bridge.stderr()
    assert any("stopped" in line and "rejected 0" in line for line in bridge.lines), bridge.lines


def odid_location(
    lat_deg: float, lon_deg: float, *, course_deg: float, speed_mps: float, now_ns: int
) -> bytes:
    tenths_since_hour = (now_ns % (3600 * 10**9)) // 10**8
    return encode_location(
        Location(
            status=Status.AIRBORNE,
            direction_deg=course_deg,
            speed_horizontal_mps=speed_mps,
            speed_vertical_mps=1.0,
            lat_deg=lat_deg,
            lon_deg=lon_deg,
            alt_geodetic_m=720.0,
            horizontal_accuracy=10,
            vertical_accuracy=4,
            speed_accuracy=3,
            timestamp_s=tenths_since_hour / 10.0,
            timestamp_accuracy=1,
        )
    )


GARBAGE = [
    b"",
    b"hello",
    os.urandom(31)[:6] + bytes([0x62]) + bytes(24),  # undefined message type 6
    bytes(6) + bytes([0xF2, 25, 3]) + bytes(50),  # a pack shorter than its count
    bytes(6) + bytes([0xF2, 24, 1]) + bytes(25),  # a pack with the wrong message size
    os.urandom(500),
]


@pytest.mark.integration
def test_remote_id_datagrams_reach_the_bus_and_garbage_is_counted(
    router: str, subscriber: TrackSubscriber, tmp_path: Path
) -> None:
    bridge = Process(
        swarm_ca(
            "bridge", "remoteid", "--listen", "udp:127.0.0.1:0", "--sensor-id", "7",
            "--fleet", FLEET, "--connect", router, "--uas-map", "FLEET0003=3", "--rate-hz", "5",
            "--report-every-s", "0.5", "--geoid-undulation-m", "-20",
        ),
        log=tmp_path / "bridge.err",
    )  # fmt: skip
    banner = bridge.start(until="publishing")
    port = int(banner.rsplit(":", 1)[1])
    mac_a, mac_b = bytes.fromhex("0a0b0c0d0e01"), bytes.fromhex("0a0b0c0d0e02")
    serial_a = encode_basic_id(BasicId(uas_id=b"1596FINTRUDER01", id_type=IdType.SERIAL_NUMBER))
    serial_b = encode_basic_id(BasicId(uas_id=b"FLEET0003", id_type=IdType.SERIAL_NUMBER))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send_all() -> None:
        now_ns = time.time_ns()
        loc_a = odid_location(35.01, -117.01, course_deg=270.0, speed_mps=12.0, now_ns=now_ns)
        loc_b = odid_location(35.02, -117.02, course_deg=0.0, speed_mps=8.0, now_ns=now_ns)
        for datagram in GARBAGE:
            sock.sendto(datagram, ("127.0.0.1", port))
        sock.sendto(encode_frame(mac_a, encode_pack([serial_a, loc_a])), ("127.0.0.1", port))
        sock.sendto(encode_frame(mac_b, serial_b), ("127.0.0.1", port))
        sock.sendto(encode_frame(mac_b, loc_b), ("127.0.0.1", port))

    try:
        deadline = time.monotonic() + 10.0
        reports: list[TrackReport] = []
        while time.monotonic() < deadline:
            send_all()
            reports = subscriber.reports()
            if sum(len(r.tracks) == 2 for r in reports) >= 3:
                break
            time.sleep(0.1)
        full = [r for r in reports if len(r.tracks) == 2]
        assert len(full) >= 3, reports[-3:]
        for report in full:
            by_lat = sorted(report.tracks, key=lambda t: t.lat_deg)
            intruder, fleet = by_lat
            assert intruder.source == fleet.source == "remote_id"
            assert (intruder.lat_deg, intruder.lon_deg) == pytest.approx((35.01, -117.01))
            assert intruder.alt_msl_m == pytest.approx(740.0)  # HAE 720 - N (-20)
            assert intruder.vel_ned_mps == pytest.approx((0.0, -12.0, -1.0), abs=1e-9)
            assert intruder.vehicle_id_hint is None
            assert fleet.vehicle_id_hint == 3
            assert fleet.vel_ned_mps == pytest.approx((8.0, 0.0, -1.0), abs=1e-9)
            assert abs(report.stamp_ns - intruder.t_valid_ns) < 3 * 10**9
        ids = {t.track_id for r in full for t in r.tracks}
        assert len(ids) == 2  # stable track ids per UAS
        assert bridge.popen is not None
        assert bridge.popen.poll() is None  # the garbage did not stop it
        count_before = len(subscriber.reports())
        subscriber.wait(lambda rs: len(rs) >= count_before + 3, timeout_s=5.0)
    finally:
        sock.close()
        status = bridge.stop()
    assert status == 0, bridge.stderr()
    (stopped,) = [line for line in bridge.lines if "stopped" in line]
    rejected = ast.literal_eval(stopped.split("rejected ", 1)[1].split(" ", 1)[1])
    assert rejected["malformed"] >= 5, stopped
    assert rejected["unknown_type"] >= 1, stopped
    # Rate-limited: one warning line per --report-every-s at most, not one per datagram.
    warnings = [line for line in bridge.stderr().splitlines() if "rejected" in line]
    assert 1 <= len(warnings) < rejected["malformed"]


class _FailingTransport:
    def read(self) -> bytes:
        raise OSError("device disconnected")


def test_mavlink_read_errors_are_counted_and_said_without_stopping(
    caplog: pytest.LogCaptureFixture,
) -> None:
    # A connection whose reads fail (a serial port unplugged): every failure is counted, the
    # first is logged with its cause, the next 999 are not (one per poll would flood the log).
    link = MavlinkInput(f"udpin:127.0.0.1:{free_udp_port()}", lambda data, t: None)
    try:
        real, link._transport = link._transport, _FailingTransport()  # type: ignore[assignment]
        with caplog.at_level("WARNING", logger="swarm_ca.bridge"):
            for _ in range(1001):
                link._read()
        assert link.read_errors == 1001
        said = [r.getMessage() for r in caplog.records if "read error" in r.getMessage()]
        assert len(said) == 2
        assert "device disconnected" in said[0]
        assert "(1 read error(s) so far)" in said[0]
        assert "(1001 read error(s) so far)" in said[1]
    finally:
        link._transport = real
        real.close()
