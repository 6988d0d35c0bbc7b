"""Remote ID: the Open Drone ID codec against opendroneid-core-c, conversion, time, association."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TypedDict

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from tracks_helpers import (
    BEACON_EXPECTED_PACK_PREFIX,
    BEACON_PACK,
    C_LOCATION_VECTORS,
    INOUT_BASIC_ID,
    INOUT_LOCATION,
    INOUT_OPERATOR_ID,
    INOUT_PACK,
    INOUT_SELF_ID,
    INOUT_SYSTEM,
    M,
    location_from_row,
)

from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Track, TrackReport, validate
from swarm_ca.io.tracks.kinematics import K95_HORIZONTAL, K95_VERTICAL, course_from_ned
from swarm_ca.io.tracks.odid import (
    INV_ALT,
    INV_DIR,
    INV_SPEED_H,
    INV_SPEED_V,
    INV_TIMESTAMP,
    AuthPage,
    BasicId,
    IdType,
    Location,
    OperatorId,
    SelfId,
    Status,
    SystemInfo,
    decode_message,
    decode_pack,
    encode_basic_id,
    encode_location,
    encode_operator_id,
    encode_pack,
    encode_self_id,
    encode_system,
)
from swarm_ca.io.tracks.remote_id import (
    Frame,
    RemoteIdConfig,
    RemoteIdReceiver,
    RemoteIdTracker,
    decode_frame,
    encode_frame,
    frame_from_mavlink,
    location_track,
    time_of_validity_ns,
)
from swarm_ca.io.tracks.scan import InputRejected, TrackReason

HOUR_NS = 3600 * 10**9
# 2023-11-14 22:00:00 UTC, a full hour.
HOUR0_NS = 1_699_999_200 * 10**9
MAC_A = bytes.fromhex("123456214365")
MAC_B = bytes.fromhex("a0b0c0d0e0f0")


class LocationFields(TypedDict, total=False):
    """:class:`Location` fields as keyword arguments (what the parametrized tests change)."""

    status: int
    direction_deg: float
    speed_horizontal_mps: float
    speed_vertical_mps: float
    lat_deg: float
    lon_deg: float
    alt_pressure_m: float
    alt_geodetic_m: float
    height_type: int
    height_m: float
    horizontal_accuracy: int
    vertical_accuracy: int
    baro_accuracy: int
    speed_accuracy: int
    timestamp_s: float
    timestamp_accuracy: int
    protocol_version: int


# ------------------------------------------------------------------ upstream vectors


def test_the_upstream_beacon_tests_expected_bytes_decode() -> None:
    # test/unit_odid_wifi_beacon.cpp: the pack header and the Basic ID it expects verbatim.
    assert BEACON_PACK[: len(BEACON_EXPECTED_PACK_PREFIX)] == BEACON_EXPECTED_PACK_PREFIX
    basic_id = decode_message(BEACON_EXPECTED_PACK_PREFIX[3:28])
    assert basic_id == BasicId(uas_id=b"USS-Enterprise", id_type=IdType.SERIAL_NUMBER, ua_type=4)
    assert basic_id.uas_id_text == "USS-Enterprise"
    # The two Location bytes it checks: type 1, version 2; airborne, above take-off, E, x0.25.
    assert BEACON_EXPECTED_PACK_PREFIX[28] >> 4 == 1
    assert BEACON_EXPECTED_PACK_PREFIX[28] & 0x0F == 2
    assert BEACON_EXPECTED_PACK_PREFIX[29] >> 4 == Status.AIRBORNE
    assert BEACON_EXPECTED_PACK_PREFIX[29] & 0x0F == 0


def test_the_upstream_beacon_pack_decodes_and_re_encodes() -> None:
    messages = decode_pack(BEACON_PACK)
    assert [type(m) for m in messages] == [BasicId, Location, SystemInfo]
    location = messages[1]
    assert isinstance(location, Location)
    # testData: direction 0.25 -> 0, 62 m/s horizontally and vertically, zeros elsewhere.
    assert location.status == Status.AIRBORNE
    assert location.direction_deg == 0.0
    assert location.speed_horizontal_mps == 62.0
    assert location.speed_vertical_mps == 62.0
    assert (location.lat_deg, location.lon_deg) == (0.0, 0.0)
    assert location.alt_geodetic_m == 0.0
    assert location.timestamp_s == 0.0
    system = messages[2]
    assert isinstance(system, SystemInfo)
    assert system.timestamp_s == 0x12345678
    assert encode_pack(messages) == BEACON_PACK
    # Lat = lon = 0 is the "invalid" position: no track from it.
    with pytest.raises(InputRejected) as err:
        location_track(location, track_id=1, recv_ns=HOUR0_NS, config=RemoteIdConfig())
    assert err.value.reason is TrackReason.UNKNOWN_POSITION


def test_the_upstream_inout_messages_decode_to_the_tests_inputs() -> None:
    # test/test_inout.c's inputs, as the library decodes them after encoding.
    assert decode_message(INOUT_BASIC_ID) == BasicId(
        uas_id=b"12345678901234567890", id_type=IdType.CAA_REGISTRATION_ID, ua_type=2
    )
    location = decode_message(INOUT_LOCATION)
    assert location == Location(
        status=Status.AIRBORNE,
        direction_deg=216.0,  # 215.7 rounded
        speed_horizontal_mps=5.5,  # 5.4 in 0.25 m/s steps
        speed_vertical_mps=5.0,  # 5.25 truncated to 0.5 m/s steps
        lat_deg=45.539309,
        lon_deg=-122.966389,
        alt_pressure_m=100.0,
        alt_geodetic_m=110.0,
        height_type=1,
        height_m=80.0,
        horizontal_accuracy=11,
        vertical_accuracy=6,
        baro_accuracy=5,
        speed_accuracy=3,
        timestamp_s=360.5,
        timestamp_accuracy=2,
    )
    assert decode_message(INOUT_SELF_ID) == SelfId(description=b"DronesRUS: Real Estate")
    system = decode_message(INOUT_SYSTEM)
    assert isinstance(system, SystemInfo)
    assert (system.area_count, system.area_radius_m, system.timestamp_s) == (35, 70, 28000000)
    assert (system.area_ceiling_m, system.area_floor_m) == (176.5, 41.5)
    assert decode_message(INOUT_OPERATOR_ID) == OperatorId(operator_id=b"98765432100123456789")
    messages = decode_pack(INOUT_PACK)
    assert [type(m) for m in messages] == [
        BasicId, Location, AuthPage, AuthPage, SelfId, SystemInfo, OperatorId,
    ]  # fmt: skip
    assert messages[1] == location


def test_the_encoders_make_the_upstream_inout_bytes() -> None:
    assert (
        encode_basic_id(BasicId(uas_id=b"12345678901234567890", id_type=2, ua_type=2))
        == INOUT_BASIC_ID
    )
    inputs = Location(
        status=2, direction_deg=215.7, speed_horizontal_mps=5.4, speed_vertical_mps=5.25,
        lat_deg=45.539309, lon_deg=-122.966389, alt_pressure_m=100, alt_geodetic_m=110,
        height_type=1, height_m=80, horizontal_accuracy=11, vertical_accuracy=6,
        baro_accuracy=5, speed_accuracy=3, timestamp_accuracy=2, timestamp_s=360.52,
    )  # fmt: skip
    assert encode_location(inputs) == INOUT_LOCATION
    assert encode_self_id(SelfId(description=b"DronesRUS: Real Estate")) == INOUT_SELF_ID
    system = SystemInfo(
        operator_lat_deg=45.539309 + 0.00001, operator_lon_deg=-122.966389 + 0.00001,
        classification_type=1, area_count=35, area_radius_m=75, area_ceiling_m=176.9,
        area_floor_m=41.7, category_eu=2, class_eu=4, operator_alt_geodetic_m=20.5,
        timestamp_s=28000000,
    )  # fmt: skip
    assert encode_system(system) == INOUT_SYSTEM
    assert encode_operator_id(OperatorId(operator_id=b"98765432100123456789")) == INOUT_OPERATOR_ID
    assert encode_pack(decode_pack(INOUT_PACK)) == INOUT_PACK


@pytest.mark.parametrize(("fields", "expected_hex"), C_LOCATION_VECTORS)
def test_location_encoding_is_bit_exact_with_libopendroneid(fields: str, expected_hex: str) -> None:
    location = location_from_row(fields)
    encoded = encode_location(location)
    assert encoded.hex() == expected_hex
    decoded = decode_message(encoded)
    assert isinstance(decoded, Location)
    assert encode_location(decoded) == encoded


# ------------------------------------------------------------------ round trip


def finite(min_value: float, max_value: float) -> st.SearchStrategy[float]:
    return st.floats(min_value, max_value, allow_nan=False, allow_infinity=False)


locations = st.builds(
    Location,
    status=st.integers(0, 15),
    direction_deg=finite(0.0, 360.0) | st.just(INV_DIR),
    speed_horizontal_mps=finite(0.0, 254.25) | st.just(INV_SPEED_H),
    speed_vertical_mps=finite(-62.0, 62.0) | st.just(INV_SPEED_V),
    lat_deg=finite(-90.0, 90.0),
    lon_deg=finite(-180.0, 180.0),
    alt_pressure_m=finite(-1000.0, 31767.5),
    alt_geodetic_m=finite(-1000.0, 31767.5),
    height_type=st.integers(0, 1),
    height_m=finite(-1000.0, 31767.5),
    horizontal_accuracy=st.integers(0, 15),
    vertical_accuracy=st.integers(0, 15),
    baro_accuracy=st.integers(0, 15),
    speed_accuracy=st.integers(0, 15),
    timestamp_s=finite(0.0, 3600.0) | st.just(float(INV_TIMESTAMP)),
    timestamp_accuracy=st.integers(0, 15),
)


@given(locations)
@settings(max_examples=500, deadline=None)
def test_location_round_trips_within_the_encodings_resolution(loc: Location) -> None:
    out = decode_message(encode_location(loc))
    assert isinstance(out, Location)
    for name in (
        "status", "height_type", "horizontal_accuracy", "vertical_accuracy", "baro_accuracy",
        "speed_accuracy", "timestamp_accuracy",
    ):  # fmt: skip
        assert getattr(out, name) == getattr(loc, name)
    if loc.direction_deg == INV_DIR:
        assert out.direction_deg == INV_DIR
    else:  # whole degrees, 360 written as 0
        assert abs(math.remainder(out.direction_deg - loc.direction_deg, 360.0)) <= 0.5 + 1e-4
    if loc.speed_horizontal_mps == INV_SPEED_H:
        assert out.speed_horizontal_mps == INV_SPEED_H
    else:  # 0.25 m/s steps up to 63.75, 0.75 m/s above, rounded
        step = 0.25 if loc.speed_horizontal_mps <= 63.75 else 0.75
        assert abs(out.speed_horizontal_mps - loc.speed_horizontal_mps) <= step / 2 + 1e-4
    if loc.speed_vertical_mps == INV_SPEED_V:
        assert out.speed_vertical_mps == INV_SPEED_V
    else:  # 0.5 m/s steps, truncated towards zero
        error = loc.speed_vertical_mps - out.speed_vertical_mps
        assert -1e-5 <= math.copysign(1.0, loc.speed_vertical_mps) * error < 0.5 + 1e-5
    assert out.lat_deg == pytest.approx(loc.lat_deg, abs=0.5e-7 + 1e-12)
    assert out.lon_deg == pytest.approx(loc.lon_deg, abs=0.5e-7 + 1e-12)
    for name in ("alt_pressure_m", "alt_geodetic_m", "height_m"):
        error = getattr(loc, name) - getattr(out, name)  # 0.5 m steps, truncated
        assert -2e-3 <= error < 0.5 + 2e-3, (name, error)
    if loc.timestamp_s == INV_TIMESTAMP:
        assert out.timestamp_s == INV_TIMESTAMP
    else:
        assert out.timestamp_s == pytest.approx(loc.timestamp_s, abs=0.05 + 1e-3)


@given(st.binary(min_size=1, max_size=20), st.sampled_from(list(IdType)), st.integers(0, 15))
def test_basic_id_round_trips(uas_id: bytes, id_type: IdType, ua_type: int) -> None:
    text_type = id_type in (IdType.SERIAL_NUMBER, IdType.CAA_REGISTRATION_ID)
    assume(not text_type or b"\x00" not in uas_id)
    out = decode_message(encode_basic_id(BasicId(uas_id=uas_id, id_type=id_type, ua_type=ua_type)))
    assert isinstance(out, BasicId)
    assert out.uas_id == (uas_id if text_type else uas_id.ljust(20, b"\x00"))
    assert (out.id_type, out.ua_type) == (id_type, ua_type)


@pytest.mark.parametrize(
    "bad",
    [
        {"direction_deg": 360.5},
        {"direction_deg": -1.0},
        {"speed_horizontal_mps": 254.5},
        {"speed_vertical_mps": 62.5},
        {"lat_deg": 90.5},
        {"alt_geodetic_m": 31768.0},
        {"timestamp_s": 3600.5},
        {"status": 16},
        {"height_type": 2},
    ],
)
def test_the_encoder_refuses_what_the_library_refuses(bad: LocationFields) -> None:
    with pytest.raises(ValueError, match=r"must be|out of range"):
        encode_location(Location(**bad))


# ------------------------------------------------------------------ time of validity


@given(
    t_ns=st.integers(HOUR0_NS - 48 * HOUR_NS, HOUR0_NS + 48 * HOUR_NS),
    delay_ns=st.integers(-1799 * 10**9, 1799 * 10**9),
)
@settings(max_examples=500)
def test_the_hour_wraps_for_any_delay_under_half_an_hour(t_ns: int, delay_ns: int) -> None:
    tenths = (t_ns % HOUR_NS) // 10**8
    assert time_of_validity_ns(tenths, recv_ns=t_ns + delay_ns) == t_ns - t_ns % 10**8


def test_a_timestamp_just_before_the_hour_received_after_it() -> None:
    recv_ns = HOUR0_NS + 1_500_000_000  # 22:00:01.5
    assert time_of_validity_ns(35_999, recv_ns=recv_ns) == HOUR0_NS - 100_000_000
    assert time_of_validity_ns(5, recv_ns=HOUR0_NS - 200_000_000) == HOUR0_NS + 500_000_000


# ------------------------------------------------------------------ conversion

GOOD = Location(
    status=Status.AIRBORNE,
    direction_deg=90.0,
    speed_horizontal_mps=12.0,
    speed_vertical_mps=-1.5,
    lat_deg=35.01,
    lon_deg=-117.0,
    alt_geodetic_m=620.0,
    alt_pressure_m=590.0,
    horizontal_accuracy=10,  # < 10 m
    vertical_accuracy=4,  # < 10 m
    baro_accuracy=3,  # < 25 m
    speed_accuracy=3,  # < 1 m/s
    timestamp_s=12.3,
    timestamp_accuracy=2,  # 0.2 s
)
RECV_NS = HOUR0_NS + 12_800_000_000


DEFAULT = RemoteIdConfig()


def convert(location: Location, config: RemoteIdConfig = DEFAULT) -> Track:
    return location_track(location, track_id=77, recv_ns=RECV_NS, config=config)


def test_a_location_becomes_a_valid_track() -> None:
    track = convert(GOOD, RemoteIdConfig(geoid_undulation_m=-32.5))
    assert track.t_valid_ns == HOUR0_NS + 12_300_000_000
    assert (track.lat_deg, track.lon_deg) == (35.01, -117.0)
    assert track.alt_msl_m == pytest.approx(652.5)  # HAE 620 - N (-32.5)
    assert track.vel_ned_mps == pytest.approx((0.0, 12.0, 1.5), abs=1e-12)
    assert track.source == "remote_id"
    assert track.icao_address is None
    time_sigma = math.hypot(0.2 / K95_VERTICAL, 0.1 / math.sqrt(12))
    assert track.pos_sigma_h_m == pytest.approx(math.hypot(10 / K95_HORIZONTAL, 12 * time_sigma))
    assert track.pos_sigma_v_m == pytest.approx(
        math.hypot(10 / K95_VERTICAL, 0.5 / math.sqrt(12), 1.5 * time_sigma)
    )
    assert track.vel_sigma_h_mps == pytest.approx(
        math.hypot(1 / K95_HORIZONTAL, 0.25 / math.sqrt(12), 12 * math.radians(1) / math.sqrt(12))
    )
    report = TrackReport(
        schema=1, sender_id=9, seq=0, stamp_ns=RECV_NS, session=1, sensor_id=9, tracks=(track,)
    )
    validate(report, category=Category.TRACK, key_id=9)


def test_unknown_categories_take_the_configured_defaults() -> None:
    unknown = replace(GOOD, horizontal_accuracy=0, vertical_accuracy=14, speed_accuracy=0)
    track = convert(unknown, RemoteIdConfig(unknown_time_sigma_s=0.0))
    assert track.pos_sigma_h_m == pytest.approx(
        math.hypot(92.6 / K95_HORIZONTAL, 12 * math.hypot(0.2 / K95_VERTICAL, 0.1 / 12**0.5))
    )
    assert track.pos_sigma_h_m > 37.8
    assert track.vel_sigma_h_mps >= 10.0 / K95_HORIZONTAL


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"lat_deg": 0.0, "lon_deg": 0.0}, TrackReason.UNKNOWN_POSITION),
        ({"lat_deg": 120.0}, TrackReason.RANGE),
        ({"timestamp_s": float(INV_TIMESTAMP)}, TrackReason.UNKNOWN_TIME),
        ({"timestamp_s": 3700.0}, TrackReason.RANGE),
        ({"timestamp_s": 5.0}, TrackReason.STALE),
        ({"timestamp_s": 14.0}, TrackReason.FUTURE),
        ({"direction_deg": INV_DIR}, TrackReason.UNKNOWN_VELOCITY),
        ({"speed_horizontal_mps": INV_SPEED_H}, TrackReason.UNKNOWN_VELOCITY),
        ({"direction_deg": 400.0}, TrackReason.RANGE),
        ({"speed_vertical_mps": -64.0}, TrackReason.RANGE),
        ({"alt_geodetic_m": INV_ALT, "alt_pressure_m": INV_ALT}, TrackReason.UNKNOWN_ALTITUDE),
        ({"alt_geodetic_m": 25_000.0}, TrackReason.RANGE),
    ],
)
def test_unknown_and_invalid_values_are_rejected_with_their_reason(
    change: LocationFields, reason: TrackReason
) -> None:
    with pytest.raises(InputRejected) as err:
        convert(replace(GOOD, **change))
    assert err.value.reason is reason


def test_an_unknown_vertical_speed_is_zero_and_uncertain() -> None:
    track = convert(replace(GOOD, speed_vertical_mps=INV_SPEED_V))
    assert track.vel_ned_mps[2] == 0.0
    assert track.vel_sigma_v_mps == 10.0


def test_without_a_geodetic_altitude_the_pressure_altitude_is_used() -> None:
    baro = replace(GOOD, alt_geodetic_m=INV_ALT)
    track = convert(baro, RemoteIdConfig(pressure_offset_m=12.0, pressure_offset_sigma_m=30.0))
    assert track.alt_msl_m == pytest.approx(602.0)
    assert track.pos_sigma_v_m > math.hypot(25 / K95_VERTICAL, 30.0) - 1e-9


@given(
    direction_deg=st.integers(0, 359),
    speed_q=st.integers(0, 255),
)
def test_direction_and_speed_round_trip_through_ned(direction_deg: int, speed_q: int) -> None:
    speed = speed_q * 0.25
    location = replace(GOOD, direction_deg=direction_deg, speed_horizontal_mps=speed)
    decoded = decode_message(encode_location(location))
    assert isinstance(decoded, Location)
    track = convert(decoded)
    course, speed_h, _ = course_from_ned(track.vel_ned_mps)
    assert speed_h == pytest.approx(speed, abs=1e-9)
    if speed > 0:
        assert math.remainder(course - direction_deg, 360.0) == pytest.approx(0.0, abs=1e-9)


# ------------------------------------------------------------------ frames


def loc_at(lat_deg: float, *, timestamp_s: float = 12.3) -> bytes:
    return encode_location(replace(GOOD, lat_deg=lat_deg, timestamp_s=timestamp_s))


SERIAL_A = encode_basic_id(BasicId(uas_id=b"1596F1234ABCDEFG", id_type=IdType.SERIAL_NUMBER))
SERIAL_B = encode_basic_id(BasicId(uas_id=b"1596F9999ZZZZZZZ", id_type=IdType.SERIAL_NUMBER))


@pytest.mark.parametrize(
    ("datagram", "reason"),
    [
        (b"", TrackReason.MALFORMED),
        (MAC_A + SERIAL_A[:24], TrackReason.MALFORMED),
        (MAC_A + SERIAL_A + b"\x00", TrackReason.MALFORMED),
        (MAC_A + bytes([0x62]) + SERIAL_A[1:], TrackReason.UNKNOWN_TYPE),
        (MAC_A + encode_pack([SERIAL_A])[:-1], TrackReason.MALFORMED),
        (MAC_A + encode_pack([SERIAL_A]) + bytes(25), TrackReason.MALFORMED),
        (MAC_A + bytes([0xF2, 24, 1]) + SERIAL_A, TrackReason.MALFORMED),
        (MAC_A + bytes([0xF2, 25, 0]), TrackReason.MALFORMED),
        (MAC_A + bytes([0xF2, 25, 2]) + loc_at(35.0) + loc_at(35.1), TrackReason.MALFORMED),
        (MAC_A + bytes([0xF2, 25, 1]) + bytes([0xF2]) + bytes(24), TrackReason.MALFORMED),
        (MAC_A + bytes([0xF2, 25, 1]) + bytes([0x72]) + bytes(24), TrackReason.MALFORMED),
    ],
)
def test_bad_datagrams_are_rejected_whole(datagram: bytes, reason: TrackReason) -> None:
    with pytest.raises(InputRejected) as err:
        decode_frame(datagram)
    assert err.value.reason is reason
    rx = RemoteIdReceiver(RemoteIdConfig())
    assert rx.feed(datagram, recv_ns=RECV_NS) == []
    assert rx.rejections.totals() == {reason: 1}


@given(st.binary(max_size=300))
@settings(max_examples=300)
def test_no_datagram_makes_the_receiver_raise(datagram: bytes) -> None:
    rx = RemoteIdReceiver(RemoteIdConfig())
    rx.feed(datagram, recv_ns=RECV_NS)
    rx.feed(b"\x00" * 6 + datagram[:25].ljust(25, b"\x00"), recv_ns=RECV_NS)
    rx.scan(now_ns=RECV_NS)


def test_the_encoder_refuses_a_pack_the_library_refuses() -> None:
    with pytest.raises(ValueError, match="LOCATION"):
        encode_pack([loc_at(35.0), loc_at(35.1)])
    with pytest.raises(ValueError, match=r"1\.\.9"):
        encode_pack([SERIAL_A] * 10)
    assert decode_frame(encode_frame(MAC_A, encode_pack([SERIAL_A, loc_at(35.0)]))) == Frame(
        MAC_A, (decode_message(SERIAL_A), decode_message(loc_at(35.0)))
    )


# ------------------------------------------------------------------ association


def tracker(config: RemoteIdConfig = DEFAULT) -> RemoteIdTracker:
    return RemoteIdTracker(config)


def feed(t: RemoteIdTracker, transmitter: bytes, *bodies: bytes, recv_ns: int = RECV_NS) -> None:
    body = bodies[0] if len(bodies) == 1 else encode_pack(list(bodies))
    t.feed(decode_frame(encode_frame(transmitter, body)), recv_ns=recv_ns)


def test_a_pack_gives_one_track_with_the_fleet_hint() -> None:
    t = tracker(RemoteIdConfig(uas_to_vehicle={"1596F1234ABCDEFG": 4}))
    feed(t, MAC_A, loc_at(35.02), SERIAL_A)  # the Basic ID applies first, whatever the order
    (track,) = t.scan(now_ns=RECV_NS)
    assert track.vehicle_id_hint == 4
    assert track.track_id == t.track_id_of(uas_id="1596F1234ABCDEFG")
    assert track.lat_deg == pytest.approx(35.02)


def test_one_uas_on_two_transmitters_is_one_track() -> None:
    t = tracker()
    feed(t, MAC_A, SERIAL_A, loc_at(35.02))
    first_id = t.track_id_of(transmitter=MAC_A)
    # The same UAS on Bluetooth (another address): newer location, same track.
    feed(t, MAC_B, SERIAL_A, loc_at(35.03, timestamp_s=12.5), recv_ns=RECV_NS + 10**8)
    (track,) = t.scan(now_ns=RECV_NS + 10**8)
    assert track.track_id == first_id == t.track_id_of(transmitter=MAC_B)
    assert track.lat_deg == pytest.approx(35.03)


def test_locations_before_the_basic_id_keep_their_track_id() -> None:
    t = tracker(RemoteIdConfig(uas_to_vehicle={"1596F1234ABCDEFG": 4}))
    feed(t, MAC_A, loc_at(35.02))
    (before,) = t.scan(now_ns=RECV_NS)
    assert before.vehicle_id_hint is None
    feed(t, MAC_A, SERIAL_A)
    (after,) = t.scan(now_ns=RECV_NS)
    assert after.track_id == before.track_id
    assert after.vehicle_id_hint == 4
    # A second transmitter heard first by location, then naming the same UAS, merges into it.
    feed(t, MAC_B, loc_at(35.04, timestamp_s=12.6), recv_ns=RECV_NS + 10**8)
    assert len(t.scan(now_ns=RECV_NS + 10**8)) == 2
    feed(t, MAC_B, SERIAL_A, recv_ns=RECV_NS + 10**8)
    (merged,) = t.scan(now_ns=RECV_NS + 10**8)
    assert merged.track_id == before.track_id
    assert merged.lat_deg == pytest.approx(35.04)
    assert len(t) == 1


def test_two_uas_get_two_stable_track_ids_and_are_forgotten_when_silent() -> None:
    forgetful = RemoteIdConfig(forget_after_s=10.0)
    t1, t2 = tracker(forgetful), tracker(forgetful)
    for t in (t1, t2):
        feed(t, MAC_A, SERIAL_A, loc_at(35.02))
        feed(t, MAC_B, SERIAL_B, loc_at(35.05))
    ids = [t.track_id for t in t1.scan(now_ns=RECV_NS)]
    assert len(set(ids)) == 2
    assert ids == [t.track_id for t in t2.scan(now_ns=RECV_NS)]  # derived from the UAS IDs
    assert t1.scan(now_ns=RECV_NS + 4 * 10**9) == ()  # stale: no track, still known
    assert len(t1) == 2
    t1.scan(now_ns=RECV_NS + 11 * 10**9)
    assert len(t1) == 0


def test_a_rejected_location_is_counted_in_the_tracker() -> None:
    rx = RemoteIdReceiver(RemoteIdConfig())
    nowhere = encode_location(replace(GOOD, lat_deg=0.0, lon_deg=0.0))
    rx.feed(encode_frame(MAC_A, encode_pack([SERIAL_A, nowhere])), recv_ns=RECV_NS)
    rx.feed(encode_frame(MAC_A, loc_at(35.0, timestamp_s=float(INV_TIMESTAMP))), recv_ns=RECV_NS)
    assert rx.rejections.totals() == {TrackReason.UNKNOWN_POSITION: 1, TrackReason.UNKNOWN_TIME: 1}
    assert rx.scan(now_ns=RECV_NS) == ()
    assert len(rx.tracker) == 1  # the UAS is known, it has no usable location


def test_mavlink_open_drone_id_messages_give_the_same_track() -> None:
    packer = M.MAVLink(None, srcSystem=3, srcComponent=1)
    basic = packer.open_drone_id_basic_id_encode(
        0,
        0,
        list(MAC_A) + [0] * 14,
        IdType.SERIAL_NUMBER,
        0,
        list(b"1596F1234ABCDEFG".ljust(20, b"\0")),
    )
    loc = packer.open_drone_id_location_encode(
        0, 0, list(MAC_A) + [0] * 14, Status.AIRBORNE, 9000, 1200, -150, 350_100_000,
        -1_170_000_000, 590.0, 620.0, 0, 50.0, 10, 4, 3, 3, 12.3, 2,
    )  # fmt: skip
    heartbeat = packer.heartbeat_encode(0, 0, 0, 0, 0)
    data = heartbeat.pack(packer) + b"noise" + basic.pack(packer) + loc.pack(packer)
    rx = RemoteIdReceiver(RemoteIdConfig(uas_to_vehicle={"1596F1234ABCDEFG": 4}))
    assert len(rx.feed_mavlink_bytes(data, recv_ns=RECV_NS)) == 1  # the bridge's --mavlink path
    assert rx.rejections.totals() == {TrackReason.MALFORMED: 1}
    (track,) = rx.scan(now_ns=RECV_NS)
    expected = convert(GOOD, RemoteIdConfig(uas_to_vehicle={"1596F1234ABCDEFG": 4}))
    assert track.vel_ned_mps == pytest.approx(expected.vel_ned_mps)
    assert track.lat_deg == pytest.approx(35.01)
    assert track.alt_msl_m == 620.0
    assert track.t_valid_ns == expected.t_valid_ns
    assert track.vehicle_id_hint == 4
    assert track.pos_sigma_h_m == pytest.approx(expected.pos_sigma_h_m)
    with pytest.raises(InputRejected):
        frame_from_mavlink(packer.heartbeat_encode(0, 0, 0, 0, 0))
