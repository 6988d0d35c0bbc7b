"""ADS-B -> tracks: real MAVLink bytes through the bridge's parser, rejections, datum, echoes."""

from __future__ import annotations

import logging
import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tracks_helpers import ALL_FLAGS, T0_NS, AdsbFields, M, adsb_bytes

from swarm_ca.io.autopilot.session import VehicleSession
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import MAX_TRACKS, Track, TrackReport, validate
from swarm_ca.io.tracks.adsb import (
    AdsbConfig,
    AdsbReceiver,
    adsb_from_report,
    adsb_track,
)
from swarm_ca.io.tracks.kinematics import K95_HORIZONTAL, K95_VERTICAL, course_from_ned
from swarm_ca.io.tracks.scan import RejectionCounter, RejectionLog, TrackReason
from swarm_ca.io.world import Origin, TrackPolicy, aircraft_traffic, track_traffic

SECOND_NS = 1_000_000_000


DEFAULT = AdsbConfig()


def receiver(config: AdsbConfig = DEFAULT) -> AdsbReceiver:
    return AdsbReceiver(config)


def one_track(data: bytes, config: AdsbConfig = DEFAULT) -> Track:
    rx = receiver(config)
    tracks = rx.feed(data, recv_ns=T0_NS)
    assert rx.rejections.totals() == {}, rx.rejections.totals()
    assert len(tracks) == 1
    return tracks[0]


def report_of(*tracks: Track, sensor_id: int = 7) -> TrackReport:
    return TrackReport(
        schema=1, sender_id=sensor_id, seq=0, stamp_ns=T0_NS, session=1,
        sensor_id=sensor_id, tracks=tuple(tracks),
    )  # fmt: skip


def test_real_adsb_vehicle_bytes_become_a_valid_track() -> None:
    track = one_track(adsb_bytes(tslc_s=1))
    assert track.track_id == track.icao_address == 0xA1B2C3
    assert track.source == "adsb"
    assert track.lat_deg == pytest.approx(35.01, abs=1e-9)
    assert track.lon_deg == pytest.approx(-116.99, abs=1e-9)
    assert track.alt_msl_m == pytest.approx(650.0)
    # Heading 90 deg (east) at 20 m/s, climbing 1.5 m/s: NED (0, 20, -1.5).
    assert track.vel_ned_mps == pytest.approx((0.0, 20.0, -1.5), abs=1e-9)
    assert track.t_valid_ns == T0_NS - SECOND_NS
    assert track.vehicle_id_hint is None
    # The documented defaults: NACp 8, NACv 1, GVA 2 as 95 % bounds.
    assert track.pos_sigma_h_m == pytest.approx(92.6 / K95_HORIZONTAL)
    assert track.pos_sigma_h_m == pytest.approx(37.83, abs=0.01)
    assert track.pos_sigma_v_m == pytest.approx(45.0 / K95_VERTICAL)
    assert track.vel_sigma_h_mps == pytest.approx(10.0 / K95_HORIZONTAL)
    assert track.vel_sigma_v_mps == pytest.approx(15.24 / K95_VERTICAL)
    validate(report_of(track), category=Category.TRACK, key_id=7)


def test_bytes_split_anywhere_still_parse() -> None:
    data = adsb_bytes() + adsb_bytes(icao=0x000001)
    rx = receiver()
    tracks = [t for i in range(len(data)) for t in rx.feed(data[i : i + 1], recv_ns=T0_NS)]
    assert sorted(t.track_id for t in tracks) == [0x000001, 0xA1B2C3]


@pytest.mark.parametrize(
    ("fields", "reason"),
    [
        ({"flags": ALL_FLAGS & ~M.ADSB_FLAGS_VALID_COORDS}, TrackReason.MISSING_FLAGS),
        ({"flags": ALL_FLAGS & ~M.ADSB_FLAGS_VALID_ALTITUDE}, TrackReason.MISSING_FLAGS),
        ({"flags": ALL_FLAGS & ~M.ADSB_FLAGS_VALID_HEADING}, TrackReason.MISSING_FLAGS),
        ({"flags": ALL_FLAGS & ~M.ADSB_FLAGS_VALID_VELOCITY}, TrackReason.MISSING_FLAGS),
        ({"flags": 0}, TrackReason.MISSING_FLAGS),
        ({"icao": 0}, TrackReason.NO_ADDRESS),
        ({"icao": 0x1000000}, TrackReason.RANGE),
        ({"lat_e7": 910_000_000}, TrackReason.RANGE),
        ({"lon_e7": -1_810_000_000}, TrackReason.RANGE),
        ({"altitude_mm": 25_000_000}, TrackReason.RANGE),
        ({"altitude_mm": -1_500_000}, TrackReason.RANGE),
        ({"heading_cdeg": 36_000}, TrackReason.RANGE),
        ({"hor_velocity_cms": 45_000}, TrackReason.RANGE),
        ({"altitude_type": 2}, TrackReason.ALTITUDE_TYPE),
        ({"tslc_s": 4}, TrackReason.STALE),
    ],
)
def test_bad_reports_are_counted_with_their_reason(fields: AdsbFields, reason: TrackReason) -> None:
    rx = receiver()
    assert rx.feed(adsb_bytes(**fields), recv_ns=T0_NS) == []
    assert rx.rejections.totals() == {reason: 1}
    # ... and the receiver goes on with the next good report.
    assert len(rx.feed(adsb_bytes(icao=0x00ABCD), recv_ns=T0_NS)) == 1
    assert rx.scan(now_ns=T0_NS)[0].track_id == 0x00ABCD


def test_garbage_between_messages_is_counted_and_the_stream_resyncs() -> None:
    rx = receiver()
    noise = bytes(b for b in range(256) if b not in (0xFD, 0xFE))
    tracks = rx.feed(noise + adsb_bytes(icao=1) + noise + adsb_bytes(icao=2), recv_ns=T0_NS)
    assert [t.track_id for t in tracks] == [1, 2]
    assert rx.rejections.totals() == {TrackReason.MALFORMED: 2}
    # A false start of frame swallows the bytes its length field claims (pymavlink, like the C
    # parser, does not back up), so messages inside them are lost; the stream then resyncs.
    false_start = bytes(range(256)) * 3 + b"\xfd\x09garbage"
    tracks = rx.feed(false_start + adsb_bytes(icao=5) * 8, recv_ns=T0_NS)
    assert {t.track_id for t in tracks} == {5}
    assert rx.rejections.totals()[TrackReason.MALFORMED] > 2


@given(st.binary(max_size=600))
@settings(max_examples=200, deadline=None)
def test_no_bytes_make_the_receiver_raise(data: bytes) -> None:
    rx = receiver()
    for track in rx.feed(data, recv_ns=T0_NS):
        validate(report_of(track), category=Category.TRACK, key_id=7)
    rx.scan(now_ns=T0_NS)


def test_mapped_icao_sets_the_echo_hint_and_the_world_model_suppresses_it() -> None:
    config = AdsbConfig(icao_to_vehicle={0xA1B2C3: 3})
    rx = AdsbReceiver(config)
    rx.feed(adsb_bytes() + adsb_bytes(icao=0x00C0DE, lat_e7=350_200_000), recv_ns=T0_NS)
    tracks = {t.track_id: t for t in rx.scan(now_ns=T0_NS)}
    assert tracks[0xA1B2C3].vehicle_id_hint == 3
    assert tracks[0x00C0DE].vehicle_id_hint is None
    # World rule 4: the track of fleet vehicle 3 (an own ADS-B echo) is not an intruder.
    from io_factories import state

    own = state(3, stamp_ns=T0_NS)
    origin = Origin(35.0, -117.0, 600.0)
    aircraft = aircraft_traffic([own], now_ns=T0_NS, origin=origin)
    traffic, table = track_traffic(
        [report_of(*tracks.values())],
        aircraft=aircraft,
        now_ns=T0_NS,
        origin=origin,
        max_age_s=1.5,
        r_lat_m=30.0,
        vo_m=15.0,
        policy=TrackPolicy(echo_gate_m=0.0),
    )
    assert table.suppressed == 1
    assert table.track_ids == (0x00C0DE,)
    assert len(traffic) == 1


def test_config_rejects_a_bad_icao_map() -> None:
    with pytest.raises(ValueError, match="ICAO"):
        AdsbConfig(icao_to_vehicle={0: 3})
    with pytest.raises(ValueError, match="vehicle id"):
        AdsbConfig(icao_to_vehicle={0xABCDEF: 0})


def test_without_vertical_velocity_the_climb_is_zero_and_uncertain() -> None:
    track = one_track(adsb_bytes(flags=ALL_FLAGS & ~M.ADSB_FLAGS_VERTICAL_VELOCITY_VALID))
    assert track.vel_ned_mps[2] == 0.0
    assert track.vel_sigma_v_mps == 10.0


def test_altitude_datum_per_altitude_type() -> None:
    pressure = one_track(adsb_bytes(altitude_type=M.ADSB_ALTITUDE_TYPE_PRESSURE_QNH))
    assert pressure.alt_msl_m == pytest.approx(650.0)
    assert pressure.pos_sigma_v_m == pytest.approx(38.1 / K95_VERTICAL)
    geometric = one_track(adsb_bytes(), AdsbConfig(geometric_datum="hae", geoid_undulation_m=-33.0))
    assert geometric.alt_msl_m == pytest.approx(683.0)
    pressure_hae = one_track(
        adsb_bytes(altitude_type=M.ADSB_ALTITUDE_TYPE_PRESSURE_QNH),
        AdsbConfig(geometric_datum="hae", geoid_undulation_m=-33.0),
    )
    assert pressure_hae.alt_msl_m == pytest.approx(650.0)


@pytest.mark.parametrize(
    "altitude_type", [M.ADSB_ALTITUDE_TYPE_GEOMETRIC, M.ADSB_ALTITUDE_TYPE_PRESSURE_QNH]
)
def test_the_autopilot_links_report_gives_the_same_track(altitude_type: int) -> None:
    # The link keeps the altitude type: a pressure altitude keeps its own vertical uncertainty.
    data = adsb_bytes(
        heading_cdeg=23_456, hor_velocity_cms=3_210, tslc_s=2, altitude_type=altitude_type
    )
    parser = M.MAVLink(None)
    (msg,) = parser.parse_buffer(data)
    session = VehicleSession(system_id=1, vehicle_id=1, own_system_id=245)
    session.handle(msg, 100.0)
    report = session.adsb[0xA1B2C3]
    from_link = adsb_track(adsb_from_report(report), recv_ns=T0_NS, config=AdsbConfig())
    from_bytes = one_track(data)
    assert from_link.vel_ned_mps == pytest.approx(from_bytes.vel_ned_mps)
    assert (from_link.lat_deg, from_link.lon_deg, from_link.alt_msl_m) == pytest.approx(
        (from_bytes.lat_deg, from_bytes.lon_deg, from_bytes.alt_msl_m)
    )
    assert from_link.t_valid_ns == from_bytes.t_valid_ns
    assert report.altitude_type == altitude_type
    assert from_link.pos_sigma_v_m == from_bytes.pos_sigma_v_m


@given(
    heading_cdeg=st.integers(0, 35_999),
    speed_cms=st.integers(1, 39_000),
    climb_cms=st.integers(-3_000, 3_000),
)
@settings(max_examples=300, deadline=None)
def test_heading_and_speed_round_trip_through_ned(
    heading_cdeg: int, speed_cms: int, climb_cms: int
) -> None:
    data = adsb_bytes(
        heading_cdeg=heading_cdeg, hor_velocity_cms=speed_cms, ver_velocity_cms=climb_cms
    )
    track = one_track(data)
    course_deg, speed_mps, climb_mps = course_from_ned(track.vel_ned_mps)
    assert math.remainder(course_deg - heading_cdeg / 100.0, 360.0) == pytest.approx(0.0, abs=1e-7)
    assert speed_mps == pytest.approx(speed_cms / 100.0, rel=1e-12)
    assert climb_mps == pytest.approx(climb_cms / 100.0)
    assert track.vel_ned_mps[2] == pytest.approx(-climb_cms / 100.0)


def test_a_scan_keeps_the_latest_report_and_drops_old_ones() -> None:
    rx = receiver(AdsbConfig(max_age_s=2.0))
    rx.feed(adsb_bytes(lat_e7=350_100_000), recv_ns=T0_NS)
    rx.feed(adsb_bytes(lat_e7=350_100_100), recv_ns=T0_NS + SECOND_NS)
    (track,) = rx.scan(now_ns=T0_NS + SECOND_NS)
    assert track.lat_deg == pytest.approx(35.01001)
    assert rx.table.stats.superseded == 1
    # A late, older copy of the same aircraft (another path) does not replace it.
    rx.feed(adsb_bytes(tslc_s=1), recv_ns=T0_NS + SECOND_NS)
    assert rx.rejections.totals() == {TrackReason.STALE: 1}
    assert rx.scan(now_ns=T0_NS + 3 * SECOND_NS + 1) == ()
    assert rx.table.stats.expired == 1


def test_a_scan_holds_at_most_max_tracks_the_freshest() -> None:
    rx = receiver()
    n = MAX_TRACKS + 76
    for icao in range(1, n + 1):
        rx.feed(adsb_bytes(icao=icao), recv_ns=T0_NS + icao)
    tracks = rx.scan(now_ns=T0_NS + n)
    assert len(tracks) == MAX_TRACKS
    assert [t.track_id for t in tracks] == list(range(77, n + 1))
    assert rx.rejections.totals() == {TrackReason.OVERFLOW: 76}
    validate(report_of(*tracks), category=Category.TRACK, key_id=7)


def test_the_simulated_vehicles_traffic_is_read_back_where_it_was_sent() -> None:
    # The simulated vehicle's rule 10 (ADSB_VEHICLE at 1 Hz) against our decoder.
    from sim.vehicle import GeoPoint, VehicleConfig, VehicleCore
    from sim.vehicle.core import TrafficTarget

    start = GeoPoint(35.001, -117.002, 700.0)
    target = TrafficTarget(0xABC123, "TFC1", start, 135.0, 30.0)
    vehicle = VehicleCore(VehicleConfig(traffic=(target,)), rng=np.random.default_rng(0), now_s=0.0)
    rx = receiver()
    distances = []
    for step in range(1, 251):
        now_s = step * 0.01
        vehicle.advance(now_s)
        for track in rx.feed(b"".join(vehicle.data_to_send(now_s)), recv_ns=T0_NS):
            north, east, _ = pymap3d.geodetic2ned(
                track.lat_deg, track.lon_deg, track.alt_msl_m, 35.001, -117.002, 700.0
            )
            distances.append(math.hypot(north, east))
            if distances[-1] > 1.0:
                assert math.degrees(math.atan2(east, north)) == pytest.approx(135.0, abs=0.01)
            assert track.alt_msl_m == pytest.approx(700.0, abs=0.01)
            assert track.vel_ned_mps == pytest.approx(
                (30 * math.cos(math.radians(135)), 30 * math.sin(math.radians(135)), 0.0),
                abs=0.01,
            )
    # 1 Hz from the start: 0, 30 and 60 m along the course.
    assert distances == pytest.approx([0.0, 30.0, 60.0], abs=0.35)


def test_the_rejection_log_is_rate_limited(caplog: pytest.LogCaptureFixture) -> None:
    rx = receiver()
    log = RejectionLog(interval_ns=10 * SECOND_NS, prefix="bridge adsb sensor 7")
    with caplog.at_level(logging.WARNING):
        assert log.report(rx.rejections, now_ns=T0_NS) is None
        rx.feed(adsb_bytes(icao=0), recv_ns=T0_NS)
        line = log.report(rx.rejections, now_ns=T0_NS)
        assert line is not None
        assert "no_address x1" in line
        assert "ICAO address 0" in line
        for k in range(1, 10):
            rx.feed(adsb_bytes(flags=0), recv_ns=T0_NS + k)
            assert log.report(rx.rejections, now_ns=T0_NS + k * SECOND_NS) is None
        line = log.report(rx.rejections, now_ns=T0_NS + 10 * SECOND_NS)
    assert line is not None
    assert "missing_flags x9" in line
    assert "no_address" not in line
    assert len([r for r in caplog.records if "bridge adsb" in r.getMessage()]) == 2


def test_rejection_counter_totals() -> None:
    counter = RejectionCounter()
    assert counter.total == 0
    assert counter.last_detail(TrackReason.RANGE) is None
