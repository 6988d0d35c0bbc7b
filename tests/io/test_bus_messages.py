from __future__ import annotations

import math
from typing import Any

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st
from io_factories import EXAMPLES, GCS_ID, T0_NS, pack, raw

from swarm_ca.io.keys import MAX_ENTITY_ID, Category
from swarm_ca.io.messages import (
    MAX_CONFLICT_IDS,
    MAX_TRACKS,
    SCHEMA_VERSION,
    AnyMessage,
    Command,
    Encoder,
    Intent,
    Reason,
    Rejected,
    TimeLimits,
    Track,
    TrackReport,
    VehicleState,
    check_time,
    decode,
    session_of,
    validate,
)

# ----------------------------------------------------------------------------- strategies

ids = st.integers(min_value=1, max_value=MAX_ENTITY_ID)
stamps = st.integers(min_value=1, max_value=2**63 - 1)
component = st.floats(min_value=-115.0, max_value=115.0)  # |v| <= 115 * sqrt(3) < 200
vec3 = st.tuples(component, component, component)
rates = st.floats(min_value=-10.0, max_value=10.0)
sigmas = st.floats(min_value=0.0, max_value=10_000.0)
lat = st.floats(min_value=-90.0, max_value=90.0)
lon = st.floats(min_value=-180.0, max_value=180.0)
alt = st.floats(min_value=-1_000.0, max_value=20_000.0)
accel = st.floats(min_value=-50.0, max_value=50.0)
names = st.text(max_size=32)
id_lists = st.lists(ids, max_size=8).map(tuple)
senses = st.integers(min_value=-1, max_value=1)
bounds = st.integers(min_value=0, max_value=2)
flags = st.integers(min_value=0, max_value=1)


@st.composite
def states(draw: st.DrawFn) -> tuple[VehicleState, int]:
    vehicle_id = draw(ids)
    message = VehicleState(
        stamp_ns=draw(stamps),
        vehicle_id=vehicle_id,
        lat_deg=draw(lat),
        lon_deg=draw(lon),
        alt_msl_m=draw(alt),
        vel_ned_mps=draw(vec3),
        accel_mps2=draw(accel),
        course_rate_radps=draw(rates),
        fpa_rate_radps=draw(rates),
        mode=draw(names),
        in_avoidance=draw(st.booleans()),
    )
    return message, vehicle_id


tracks = st.builds(
    Track,
    track_id=ids,
    lat_deg=lat,
    lon_deg=lon,
    alt_msl_m=alt,
    vel_ned_mps=vec3,
    pos_sigma_h_m=sigmas,
    pos_sigma_v_m=sigmas,
    vel_sigma_h_mps=sigmas,
    vel_sigma_v_mps=sigmas,
    t_valid_ns=stamps,
    source=st.text(min_size=1, max_size=32),
    icao_address=st.none() | st.integers(min_value=0, max_value=0xFFFFFF),
    vehicle_id_hint=st.none() | ids,
)


@st.composite
def reports(draw: st.DrawFn) -> tuple[TrackReport, int]:
    sensor_id = draw(ids)
    message = TrackReport(
        stamp_ns=draw(stamps),
        sensor_id=sensor_id,
        tracks=tuple(draw(st.lists(tracks, max_size=5))),
    )
    return message, sensor_id


@st.composite
def intents(draw: st.DrawFn) -> tuple[Intent, int]:
    vehicle_id = draw(ids)
    message = Intent(
        stamp_ns=draw(stamps),
        vehicle_id=vehicle_id,
        in_conflict=draw(st.booleans()),
        conflict_vehicle_ids=draw(id_lists),
        conflict_track_ids=draw(id_lists),
        sense=draw(senses),
        bound_h=draw(bounds),
        bound_v=draw(bounds),
        violation=draw(flags),
        evasion_h=draw(flags),
        evasion_v=draw(flags),
        following_gcs=draw(st.booleans()),
    )
    return message, vehicle_id


@st.composite
def commands(draw: st.DrawFn) -> tuple[Command, int]:
    stamp_ns = draw(st.integers(min_value=1, max_value=2**62))
    message = Command(
        stamp_ns=stamp_ns,
        vehicle_id=draw(ids),
        valid_until_ns=stamp_ns + draw(st.integers(min_value=0, max_value=10**10)),
        in_conflict=draw(st.booleans()),
        course_rate_radps=draw(rates),
        fpa_rate_radps=draw(rates),
        accel_mps2=draw(accel),
        heading_rate_cmd_radps=draw(rates),
        pitch_cmd_rad=draw(st.floats(min_value=-1.5, max_value=1.5)),
        speed_cmd_mps=draw(st.floats(min_value=0.0, max_value=200.0)),
        vel_setpoint_ned_mps=draw(vec3),
        sense=draw(senses),
        bound_h=draw(bounds),
        bound_v=draw(bounds),
        violation=draw(flags),
        evasion_h=draw(flags),
        evasion_v=draw(flags),
    )
    return message, draw(ids)  # the ground station's id: anything but the vehicle's is fine


CATEGORY_OF = {
    VehicleState: Category.STATE,
    TrackReport: Category.TRACK,
    Intent: Category.INTENT,
    Command: Category.CMD,
}


def key_id_of(message: AnyMessage) -> int:
    match message:
        case VehicleState(vehicle_id=i) | Intent(vehicle_id=i) | Command(vehicle_id=i):
            return i
        case TrackReport(sensor_id=i):
            return i
    raise AssertionError(message)


# ----------------------------------------------------------------------------- round trip


@given(st.one_of(states(), reports(), intents(), commands()), st.integers(0, 2**64 - 1))
def test_every_valid_message_round_trips(drawn: tuple[AnyMessage, int], session: int) -> None:
    message, sender_id = drawn
    encoder = Encoder(sender_id=sender_id, session=max(session, 1))
    stamped = encoder.stamp(message)
    payload = msgspec.msgpack.encode(stamped)
    decoded = decode(payload, category=CATEGORY_OF[type(message)], key_id=key_id_of(message))
    assert decoded == stamped
    assert type(decoded) is type(message)


def test_encoder_stamps_header_and_counts() -> None:
    encoder = Encoder(sender_id=7, session=42)
    message, _ = EXAMPLES[Category.STATE]
    for seq in range(3):
        decoded = decode(encoder.encode(message), category=Category.STATE, key_id=7)
        assert (decoded.schema, decoded.sender_id, decoded.seq, decoded.session) == (
            SCHEMA_VERSION,
            7,
            seq,
            42,
        )
    assert encoder.next_seq == 3


def test_encoders_draw_distinct_nonzero_sessions() -> None:
    sessions = {Encoder(sender_id=1).session for _ in range(16)}
    assert len(sessions) == 16
    assert all(0 < s < 2**64 for s in sessions)


@pytest.mark.parametrize("sender_id", [0, -1, MAX_ENTITY_ID + 1])
def test_encoder_refuses_invalid_sender(sender_id: int) -> None:
    with pytest.raises(ValueError, match="sender_id"):
        Encoder(sender_id=sender_id)


def test_unstamped_message_is_rejected() -> None:
    message, key_id = EXAMPLES[Category.STATE]
    unstamped = msgspec.structs.replace(message, sender_id=0, session=0, seq=-1)
    with pytest.raises(Rejected) as caught:
        validate(unstamped, category=Category.STATE, key_id=key_id)
    assert caught.value.reason is Reason.MALFORMED


def test_decode_accepts_any_buffer() -> None:
    message, key_id = EXAMPLES[Category.STATE]
    payload = pack(message)
    for buffer in (payload, bytearray(payload), memoryview(payload)):
        assert decode(buffer, category=Category.STATE, key_id=key_id) == message


def test_command_sender_is_the_ground_station() -> None:
    message, key_id = EXAMPLES[Category.CMD]
    assert message.sender_id == GCS_ID != key_id
    assert decode(pack(message), category=Category.CMD, key_id=key_id) == message


# ----------------------------------------------------------------------------- rejections


def build(category: Category, path: str, value: Any = None, *, delete: bool = False) -> bytes:
    """The example of ``category`` with one dotted-path field replaced (or deleted)."""
    root: Any = raw(EXAMPLES[category][0])
    obj = root
    *parents, last = path.split(".")
    for part in parents:
        obj = obj[int(part)] if isinstance(obj, list) else obj[part]
    if isinstance(obj, list):
        obj[int(last)] = value
    elif delete:
        del obj[last]
    else:
        obj[last] = value
    return pack(root)


def reason_of(payload: bytes, category: Category, key_id: int | None = None) -> Reason:
    try:
        decode(
            payload, category=category, key_id=EXAMPLES[category][1] if key_id is None else key_id
        )
    except Rejected as rejected:
        return rejected.reason
    raise AssertionError("accepted")


ALL = list(EXAMPLES)


@pytest.mark.parametrize("category", ALL)
def test_examples_are_valid(category: Category) -> None:
    message, key_id = EXAMPLES[category]
    assert decode(pack(message), category=category, key_id=key_id) == message


MALFORMED_BYTES = [
    b"",
    b"\xc1",
    b"\x00garbage",
    b"\x93\x01\x02\x03",
    pack("hello"),
    pack(None),
    b"\xde\xad\xbe\xef" * 8,
]


@pytest.mark.parametrize("category", ALL)
@pytest.mark.parametrize("payload", MALFORMED_BYTES)
def test_garbage_bytes_are_malformed(category: Category, payload: bytes) -> None:
    assert reason_of(payload, category) is Reason.MALFORMED


@pytest.mark.parametrize("category", ALL)
def test_truncated_payload_is_malformed(category: Category) -> None:
    assert reason_of(pack(EXAMPLES[category][0])[:-3], category) is Reason.MALFORMED


@pytest.mark.parametrize("category", ALL)
@pytest.mark.parametrize(
    ("path", "value", "delete"),
    [
        ("kind", None, True),  # the tag is required
        ("kind", "position", False),
        ("kind", 3, False),
        ("session", None, True),  # an unstamped header
        ("sender_id", None, True),
        ("seq", None, True),
        ("stamp_ns", None, True),
        ("stamp_ns", "now", False),
        ("stamp_ns", 1.5, False),
        ("schema", "1", False),
    ],
)
def test_bad_header_is_malformed(category: Category, path: str, value: Any, delete: bool) -> None:
    assert reason_of(build(category, path, value, delete=delete), category) is Reason.MALFORMED


BODY_TYPE_ERRORS = [
    (Category.STATE, "lat_deg", "north"),
    (Category.STATE, "vel_ned_mps", [1.0, 2.0]),
    (Category.STATE, "in_avoidance", 1),
    (Category.STATE, "mode", 5),
    (Category.STATE, "vehicle_id", None),
    (Category.TRACK, "tracks", "none"),
    (Category.TRACK, "tracks.0.source", None),
    (Category.TRACK, "tracks.0.vel_ned_mps", [1.0, 2.0, 3.0, 4.0]),
    (Category.INTENT, "sense", "up"),
    (Category.INTENT, "sense", math.nan),  # intents carry no floats: a NaN is a wrong type
    (Category.INTENT, "in_conflict", "yes"),
    (Category.INTENT, "conflict_vehicle_ids", [1.5]),
    (Category.CMD, "valid_until_ns", "later"),
    (Category.CMD, "vel_setpoint_ned_mps", None),
    (Category.CMD, "violation", True),
]


@pytest.mark.parametrize(("category", "path", "value"), BODY_TYPE_ERRORS)
def test_wrong_body_types_are_malformed(category: Category, path: str, value: Any) -> None:
    assert reason_of(build(category, path, value), category) is Reason.MALFORMED


REQUIRED = {
    Category.STATE: ["vehicle_id", "lat_deg", "vel_ned_mps"],
    Category.TRACK: ["sensor_id", "tracks.0.track_id", "tracks.0.t_valid_ns"],
    Category.INTENT: ["vehicle_id", "in_conflict", "sense"],
    Category.CMD: ["vehicle_id", "valid_until_ns", "speed_cmd_mps"],
}


@pytest.mark.parametrize(
    ("category", "path"), [(c, p) for c, paths in REQUIRED.items() for p in paths]
)
def test_missing_required_field_is_malformed(category: Category, path: str) -> None:
    assert reason_of(build(category, path, delete=True), category) is Reason.MALFORMED


@pytest.mark.parametrize("category", ALL)
@pytest.mark.parametrize("schema", [0, 2, 99, -1])
def test_unknown_schema_version(category: Category, schema: int) -> None:
    assert reason_of(build(category, "schema", schema), category) is Reason.SCHEMA


@pytest.mark.parametrize("category", ALL)
def test_missing_schema_is_unknown_schema(category: Category) -> None:
    assert reason_of(build(category, "schema", delete=True), category) is Reason.SCHEMA


@pytest.mark.parametrize("category", ALL)
def test_future_schema_with_another_layout_is_schema_not_malformed(category: Category) -> None:
    payload = pack({"kind": category.value, "schema": 2, "entirely": ["new", "layout"]})
    assert reason_of(payload, category) is Reason.SCHEMA


@pytest.mark.parametrize(
    ("key_category", "message_category"), [(k, m) for k in ALL for m in ALL if k is not m]
)
def test_kind_must_match_the_key_category(
    key_category: Category, message_category: Category
) -> None:
    message, key_id = EXAMPLES[message_category]
    assert reason_of(pack(message), key_category, key_id) is Reason.WRONG_KIND


@pytest.mark.parametrize("key_category", ALL)
def test_wrong_kind_wins_over_a_bad_body(key_category: Category) -> None:
    other = next(c for c in ALL if c is not key_category)
    payload = build(other, "stamp_ns", 0)
    assert reason_of(payload, key_category) is Reason.WRONG_KIND


FLOAT_FIELDS = {
    Category.STATE: [
        "lat_deg",
        "lon_deg",
        "alt_msl_m",
        "vel_ned_mps.0",
        "vel_ned_mps.1",
        "vel_ned_mps.2",
        "accel_mps2",
        "course_rate_radps",
        "fpa_rate_radps",
    ],
    Category.TRACK: [
        f"tracks.1.{f}"
        for f in (
            "lat_deg",
            "lon_deg",
            "alt_msl_m",
            "vel_ned_mps.0",
            "vel_ned_mps.2",
            "pos_sigma_h_m",
            "pos_sigma_v_m",
            "vel_sigma_h_mps",
            "vel_sigma_v_mps",
        )
    ],
    Category.INTENT: [],  # no floats: see BODY_TYPE_ERRORS
    Category.CMD: [
        "course_rate_radps",
        "fpa_rate_radps",
        "accel_mps2",
        "heading_rate_cmd_radps",
        "pitch_cmd_rad",
        "speed_cmd_mps",
        "vel_setpoint_ned_mps.0",
        "vel_setpoint_ned_mps.1",
        "vel_setpoint_ned_mps.2",
    ],
}


@pytest.mark.parametrize(
    ("category", "path"), [(c, p) for c, paths in FLOAT_FIELDS.items() for p in paths]
)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_floats(category: Category, path: str, value: float) -> None:
    assert reason_of(build(category, path, value), category) is Reason.NON_FINITE


def test_non_finite_wins_over_range_anywhere_in_a_report() -> None:
    root = raw(EXAMPLES[Category.TRACK][0])
    root["tracks"][0]["lat_deg"] = 95.0
    root["tracks"][1]["lon_deg"] = math.nan
    assert reason_of(pack(root), Category.TRACK) is Reason.NON_FINITE


HEADER_RANGE = [
    ("sender_id", 0),
    ("sender_id", MAX_ENTITY_ID + 1),
    ("seq", -1),
    ("stamp_ns", 0),
    ("stamp_ns", -5),
    ("session", 0),
]


@pytest.mark.parametrize("category", ALL)
@pytest.mark.parametrize(("path", "value"), HEADER_RANGE)
def test_header_out_of_range(category: Category, path: str, value: int) -> None:
    assert reason_of(build(category, path, value), category) is Reason.RANGE


BODY_RANGE = [
    (Category.STATE, "lat_deg", 90.01),
    (Category.STATE, "lat_deg", -90.01),
    (Category.STATE, "lon_deg", 180.01),
    (Category.STATE, "lon_deg", -180.01),
    (Category.STATE, "alt_msl_m", -1000.1),
    (Category.STATE, "alt_msl_m", 20000.1),
    (Category.STATE, "vel_ned_mps", [201.0, 0.0, 0.0]),
    (Category.STATE, "vel_ned_mps", [0.0, 0.0, -201.0]),
    (Category.STATE, "vel_ned_mps", [150.0, 150.0, 0.0]),  # each component fine, |v| not
    (Category.STATE, "accel_mps2", 50.1),
    (Category.STATE, "course_rate_radps", 10.1),
    (Category.STATE, "fpa_rate_radps", -10.1),
    (Category.STATE, "mode", "M" * 33),
    (Category.STATE, "vehicle_id", 0),
    (Category.TRACK, "sensor_id", MAX_ENTITY_ID + 1),
    (Category.TRACK, "tracks.0.lat_deg", 91.0),
    (Category.TRACK, "tracks.0.alt_msl_m", 25000.0),
    (Category.TRACK, "tracks.0.vel_ned_mps", [401.0, 0.0, 0.0]),
    (Category.TRACK, "tracks.0.pos_sigma_h_m", -0.1),
    (Category.TRACK, "tracks.0.pos_sigma_v_m", 10000.1),
    (Category.TRACK, "tracks.0.vel_sigma_h_mps", -1.0),
    (Category.TRACK, "tracks.0.vel_sigma_v_mps", 10001.0),
    (Category.TRACK, "tracks.0.track_id", 0),
    (Category.TRACK, "tracks.0.icao_address", 2**24),
    (Category.TRACK, "tracks.0.vehicle_id_hint", 0),
    (Category.TRACK, "tracks.0.t_valid_ns", 0),
    (Category.TRACK, "tracks.0.source", ""),
    (Category.INTENT, "sense", 2),
    (Category.INTENT, "sense", -2),
    (Category.INTENT, "bound_h", 3),
    (Category.INTENT, "bound_v", -1),
    (Category.INTENT, "violation", 2),
    (Category.INTENT, "evasion_h", 2),
    (Category.INTENT, "evasion_v", -1),
    (Category.INTENT, "conflict_vehicle_ids", [0]),
    (Category.INTENT, "conflict_track_ids", [MAX_ENTITY_ID + 1]),
    (Category.INTENT, "conflict_vehicle_ids", list(range(1, MAX_CONFLICT_IDS + 2))),
    (Category.CMD, "course_rate_radps", 11.0),
    (Category.CMD, "fpa_rate_radps", -11.0),
    (Category.CMD, "accel_mps2", -50.5),
    (Category.CMD, "heading_rate_cmd_radps", 10.5),
    (Category.CMD, "pitch_cmd_rad", 1.6),
    (Category.CMD, "speed_cmd_mps", -0.1),
    (Category.CMD, "speed_cmd_mps", 200.1),
    (Category.CMD, "vel_setpoint_ned_mps", [0.0, 201.0, 0.0]),
    (Category.CMD, "valid_until_ns", T0_NS - 1),  # expires before it is valid
    (Category.CMD, "valid_until_ns", 0),
    (Category.CMD, "sense", 2),
    (Category.CMD, "bound_v", 3),
    (Category.CMD, "evasion_v", 2),
]


@pytest.mark.parametrize(("category", "path", "value"), BODY_RANGE)
def test_body_out_of_range(category: Category, path: str, value: Any) -> None:
    assert reason_of(build(category, path, value), category) is Reason.RANGE


def test_too_many_tracks_is_range() -> None:
    root = raw(EXAMPLES[Category.TRACK][0])
    root["tracks"] = [root["tracks"][0]] * (MAX_TRACKS + 1)
    assert reason_of(pack(root), Category.TRACK) is Reason.RANGE


def test_limits_are_inclusive() -> None:
    root = raw(EXAMPLES[Category.STATE][0])
    root.update(lat_deg=-90.0, lon_deg=180.0, alt_msl_m=20_000.0, vel_ned_mps=[200.0, 0.0, 0.0])
    message = decode(pack(root), category=Category.STATE, key_id=7)
    assert isinstance(message, VehicleState)
    assert message.lat_deg == -90.0


KEY_MISMATCH = [
    (Category.STATE, "sender_id", 8, 7),  # (category, field, value, key id)
    (Category.STATE, "vehicle_id", 8, 7),
    (Category.STATE, None, None, 8),
    (Category.TRACK, "sender_id", 101, 100),
    (Category.TRACK, "sensor_id", 101, 100),
    (Category.TRACK, None, None, 101),
    (Category.INTENT, "sender_id", 8, 7),
    (Category.INTENT, "vehicle_id", 8, 7),
    (Category.INTENT, None, None, 8),
    (Category.CMD, "vehicle_id", 8, 7),
    (Category.CMD, None, None, 8),
]


@pytest.mark.parametrize(("category", "path", "value", "key_id"), KEY_MISMATCH)
def test_ids_must_match_the_key(
    category: Category, path: str | None, value: int | None, key_id: int
) -> None:
    payload = pack(EXAMPLES[category][0]) if path is None else build(category, path, value)
    assert reason_of(payload, category, key_id) is Reason.KEY_MISMATCH


# ----------------------------------------------------------------------------- fuzzing

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**64 - 1),
    st.floats(),
    st.text(max_size=40),
    st.binary(max_size=40),
    st.lists(st.integers(min_value=-10, max_value=10), max_size=5),
    st.dictionaries(st.text(max_size=5), st.integers(-(2**63), 2**64 - 1), max_size=3),
)


@given(st.one_of(states(), reports(), intents(), commands()), st.integers(1, 2**64 - 1))
def test_session_of_reads_the_nonce_that_decode_would(
    drawn: tuple[AnyMessage, int], session: int
) -> None:
    message, sender_id = drawn
    payload = msgspec.msgpack.encode(Encoder(sender_id=sender_id, session=session).stamp(message))
    assert session_of(payload) == session


@given(payload=st.binary(max_size=300))
def test_session_of_arbitrary_bytes_is_an_int_or_none(payload: bytes) -> None:
    got = session_of(payload)
    assert got is None or isinstance(got, int)


@given(payload=st.binary(max_size=300), category=st.sampled_from(ALL))
def test_arbitrary_bytes_only_ever_raise_rejected(payload: bytes, category: Category) -> None:
    reason = None
    try:
        decode(payload, category=category, key_id=7)
    except Rejected as rejected:
        reason = rejected.reason
    assert reason is None or isinstance(reason, Reason)


@given(category=st.sampled_from(ALL), data=st.data())
def test_any_single_field_change_is_accepted_valid_or_rejected(
    category: Category, data: st.DataObject
) -> None:
    root = raw(EXAMPLES[category][0])
    field = data.draw(st.sampled_from(sorted(root)))
    root[field] = data.draw(junk)
    key_id = EXAMPLES[category][1]
    try:
        message = decode(pack(root), category=category, key_id=key_id)
    except Rejected as rejected:
        reason: Reason | None = rejected.reason
    else:
        reason = None
        validate(message, category=category, key_id=key_id)
    assert reason is None or isinstance(reason, Reason)


# ----------------------------------------------------------------------------- time

LIMITS = TimeLimits(max_age_ns=1_000_000_000, max_future_ns=200_000_000)


@pytest.mark.parametrize(
    ("now_ns", "reason"),
    [
        (T0_NS, None),
        (T0_NS + 1_000_000_000, None),
        (T0_NS + 1_000_000_001, Reason.STALE),
        (T0_NS - 200_000_000, None),
        (T0_NS - 200_000_001, Reason.FUTURE),
    ],
)
def test_check_time(now_ns: int, reason: Reason | None) -> None:
    message, _ = EXAMPLES[Category.STATE]
    if reason is None:
        assert check_time(message, now_ns=now_ns, limits=LIMITS) == now_ns - T0_NS
    else:
        with pytest.raises(Rejected) as caught:
            check_time(message, now_ns=now_ns, limits=LIMITS)
        assert caught.value.reason is reason


def test_command_is_stale_after_valid_until() -> None:
    message, _ = EXAMPLES[Category.CMD]
    assert isinstance(message, Command)
    check_time(message, now_ns=message.valid_until_ns, limits=LIMITS)
    with pytest.raises(Rejected) as caught:
        check_time(message, now_ns=message.valid_until_ns + 1, limits=LIMITS)
    assert caught.value.reason is Reason.STALE
