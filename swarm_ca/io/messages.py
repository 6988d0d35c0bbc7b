"""Bus messages: tagged msgspec Structs as msgpack; WGS-84 deg, MSL m, NED m/s, UTC ns stamps.

Rules
-----
1. Every message carries the header ``schema``, ``sender_id``, ``seq``, ``stamp_ns`` and
   ``session``. An :class:`Encoder` fills in all but ``stamp_ns`` (the publisher's time of
   validity); the header defaults are "unstamped" sentinels that no receiver accepts.
2. ``decode`` is the only way bytes from the bus become a message. It either returns a fully
   validated message or raises :class:`Rejected` with exactly one :class:`Reason`, checked in
   this order: ``malformed`` (not msgpack, wrong types, missing fields), ``schema`` (unknown
   version), ``wrong_kind`` (the ``kind`` tag is not the key's category), ``non_finite`` (a
   NaN or infinity anywhere), ``range`` (outside the physical limits below), ``key_mismatch``
   (the id in the message is not the id in the key).
3. Integer limits are msgspec ``Meta`` constraints on the types, checked while decoding: an
   integer out of its range is reported as ``range`` before any float is looked at (a
   message with both a NaN and a bad integer is ``range``). Float limits are explicit checks,
   because msgspec fails a NaN against ``ge``/``le`` with the same error as an out-of-range
   value, and a NaN must be reported as ``non_finite``. An unstamped header (rule 1) is
   ``malformed``, checked after ``schema`` and ``wrong_kind``.
4. A track report is valid or rejected as a whole: a sensor bridge that emits one bad track
   is a broken bridge, and the counters must say so.
5. Nothing here reads a clock: :func:`check_time` takes ``now_ns``.
"""

from __future__ import annotations

import math
import operator
import re
import secrets
from collections.abc import Callable, Sequence
from enum import StrEnum
from typing import Annotated, Final, TypeAlias, TypeVar

import msgspec
from msgspec import Meta

from swarm_ca.io.keys import MAX_ENTITY_ID, Category

SCHEMA_VERSION: Final = 1

LAT_LIMIT_DEG: Final = 90.0
LON_LIMIT_DEG: Final = 180.0
ALT_MIN_MSL_M: Final = -1_000.0
ALT_MAX_MSL_M: Final = 20_000.0
MAX_SPEED_MPS: Final = 200.0
# Manned traffic in an ADS-B picture flies faster than any fleet vehicle (jets above FL100 at
# 250 m/s); one such track must not get a whole scan rejected.
MAX_TRACK_SPEED_MPS: Final = 400.0
MAX_RATE_RADPS: Final = 10.0
MAX_ACCEL_MPS2: Final = 50.0
MAX_PITCH_RAD: Final = math.pi / 2.0
MAX_POS_SIGMA_M: Final = 10_000.0
MAX_VEL_SIGMA_MPS: Final = 10_000.0
MAX_TRACKS: Final = 1_024
MAX_CONFLICT_IDS: Final = 256
MAX_NAME_CHARS: Final = 32

_UNSTAMPED: Final = 0

VehicleId: TypeAlias = Annotated[int, Meta(ge=1, le=MAX_ENTITY_ID)]
TrackId: TypeAlias = Annotated[int, Meta(ge=1, le=MAX_ENTITY_ID)]
# msgpack carries at most a uint64, and msgspec only takes bounds that fit an int64: the
# 64-bit fields get a lower bound only.
SeqNo: TypeAlias = Annotated[int, Meta(ge=0)]
StampNs: TypeAlias = Annotated[int, Meta(gt=0)]
SessionNonce: TypeAlias = Annotated[int, Meta(ge=1)]
Sense: TypeAlias = Annotated[int, Meta(ge=-1, le=1)]
Bound: TypeAlias = Annotated[int, Meta(ge=0, le=2)]
Flag: TypeAlias = Annotated[int, Meta(ge=0, le=1)]
IcaoAddress: TypeAlias = Annotated[int, Meta(ge=0, le=0xFFFFFF)]
Name: TypeAlias = Annotated[str, Meta(max_length=MAX_NAME_CHARS)]
Vec3: TypeAlias = tuple[float, float, float]
IdList: TypeAlias = Annotated[tuple[VehicleId, ...], Meta(max_length=MAX_CONFLICT_IDS)]


class Message(msgspec.Struct, frozen=True, kw_only=True, tag_field="kind"):
    """The header every bus message carries (rule 1).

    Attributes
    ----------
    schema : int
        Schema version, :data:`SCHEMA_VERSION`.
    sender_id : int
        Id of the publisher, uint32 in ``1 .. 2**32 - 1``.
    seq : int
        Per-sender sequence number, ``>= 0``.
    stamp_ns : int
        UTC time of validity of the content, integer nanoseconds.
    session : int
        Random 64-bit nonce the publisher drew at start; two values for one key at once mean
        two publishers claim one id.
    """

    schema: int = _UNSTAMPED
    sender_id: VehicleId = _UNSTAMPED
    seq: SeqNo = -1
    stamp_ns: StampNs
    session: SessionNonce = _UNSTAMPED


class VehicleState(Message, frozen=True, kw_only=True, tag="state"):
    """One fleet vehicle's kinematic state, as its autopilot reports it.

    Attributes
    ----------
    vehicle_id : int
        The vehicle, equal to ``sender_id`` and to the key's id.
    lat_deg, lon_deg : float
        WGS-84 geodetic latitude and longitude, degrees.
    alt_msl_m : float
        Altitude above mean sea level (as MAVLink reports it), metres.
    vel_ned_mps : tuple of 3 float
        Ground velocity, NED, m/s.
    accel_mps2 : float
        Along-track acceleration, m/s^2.
    course_rate_radps, fpa_rate_radps : float
        Rates of course (counter-clockwise positive) and flight-path angle (up positive), rad/s.
    mode : str
        Autopilot mode name.
    in_avoidance : bool
        Whether the vehicle is currently flying an avoidance manoeuvre.
    """

    vehicle_id: VehicleId
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: Vec3
    accel_mps2: float = 0.0
    course_rate_radps: float = 0.0
    fpa_rate_radps: float = 0.0
    mode: Name = ""
    in_avoidance: bool = False


class Track(msgspec.Struct, frozen=True, kw_only=True):
    """One sensed aircraft in a :class:`TrackReport` (untagged: it only travels inside one).

    Attributes
    ----------
    track_id : int
        The sensor's id for this track, uint32 in ``1 .. 2**32 - 1``.
    lat_deg, lon_deg, alt_msl_m, vel_ned_mps
        As in :class:`VehicleState`.
    pos_sigma_h_m, pos_sigma_v_m : float
        1-sigma horizontal / vertical position uncertainty, metres, ``>= 0``.
    vel_sigma_h_mps, vel_sigma_v_mps : float
        1-sigma horizontal / vertical velocity uncertainty, m/s, ``>= 0``.
    t_valid_ns : int
        UTC time of validity of this track, ns.
    source : str
        ``"adsb"``, ``"remote_id"``, ``"radar"``, ``"sim"``, ...
    icao_address : int or None
        24-bit ICAO address when the source reports one.
    vehicle_id_hint : int or None
        The fleet vehicle this track is, when the source knows it (e.g. its own ADS-B echo).
    """

    track_id: TrackId
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: Vec3
    pos_sigma_h_m: float
    pos_sigma_v_m: float
    vel_sigma_h_mps: float
    vel_sigma_v_mps: float
    t_valid_ns: StampNs
    source: Annotated[str, Meta(min_length=1, max_length=MAX_NAME_CHARS)]
    icao_address: IcaoAddress | None = None
    vehicle_id_hint: VehicleId | None = None


class TrackReport(Message, frozen=True, kw_only=True, tag="track"):
    """All tracks of one sensor scan; ``sensor_id`` equals ``sender_id`` and the key's id."""

    sensor_id: VehicleId
    tracks: Annotated[tuple[Track, ...], Meta(max_length=MAX_TRACKS)] = ()


class Intent(Message, frozen=True, kw_only=True, tag="intent"):
    """A decentralised agent's avoidance decision, for coordination by id order.

    Attributes
    ----------
    vehicle_id : int
        The agent's vehicle, equal to ``sender_id`` and to the key's id.
    in_conflict : bool
        Whether the vehicle's velocity lies inside an aggregate cone.
    conflict_vehicle_ids, conflict_track_ids : tuple of int
        Fleet vehicles and sensor tracks it is in conflict with.
    sense : int
        Chosen vertical sense: -1 down, 0 none, +1 up.
    bound_h, bound_v : int
        Latched guidance bound in the horizontal / vertical plane (0 none, 1, 2).
    violation, evasion_h, evasion_v : int
        The thesis's persistent flags (0/1).
    following_gcs : bool
        Whether the agent is flying the ground station's commands rather than its own.
    """

    vehicle_id: VehicleId
    in_conflict: bool
    conflict_vehicle_ids: IdList
    conflict_track_ids: IdList
    sense: Sense
    bound_h: Bound
    bound_v: Bound
    violation: Flag
    evasion_h: Flag
    evasion_v: Flag
    following_gcs: bool = False


class Command(Message, frozen=True, kw_only=True, tag="cmd"):
    """The ground station's command for one vehicle; ``sender_id`` is the ground station.

    Attributes
    ----------
    vehicle_id : int
        The commanded vehicle, equal to the key's id.
    valid_until_ns : int
        UTC time after which the command must not be flown, ns.
    in_conflict : bool
        Whether the ground station sees this vehicle in conflict.
    course_rate_radps, fpa_rate_radps : float
        Commanded course rate (counter-clockwise positive) and flight-path-angle rate, rad/s.
    accel_mps2 : float
        Commanded along-track acceleration, m/s^2.
    heading_rate_cmd_radps, pitch_cmd_rad, speed_cmd_mps : float
        The thesis's Kestrel triple: turn rate, pitch, airspeed.
    vel_setpoint_ned_mps : tuple of 3 float
        Velocity setpoint for autopilots that take one (PX4 offboard), NED, m/s.
    sense, bound_h, bound_v, violation, evasion_h, evasion_v : int
        The aircraft's avoidance memory, as in :class:`Intent`, so an agent can take over
        without a jump.
    """

    vehicle_id: VehicleId
    valid_until_ns: StampNs
    in_conflict: bool
    course_rate_radps: float
    fpa_rate_radps: float
    accel_mps2: float
    heading_rate_cmd_radps: float
    pitch_cmd_rad: float
    speed_cmd_mps: float
    vel_setpoint_ned_mps: Vec3
    sense: Sense
    bound_h: Bound
    bound_v: Bound
    violation: Flag
    evasion_h: Flag
    evasion_v: Flag


AnyMessage: TypeAlias = VehicleState | TrackReport | Intent | Command
M = TypeVar("M", bound=Message)

MESSAGE_TYPES: Final[dict[Category, type[AnyMessage]]] = {
    Category.STATE: VehicleState,
    Category.TRACK: TrackReport,
    Category.INTENT: Intent,
    Category.CMD: Command,
}


class Reason(StrEnum):
    """Why an input was not used; the keys of every rejection counter."""

    MALFORMED = "malformed"
    SCHEMA = "schema"
    WRONG_KIND = "wrong_kind"
    NON_FINITE = "non_finite"
    RANGE = "range"
    KEY_MISMATCH = "key_mismatch"
    STALE = "stale"
    FUTURE = "future"
    BAD_KEY = "bad_key"


class Rejected(Exception):  # noqa: N818 -- an outcome the receiver counts, not a failure
    """An input that failed validation: one :class:`Reason` and a human-readable detail."""

    def __init__(self, reason: Reason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


class TimeLimits(msgspec.Struct, frozen=True, kw_only=True):
    """How old, and how far in the future, a receiver accepts an input's ``stamp_ns``."""

    max_age_ns: int = 1_000_000_000
    max_future_ns: int = 250_000_000


# ------------------------------------------------------------------------------------- decoding

# One decoder over the tagged union: the tag is then required, and a message of another kind
# decodes into its own type, which is how ``wrong_kind`` is told from ``malformed``.
_DECODER: Final = msgspec.msgpack.Decoder(AnyMessage)


class _Envelope(msgspec.Struct):
    """The two header fields read again, only to classify a payload that failed to decode."""

    kind: str = ""
    schema: int = _UNSTAMPED


_ENVELOPE_DECODER: Final = msgspec.msgpack.Decoder(_Envelope)


class _Session(msgspec.Struct):
    session: int = _UNSTAMPED


_SESSION_DECODER: Final = msgspec.msgpack.Decoder(_Session)


def session_of(payload: bytes | bytearray | memoryview) -> int | None:
    """The ``session`` nonce of a payload without decoding the rest; None if unreadable.

    Nothing is validated: only :func:`decode` makes a message of bytes.
    """
    try:
        return _SESSION_DECODER.decode(payload).session
    except msgspec.MsgspecError:
        return None


_KNOWN_KINDS: Final = frozenset(c.value for c in MESSAGE_TYPES)
# msgspec words a violated Meta constraint "Expected `int` >= 1" or "... of length <= 256";
# a wrong type reads "Expected `int`, got `str`" and a bad shape "of length 3, got 2".
_CONSTRAINT_ERROR: Final = re.compile(r"Expected `\w+` (?:>=|<=|>|<|of length [<>]=) ")

# (field, low, high) for scalar floats; (field, max norm) for 3-vectors.
_Scalars: TypeAlias = tuple[tuple[str, float, float], ...]
_Vectors: TypeAlias = tuple[tuple[str, float], ...]
_POSITION: Final[_Scalars] = (
    ("lat_deg", -LAT_LIMIT_DEG, LAT_LIMIT_DEG),
    ("lon_deg", -LON_LIMIT_DEG, LON_LIMIT_DEG),
    ("alt_msl_m", ALT_MIN_MSL_M, ALT_MAX_MSL_M),
)
_RATES: Final[_Scalars] = (
    ("accel_mps2", -MAX_ACCEL_MPS2, MAX_ACCEL_MPS2),
    ("course_rate_radps", -MAX_RATE_RADPS, MAX_RATE_RADPS),
    ("fpa_rate_radps", -MAX_RATE_RADPS, MAX_RATE_RADPS),
)
_LIMITS: Final[dict[type[msgspec.Struct], tuple[_Scalars, _Vectors]]] = {
    VehicleState: (_POSITION + _RATES, (("vel_ned_mps", MAX_SPEED_MPS),)),
    Track: (
        (
            *_POSITION,
            ("pos_sigma_h_m", 0.0, MAX_POS_SIGMA_M),
            ("pos_sigma_v_m", 0.0, MAX_POS_SIGMA_M),
            ("vel_sigma_h_mps", 0.0, MAX_VEL_SIGMA_MPS),
            ("vel_sigma_v_mps", 0.0, MAX_VEL_SIGMA_MPS),
        ),
        (("vel_ned_mps", MAX_TRACK_SPEED_MPS),),
    ),
    TrackReport: ((), ()),
    Intent: ((), ()),
    Command: (
        (
            *_RATES,
            ("heading_rate_cmd_radps", -MAX_RATE_RADPS, MAX_RATE_RADPS),
            ("pitch_cmd_rad", -MAX_PITCH_RAD, MAX_PITCH_RAD),
            ("speed_cmd_mps", 0.0, MAX_SPEED_MPS),
        ),
        (("vel_setpoint_ned_mps", MAX_SPEED_MPS),),
    ),
}


def decode(
    payload: bytes | bytearray | memoryview, *, category: Category, key_id: int
) -> AnyMessage:
    """Decode and validate one payload received on the key ``{category}/{key_id}``.

    Parameters
    ----------
    payload : bytes-like
        The sample's payload, msgpack.
    category : Category
        The key's category; the message's ``kind`` must equal it.
    key_id : int
        The key's id; the sender (or, for a command, the commanded vehicle) must equal it.

    Returns
    -------
    VehicleState or TrackReport or Intent or Command
        The validated message.

    Raises
    ------
    Rejected
        With the first reason of rule 2 that applies. No other exception escapes.
    """
    try:
        message = _DECODER.decode(payload)
    except msgspec.ValidationError as err:
        raise _classify(payload, err, category) from None
    except msgspec.DecodeError as err:
        raise Rejected(Reason.MALFORMED, str(err)) from None
    validate(message, category=category, key_id=key_id)
    return message


def validate(message: AnyMessage, *, category: Category, key_id: int) -> None:
    """Apply the checks of rule 2 that follow decoding; raise :class:`Rejected` on failure.

    A publisher can call this on what it is about to send; ``decode`` calls it on what it got.
    """
    if message.schema != SCHEMA_VERSION:
        raise Rejected(Reason.SCHEMA, f"schema {message.schema}, expected {SCHEMA_VERSION}")
    expected = MESSAGE_TYPES.get(category)
    if type(message) is not expected:
        kind = type(message).__struct_config__.tag
        raise Rejected(Reason.WRONG_KIND, f"kind {kind!r} on a {category.value!r} key")
    if message.sender_id == _UNSTAMPED or message.session == _UNSTAMPED or message.seq < 0:
        raise Rejected(Reason.MALFORMED, "header not stamped (sender_id, seq or session missing)")
    _check_floats(message)
    _check_ids(message, key_id=key_id)


def _classify(
    payload: bytes | bytearray | memoryview, err: msgspec.ValidationError, category: Category
) -> Rejected:
    """The reason for a payload that msgpack-decoded but failed the typed decode."""
    try:
        envelope = _ENVELOPE_DECODER.decode(payload)
    except msgspec.MsgspecError:
        return Rejected(Reason.MALFORMED, str(err))
    if envelope.schema != SCHEMA_VERSION:
        return Rejected(Reason.SCHEMA, f"schema {envelope.schema}, expected {SCHEMA_VERSION}")
    if envelope.kind in _KNOWN_KINDS and envelope.kind != category.value:
        return Rejected(Reason.WRONG_KIND, f"kind {envelope.kind!r} on a {category.value!r} key")
    if _CONSTRAINT_ERROR.match(str(err)):
        return Rejected(Reason.RANGE, str(err))
    return Rejected(Reason.MALFORMED, str(err))


_FastChecks: TypeAlias = tuple[
    Callable[[object], tuple[float, ...]],
    tuple[tuple[float, float], ...],
    tuple[str, ...],
    tuple[float, ...],
]


def _fast_checks(kind: type[msgspec.Struct]) -> _FastChecks:
    scalars, vectors = _LIMITS[kind]
    names = tuple(name for name, _, _ in scalars)

    def values(part: object) -> tuple[float, ...]:
        return tuple(getattr(part, name) for name in names)

    getter: Callable[[object], tuple[float, ...]] = values
    if len(names) > 1:
        getter = operator.attrgetter(*names)
    return (
        getter,
        tuple((low, high) for _, low, high in scalars),
        tuple(name for name, _ in vectors),
        tuple(limit for _, limit in vectors),
    )


_FAST: Final = {kind: _fast_checks(kind) for kind in _LIMITS}


def _floats_within(part: msgspec.Struct) -> bool:
    """Whether every float of ``part`` is within its limits (False for NaN: no comparison holds)."""
    getter, bounds, vectors, limits = _FAST[type(part)]
    for value, (low, high) in zip(getter(part), bounds, strict=True):
        if not low <= value <= high:
            return False
    for name, limit in zip(vectors, limits, strict=True):
        if not math.hypot(*getattr(part, name)) <= limit:
            return False
    return True


def _check_floats(message: AnyMessage) -> None:
    """Every float finite first (over the whole message), then every float within its limits.

    The common case (everything valid) is one pass of comparisons; only a message that fails
    it is looked at again, field by field, for the reason in the order of rule 2.
    """
    parts: Sequence[msgspec.Struct] = (
        (message, *message.tracks) if isinstance(message, TrackReport) else (message,)
    )
    if not all(_floats_within(part) for part in parts):
        _float_reason(message, parts)
    if isinstance(message, Command) and message.valid_until_ns < message.stamp_ns:
        raise Rejected(Reason.RANGE, "valid_until_ns is before stamp_ns")


def _float_reason(message: AnyMessage, parts: Sequence[msgspec.Struct]) -> None:
    """Raise for the first float out of rule 2: non-finite ones first, then out of range."""
    for part in parts:
        scalars, vectors = _LIMITS[type(part)]
        for name, _, _ in scalars:
            if not math.isfinite(getattr(part, name)):
                raise Rejected(Reason.NON_FINITE, f"{_where(message, part)}{name} is not finite")
        for name, _ in vectors:
            if not all(math.isfinite(c) for c in getattr(part, name)):
                raise Rejected(Reason.NON_FINITE, f"{_where(message, part)}{name} is not finite")
    for part in parts:
        scalars, vectors = _LIMITS[type(part)]
        for name, low, high in scalars:
            value = getattr(part, name)
            if not low <= value <= high:
                raise Rejected(
                    Reason.RANGE, f"{_where(message, part)}{name}={value!r} not in [{low}, {high}]"
                )
        for name, limit in vectors:
            norm = math.hypot(*getattr(part, name))
            if norm > limit:
                raise Rejected(
                    Reason.RANGE, f"{_where(message, part)}|{name}|={norm:.1f} > {limit}"
                )


def _where(message: AnyMessage, part: msgspec.Struct) -> str:
    if isinstance(message, TrackReport) and isinstance(part, Track):
        return f"track {part.track_id}: "
    return ""


def _check_ids(message: AnyMessage, *, key_id: int) -> None:
    if isinstance(message, Command):
        # The ground station sends every vehicle's commands: the key names the commanded one.
        if message.vehicle_id != key_id:
            raise Rejected(
                Reason.KEY_MISMATCH, f"command for vehicle {message.vehicle_id} on key id {key_id}"
            )
        return
    own_id = message.sensor_id if isinstance(message, TrackReport) else message.vehicle_id
    if message.sender_id != key_id:
        raise Rejected(Reason.KEY_MISMATCH, f"sender_id {message.sender_id} on key id {key_id}")
    if own_id != message.sender_id:
        raise Rejected(
            Reason.KEY_MISMATCH, f"message names id {own_id} but sender_id is {message.sender_id}"
        )


def check_time(message: AnyMessage, *, now_ns: int, limits: TimeLimits) -> int:
    """Check a validated message's age at ``now_ns``; return the age in ns.

    For a track report this judges the scan's ``stamp_ns``; each track's own ``t_valid_ns``
    is for the consumer to judge when it propagates the track.

    Raises
    ------
    Rejected
        ``stale`` when older than ``limits.max_age_ns`` (or, for a command, past its
        ``valid_until_ns``); ``future`` when stamped more than ``limits.max_future_ns`` ahead
        of ``now_ns`` (clock skew or a bad clock at the sender).
    """
    age_ns = now_ns - message.stamp_ns
    if age_ns > limits.max_age_ns:
        raise Rejected(
            Reason.STALE, f"age {age_ns / 1e6:.0f} ms > {limits.max_age_ns / 1e6:.0f} ms"
        )
    if -age_ns > limits.max_future_ns:
        raise Rejected(
            Reason.FUTURE, f"{-age_ns / 1e6:.0f} ms ahead > {limits.max_future_ns / 1e6:.0f} ms"
        )
    if isinstance(message, Command) and now_ns > message.valid_until_ns:
        raise Rejected(Reason.STALE, "command past valid_until_ns")
    return age_ns


# ------------------------------------------------------------------------------------- encoding


def new_session_nonce() -> int:
    """A random non-zero 64-bit session nonce (rule 1)."""
    return secrets.randbelow(2**64 - 1) + 1


class Encoder:
    """Stamps and encodes the messages of one publisher.

    Holds the publisher's ``sender_id``, its session nonce and its sequence counter; every
    message it stamps gets the next ``seq``. One ``Encoder`` per sender, used from one thread.

    Parameters
    ----------
    sender_id : int
        The publisher's id, ``1 .. 2**32 - 1``.
    session : int, optional
        The session nonce; a fresh random one (:func:`new_session_nonce`) by default.
    """

    def __init__(self, *, sender_id: int, session: int | None = None) -> None:
        if not 1 <= sender_id <= MAX_ENTITY_ID:
            raise ValueError(f"sender_id must be in 1..{MAX_ENTITY_ID}, got {sender_id}")
        nonce = new_session_nonce() if session is None else session
        if not 1 <= nonce <= 2**64 - 1:
            raise ValueError(f"session nonce must be in 1..2**64-1, got {nonce}")
        self._sender_id = sender_id
        self._session = nonce
        self._next_seq = 0
        self._encoder = msgspec.msgpack.Encoder()

    @property
    def sender_id(self) -> int:
        """The id stamped on every message."""
        return self._sender_id

    @property
    def session(self) -> int:
        """The session nonce stamped on every message."""
        return self._session

    @property
    def next_seq(self) -> int:
        """The sequence number the next message will carry."""
        return self._next_seq

    def take_seqs(self, count: int) -> int:
        """Reserve ``count`` sequence numbers; returns the first.

        For a publisher that builds its messages with the header directly (a ground station
        stamping a thousand commands a tick) instead of through :meth:`stamp`.
        """
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count}")
        first = self._next_seq
        self._next_seq += count
        return first

    def stamp(self, message: M) -> M:
        """``message`` with this publisher's header (schema, sender, next seq, session)."""
        stamped = msgspec.structs.replace(
            message,
            schema=SCHEMA_VERSION,
            sender_id=self._sender_id,
            seq=self._next_seq,
            session=self._session,
        )
        self._next_seq += 1
        return stamped

    def encode(self, message: AnyMessage) -> bytes:
        """Stamp ``message`` and encode it as msgpack."""
        return self._encoder.encode(self.stamp(message))
