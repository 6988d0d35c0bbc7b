"""Open Drone ID broadcast messages (ASTM F3411 / ASD-STAN prEN 4709-002), bytes <-> records.

Layouts and encodings are those of opendroneid-core-c (``libopendroneid/opendroneid.h`` and
``opendroneid.c``, commit beb5639): every message is 25 bytes, multi-byte fields little-endian,
bit fields numbered from the least significant bit (the library's packed structs, "LSb first").

==========  ==================================================================================
message     bytes (after byte 0 = message type << 4 | protocol version)
==========  ==================================================================================
Basic ID    1: ID type << 4 | UA type; 2-21: UAS ID (text for serial number / CAA registration,
            NUL padded; 20 raw bytes otherwise); 22-24 reserved
Location    1: status << 4 | reserved << 3 | height type << 2 | E/W direction << 1 | speed
            multiplier; 2: direction (deg, +180 when E/W = 1); 3: horizontal speed (0.25 m/s
            steps, or 63.75 m/s + 0.75 m/s steps with the multiplier); 4: vertical speed int8
            (0.5 m/s); 5-8, 9-12: latitude, longitude int32 (1e-7 deg); 13-14, 15-16, 17-18:
            pressure altitude, geodetic altitude (WGS-84 HAE), height, each uint16
            ``(alt_m + 1000) / 0.5``; 19: vertical << 4 | horizontal accuracy; 20: baro << 4 |
            speed accuracy; 21-22: timestamp uint16 (0.1 s since the full UTC hour); 23:
            timestamp accuracy (low nibble, 0.1 s steps); 24 reserved
Self ID     1: description type; 2-24: description text
System      1: classification type << 2 | operator location type; 2-5, 6-9: operator lat/lon
            int32; 10-11: area count; 12: area radius (10 m); 13-14, 15-16: area ceiling, floor;
            17: EU category << 4 | EU class; 18-19: operator geodetic altitude; 20-23: timestamp
            uint32 (s since 2019-01-01 00:00 UTC); 24 reserved
Operator    1: operator ID type; 2-21: operator ID text; 22-24 reserved
Pack        1: single message size (25); 2: message count (1..9); then the messages
==========  ==================================================================================

Rules
-----
1. :func:`decode_message` decodes exactly as the library's ``decodeOpenDroneID``: values come
   out in its physical units with its "invalid" markers (:data:`INV_DIR` 361,
   :data:`INV_SPEED_H` 255, :data:`INV_SPEED_V` 63, :data:`INV_ALT` -1000,
   :data:`INV_TIMESTAMP` 0xFFFF, latitude = longitude = 0). Judging them is the converter's job
   (:mod:`~swarm_ca.io.tracks.remote_id`).
2. A message that is not 25 bytes raises ``malformed``; message types the library does not
   define (6..14) raise ``unknown_type``. Authentication pages decode to :class:`AuthPage`.
3. A pack is rejected as a whole (``malformed``) when the library would refuse it: a single
   message size other than 25, a count outside 1..9, fewer bytes than the count needs, a nested
   pack or undefined type inside, more than 2 Basic ID, 16 authentication pages, or 1 Location,
   Self ID, System or Operator ID message.
4. The encoders reproduce the library's ``encode*Message`` bit for bit, including its 32-bit
   float arithmetic, rounding and clamping, and refuse (``ValueError``) what it refuses
   (``ODID_FAIL``).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Final, TypeAlias

from swarm_ca.io.tracks.scan import InputRejected, TrackReason

MESSAGE_SIZE: Final = 25
ID_SIZE: Final = 20
STR_SIZE: Final = 23
PACK_MAX_MESSAGES: Final = 9
PACK_HEADER_SIZE: Final = 3
PROTOCOL_VERSION: Final = 2
BASIC_ID_MAX_MESSAGES: Final = 2
AUTH_MAX_PAGES: Final = 16

INV_DIR: Final = 361.0
MAX_DIR: Final = 360.0
INV_SPEED_H: Final = 255.0
MAX_SPEED_H: Final = 254.25
INV_SPEED_V: Final = 63.0
MAX_SPEED_V: Final = 62.0
MIN_SPEED_V: Final = -62.0
INV_ALT: Final = -1000.0
MIN_ALT: Final = -1000.0
MAX_ALT: Final = 31767.5
INV_TIMESTAMP: Final = 0xFFFF
MAX_TIMESTAMP_S: Final = 3600
MAX_AREA_RADIUS_M: Final = 2550

SPEED_STEP_MPS: Final = (0.25, 0.75)
"""Horizontal speed steps without and with the multiplier (``SPEED_DIV``)."""
SPEED_MULT_BASE_MPS: Final = 255 * 0.25
"""The speed the multiplied steps start from, 63.75 m/s."""
_VSPEED_DIV: Final = 0.5
_LATLON_MULT: Final = 10_000_000
_ALT_DIV: Final = 0.5
_ALT_ADDER: Final = 1000.0
_LOCATION: Final = struct.Struct("<BBBBbiiHHHBBHBB")
_SYSTEM: Final = struct.Struct("<BBiiHBHHBHIB")


class MessageType(IntEnum):
    """The high nibble of byte 0 (``ODID_messagetype_t``)."""

    BASIC_ID = 0x0
    LOCATION = 0x1
    AUTH = 0x2
    SELF_ID = 0x3
    SYSTEM = 0x4
    OPERATOR_ID = 0x5
    PACKED = 0xF


class IdType(IntEnum):
    """``ODID_idtype_t``."""

    NONE = 0
    SERIAL_NUMBER = 1
    CAA_REGISTRATION_ID = 2
    UTM_ASSIGNED_UUID = 3
    SPECIFIC_SESSION_ID = 4


class Status(IntEnum):
    """``ODID_status_t``."""

    UNDECLARED = 0
    GROUND = 1
    AIRBORNE = 2
    EMERGENCY = 3
    REMOTE_ID_SYSTEM_FAILURE = 4


_TEXT_ID_TYPES: Final = frozenset({IdType.SERIAL_NUMBER, IdType.CAA_REGISTRATION_ID})


@dataclass(frozen=True, slots=True)
class BasicId:
    """A Basic ID message (``ODID_BasicID_data``).

    ``uas_id`` is the text up to the first NUL for serial numbers and CAA registrations, and
    the 20 raw bytes for the other ID types, as the library decodes them.
    """

    uas_id: bytes
    id_type: int = IdType.SERIAL_NUMBER
    ua_type: int = 0
    protocol_version: int = PROTOCOL_VERSION

    @property
    def uas_id_text(self) -> str:
        """The UAS ID as text: ASCII for text ID types, lower-case hex of the bytes otherwise."""
        if self.id_type in _TEXT_ID_TYPES:
            return self.uas_id.decode("ascii", "replace")
        return self.uas_id.hex()


@dataclass(frozen=True, slots=True)
class Location:
    """A Location/Vector message (``ODID_Location_data``; defaults are its "invalid" markers).

    Attributes
    ----------
    status : int
        :class:`Status`.
    direction_deg : float
        Course over ground, degrees clockwise from true north; :data:`INV_DIR` unknown.
    speed_horizontal_mps : float
        Ground speed, m/s; :data:`INV_SPEED_H` unknown.
    speed_vertical_mps : float
        Vertical speed, m/s, up positive; :data:`INV_SPEED_V` unknown.
    lat_deg, lon_deg : float
        WGS-84 latitude and longitude, degrees; both 0 means unknown.
    alt_pressure_m : float
        Pressure altitude (29.92 inHg / 1013.25 hPa reference), m; :data:`INV_ALT` unknown.
    alt_geodetic_m : float
        Height above the WGS-84 ellipsoid, m; :data:`INV_ALT` unknown.
    height_type : int
        0 height above take-off, 1 above ground.
    height_m : float
        Height of ``height_type``, m; :data:`INV_ALT` unknown.
    horizontal_accuracy, vertical_accuracy, baro_accuracy, speed_accuracy : int
        Accuracy categories (0 unknown).
    timestamp_s : float
        Seconds after the full UTC hour (0.1 s resolution); :data:`INV_TIMESTAMP` unknown.
    timestamp_accuracy : int
        Timestamp accuracy in 0.1 s steps (0 unknown).
    protocol_version : int
        Byte 0's low nibble.
    """

    status: int = Status.UNDECLARED
    direction_deg: float = INV_DIR
    speed_horizontal_mps: float = INV_SPEED_H
    speed_vertical_mps: float = INV_SPEED_V
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_pressure_m: float = INV_ALT
    alt_geodetic_m: float = INV_ALT
    height_type: int = 0
    height_m: float = INV_ALT
    horizontal_accuracy: int = 0
    vertical_accuracy: int = 0
    baro_accuracy: int = 0
    speed_accuracy: int = 0
    timestamp_s: float = float(INV_TIMESTAMP)
    timestamp_accuracy: int = 0
    protocol_version: int = PROTOCOL_VERSION


@dataclass(frozen=True, slots=True)
class AuthPage:
    """An Authentication page: its header; the 23 bytes after it are kept raw."""

    auth_type: int
    data_page: int
    data: bytes
    protocol_version: int = PROTOCOL_VERSION


@dataclass(frozen=True, slots=True)
class SelfId:
    """A Self ID message (``ODID_SelfID_data``)."""

    description: bytes
    desc_type: int = 0
    protocol_version: int = PROTOCOL_VERSION


@dataclass(frozen=True, slots=True)
class SystemInfo:
    """A System message (``ODID_System_data``; deg, m, ``timestamp_s`` since 2019-01-01)."""

    operator_lat_deg: float = 0.0
    operator_lon_deg: float = 0.0
    operator_location_type: int = 0
    classification_type: int = 0
    area_count: int = 1
    area_radius_m: int = 0
    area_ceiling_m: float = INV_ALT
    area_floor_m: float = INV_ALT
    category_eu: int = 0
    class_eu: int = 0
    operator_alt_geodetic_m: float = INV_ALT
    timestamp_s: int = 0
    protocol_version: int = PROTOCOL_VERSION


@dataclass(frozen=True, slots=True)
class OperatorId:
    """An Operator ID message (``ODID_OperatorID_data``)."""

    operator_id: bytes
    operator_id_type: int = 0
    protocol_version: int = PROTOCOL_VERSION


OdidMessage: TypeAlias = BasicId | Location | AuthPage | SelfId | SystemInfo | OperatorId


# ------------------------------------------------------------------------------------ helpers


def _f32(value: float) -> float:
    """``value`` rounded to IEEE single precision, as a C ``float`` holds it."""
    rounded: float = struct.unpack("<f", struct.pack("<f", value))[0]
    return rounded


def _roundf(value: float) -> int:
    """C ``roundf``/``round``: to nearest, halves away from zero (exact for |value| < 2**29)."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def _clamp(value: int, low: int, high: int) -> int:
    """The library's ``intRangeMax``."""
    return low if value < low else high if value > high else value


def _nibble(name: str, value: int, high: int = 15) -> int:
    if not (isinstance(value, int) and 0 <= value <= high):
        raise ValueError(f"{name} must be in 0..{high}, got {value!r}")
    return value


def _header(kind: MessageType, version: int) -> int:
    return kind << 4 | _nibble("protocol_version", version)


def _c_string(raw: bytes, size: int) -> bytes:
    """The library's ``safe_dec_copyfill``: the text up to the first NUL, at most ``size``."""
    return raw[:size].split(b"\x00", 1)[0]


def _strncpy(text: bytes, size: int) -> bytes:
    """C ``strncpy`` into ``size`` bytes: up to the first NUL, then NUL padding."""
    return _c_string(text, size).ljust(size, b"\x00")


# ------------------------------------------------------------------------------------ encoding


def _encode_direction(direction_deg: float) -> tuple[int, int]:
    value = _roundf(direction_deg)
    if value == 360:
        value = 0
    if value < 180:
        return _clamp(value, 0, 255), 0
    return _clamp(value - 180, 0, 255), 1


def _encode_speed_horizontal(speed_mps: float) -> tuple[int, int]:
    if speed_mps <= SPEED_MULT_BASE_MPS:
        return math.trunc(_f32(_f32(speed_mps / SPEED_STEP_MPS[0]) + 0.5)), 0
    scaled = _f32(_f32(speed_mps - SPEED_MULT_BASE_MPS) / SPEED_STEP_MPS[1])
    return _clamp(math.trunc(_f32(scaled + 0.5)), 0, 255), 1


def _encode_speed_vertical(speed_mps: float) -> int:
    return _clamp(math.trunc(_f32(speed_mps / _VSPEED_DIV)), -128, 127)


def _encode_lat_lon(value_deg: float) -> int:
    return _clamp(_roundf(value_deg * _LATLON_MULT), -180 * _LATLON_MULT, 180 * _LATLON_MULT)


def _encode_altitude(alt_m: float) -> int:
    return _clamp(math.trunc(_f32(_f32(alt_m + _ALT_ADDER) / _ALT_DIV)), 0, 0xFFFF)


def _encode_timestamp(seconds: float) -> int:
    if seconds == INV_TIMESTAMP:
        return INV_TIMESTAMP
    return _clamp(_roundf(_f32(seconds * 10.0)), 0, MAX_TIMESTAMP_S * 10)


def encode_basic_id(basic_id: BasicId) -> bytes:
    """The 25 bytes of a Basic ID message (``encodeBasicIDMessage``)."""
    _nibble("id_type", basic_id.id_type)
    _nibble("ua_type", basic_id.ua_type)
    if len(basic_id.uas_id) > ID_SIZE:
        raise ValueError(f"uas_id is at most {ID_SIZE} bytes, got {len(basic_id.uas_id)}")
    if basic_id.id_type in _TEXT_ID_TYPES:
        uas_id = _strncpy(basic_id.uas_id, ID_SIZE)
    else:
        uas_id = basic_id.uas_id.ljust(ID_SIZE, b"\x00")
    return (
        bytes(
            (
                _header(MessageType.BASIC_ID, basic_id.protocol_version),
                basic_id.id_type << 4 | basic_id.ua_type,
            )
        )
        + uas_id
        + bytes(3)
    )


def encode_location(location: Location) -> bytes:
    """The 25 bytes of a Location message (``encodeLocationMessage``; module rule 4)."""
    loc = location
    _nibble("status", loc.status)
    _nibble("height_type", loc.height_type, 1)
    for name in (
        "horizontal_accuracy",
        "vertical_accuracy",
        "baro_accuracy",
        "speed_accuracy",
        "timestamp_accuracy",
    ):
        _nibble(name, getattr(loc, name))
    direction = _f32(loc.direction_deg)
    speed_h = _f32(loc.speed_horizontal_mps)
    speed_v = _f32(loc.speed_vertical_mps)
    alts = (_f32(loc.alt_pressure_m), _f32(loc.alt_geodetic_m), _f32(loc.height_m))
    timestamp = _f32(loc.timestamp_s)
    if not (0.0 <= direction <= MAX_DIR or direction == INV_DIR):
        raise ValueError(f"direction_deg must be in [0, 360] or {INV_DIR}, got {direction}")
    if not (0.0 <= speed_h <= MAX_SPEED_H or speed_h == INV_SPEED_H):
        raise ValueError(
            f"speed_horizontal_mps must be in [0, {MAX_SPEED_H}] or 255, got {speed_h}"
        )
    if not (MIN_SPEED_V <= speed_v <= MAX_SPEED_V or speed_v == INV_SPEED_V):
        raise ValueError(f"speed_vertical_mps must be in [-62, 62] or 63, got {speed_v}")
    if not (-90.0 <= loc.lat_deg <= 90.0 and -180.0 <= loc.lon_deg <= 180.0):
        raise ValueError(f"latitude/longitude out of range: {loc.lat_deg}, {loc.lon_deg}")
    if not all(MIN_ALT <= a <= MAX_ALT for a in alts):
        raise ValueError(f"altitudes must be in [{MIN_ALT}, {MAX_ALT}] m, got {alts}")
    if not (0.0 <= timestamp <= MAX_TIMESTAMP_S or timestamp == INV_TIMESTAMP):
        raise ValueError(f"timestamp_s must be in [0, 3600] or 0xFFFF, got {timestamp}")
    direction_byte, east_west = _encode_direction(direction)
    speed_byte, multiplier = _encode_speed_horizontal(speed_h)
    return _LOCATION.pack(
        _header(MessageType.LOCATION, loc.protocol_version),
        loc.status << 4 | loc.height_type << 2 | east_west << 1 | multiplier,
        direction_byte,
        speed_byte,
        _encode_speed_vertical(speed_v),
        _encode_lat_lon(loc.lat_deg),
        _encode_lat_lon(loc.lon_deg),
        _encode_altitude(alts[0]),
        _encode_altitude(alts[1]),
        _encode_altitude(alts[2]),
        loc.vertical_accuracy << 4 | loc.horizontal_accuracy,
        loc.baro_accuracy << 4 | loc.speed_accuracy,
        _encode_timestamp(timestamp),
        loc.timestamp_accuracy,
        0,
    )


def encode_self_id(self_id: SelfId) -> bytes:
    """The 25 bytes of a Self ID message (``encodeSelfIDMessage``)."""
    _nibble("desc_type", self_id.desc_type, 255)
    return bytes(
        (_header(MessageType.SELF_ID, self_id.protocol_version), self_id.desc_type)
    ) + _strncpy(self_id.description, STR_SIZE)


def encode_system(system: SystemInfo) -> bytes:
    """The 25 bytes of a System message (``encodeSystemMessage``)."""
    s = system
    _nibble("operator_location_type", s.operator_location_type, 3)
    _nibble("classification_type", s.classification_type, 7)
    _nibble("category_eu", s.category_eu)
    _nibble("class_eu", s.class_eu)
    if not (-90.0 <= s.operator_lat_deg <= 90.0 and -180.0 <= s.operator_lon_deg <= 180.0):
        raise ValueError("operator latitude/longitude out of range")
    if not 0 <= s.area_radius_m <= MAX_AREA_RADIUS_M:
        raise ValueError(f"area_radius_m must be in 0..{MAX_AREA_RADIUS_M}")
    if not 0 <= s.area_count <= 0xFFFF or not 0 <= s.timestamp_s <= 0xFFFF_FFFF:
        raise ValueError("area_count must fit 16 bits and timestamp_s 32 bits")
    alts = (_f32(s.area_ceiling_m), _f32(s.area_floor_m), _f32(s.operator_alt_geodetic_m))
    if not all(MIN_ALT <= a <= MAX_ALT for a in alts):
        raise ValueError(f"altitudes must be in [{MIN_ALT}, {MAX_ALT}] m, got {alts}")
    return _SYSTEM.pack(
        _header(MessageType.SYSTEM, s.protocol_version),
        s.classification_type << 2 | s.operator_location_type,
        _encode_lat_lon(s.operator_lat_deg),
        _encode_lat_lon(s.operator_lon_deg),
        s.area_count,
        _clamp(s.area_radius_m // 10, 0, 255),
        _encode_altitude(alts[0]),
        _encode_altitude(alts[1]),
        s.category_eu << 4 | s.class_eu,
        _encode_altitude(alts[2]),
        s.timestamp_s,
        0,
    )


def encode_operator_id(operator_id: OperatorId) -> bytes:
    """The 25 bytes of an Operator ID message (``encodeOperatorIDMessage``)."""
    _nibble("operator_id_type", operator_id.operator_id_type, 255)
    return (
        bytes(
            (
                _header(MessageType.OPERATOR_ID, operator_id.protocol_version),
                operator_id.operator_id_type,
            )
        )
        + _strncpy(operator_id.operator_id, ID_SIZE)
        + bytes(3)
    )


def encode_message(message: OdidMessage) -> bytes:
    """The 25 bytes of any message record but an authentication page."""
    match message:
        case BasicId():
            return encode_basic_id(message)
        case Location():
            return encode_location(message)
        case SelfId():
            return encode_self_id(message)
        case SystemInfo():
            return encode_system(message)
        case OperatorId():
            return encode_operator_id(message)
        case AuthPage():
            return bytes(
                (
                    _header(MessageType.AUTH, message.protocol_version),
                    _nibble("auth_type", message.auth_type) << 4
                    | _nibble("data_page", message.data_page),
                )
            ) + message.data[: MESSAGE_SIZE - 2].ljust(MESSAGE_SIZE - 2, b"\x00")


def encode_pack(
    messages: Sequence[bytes | OdidMessage], *, protocol_version: int = PROTOCOL_VERSION
) -> bytes:
    """A message pack (``encodeMessagePack``): 3 header bytes and 25 per message (rule 3)."""
    encoded = [m if isinstance(m, bytes | bytearray) else encode_message(m) for m in messages]
    if any(len(m) != MESSAGE_SIZE for m in encoded):
        raise ValueError(f"every message of a pack is {MESSAGE_SIZE} bytes")
    problem = _pack_content_problem([m[0] for m in encoded])
    if problem is not None:
        raise ValueError(problem)
    header = bytes((_header(MessageType.PACKED, protocol_version), MESSAGE_SIZE, len(encoded)))
    return header + b"".join(bytes(m) for m in encoded)


# ------------------------------------------------------------------------------------ decoding


def message_type(first_byte: int) -> MessageType | None:
    """The type in byte 0 (``decodeMessageType``); ``None`` for the undefined 6..14."""
    try:
        return MessageType(first_byte >> 4)
    except ValueError:
        return None


def _decode_direction(byte: int, east_west: int) -> float:
    return float(byte + 180) if east_west else float(byte)


def _decode_speed_horizontal(byte: int, multiplier: int) -> float:
    if multiplier:
        return byte * SPEED_STEP_MPS[1] + SPEED_MULT_BASE_MPS
    return byte * SPEED_STEP_MPS[0]


def _decode_altitude(value: int) -> float:
    return value * _ALT_DIV - _ALT_ADDER


def _decode_timestamp(value: int) -> float:
    return float(INV_TIMESTAMP) if value == INV_TIMESTAMP else value / 10.0


def decode_basic_id(data: bytes) -> BasicId:
    """A Basic ID message's record (``decodeBasicIDMessage``)."""
    id_type, ua_type = data[1] >> 4, data[1] & 0x0F
    raw = data[2 : 2 + ID_SIZE]
    uas_id = _c_string(raw, ID_SIZE) if id_type in _TEXT_ID_TYPES else raw
    return BasicId(uas_id=uas_id, id_type=id_type, ua_type=ua_type, protocol_version=data[0] & 0x0F)


def decode_location(data: bytes) -> Location:
    """A Location message's record (``decodeLocationMessage``; module rule 1)."""
    (
        head,
        flags,
        direction,
        speed_h,
        speed_v,
        lat,
        lon,
        alt_baro,
        alt_geo,
        height,
        accuracy_hv,
        accuracy_bs,
        timestamp,
        accuracy_ts,
        _,
    ) = _LOCATION.unpack(data)
    return Location(
        status=flags >> 4,
        direction_deg=_decode_direction(direction, (flags >> 1) & 1),
        speed_horizontal_mps=_decode_speed_horizontal(speed_h, flags & 1),
        speed_vertical_mps=speed_v * _VSPEED_DIV,
        lat_deg=lat / _LATLON_MULT,
        lon_deg=lon / _LATLON_MULT,
        alt_pressure_m=_decode_altitude(alt_baro),
        alt_geodetic_m=_decode_altitude(alt_geo),
        height_type=(flags >> 2) & 1,
        height_m=_decode_altitude(height),
        horizontal_accuracy=accuracy_hv & 0x0F,
        vertical_accuracy=accuracy_hv >> 4,
        baro_accuracy=accuracy_bs >> 4,
        speed_accuracy=accuracy_bs & 0x0F,
        timestamp_s=_decode_timestamp(timestamp),
        timestamp_accuracy=accuracy_ts & 0x0F,
        protocol_version=head & 0x0F,
    )


def decode_system(data: bytes) -> SystemInfo:
    """A System message's record (``decodeSystemMessage``)."""
    (head, kinds, lat, lon, count, radius, ceiling, floor, eu, alt, timestamp, _) = _SYSTEM.unpack(
        data
    )
    return SystemInfo(
        operator_lat_deg=lat / _LATLON_MULT,
        operator_lon_deg=lon / _LATLON_MULT,
        operator_location_type=kinds & 0x03,
        classification_type=(kinds >> 2) & 0x07,
        area_count=count,
        area_radius_m=radius * 10,
        area_ceiling_m=_decode_altitude(ceiling),
        area_floor_m=_decode_altitude(floor),
        category_eu=eu >> 4,
        class_eu=eu & 0x0F,
        operator_alt_geodetic_m=_decode_altitude(alt),
        timestamp_s=timestamp,
        protocol_version=head & 0x0F,
    )


def decode_message(data: bytes) -> OdidMessage:
    """One 25-byte message's record (module rules 1, 2).

    Raises
    ------
    InputRejected
        ``malformed`` for a length other than 25 or a pack (use :func:`decode_pack`),
        ``unknown_type`` for an undefined message type.
    """
    if len(data) != MESSAGE_SIZE:
        raise InputRejected(
            TrackReason.MALFORMED, f"an ODID message is {MESSAGE_SIZE} bytes, got {len(data)}"
        )
    kind = message_type(data[0])
    version = data[0] & 0x0F
    match kind:
        case None:
            raise InputRejected(TrackReason.UNKNOWN_TYPE, f"message type {data[0] >> 4}")
        case MessageType.BASIC_ID:
            return decode_basic_id(data)
        case MessageType.LOCATION:
            return decode_location(data)
        case MessageType.AUTH:
            return AuthPage(
                auth_type=data[1] >> 4,
                data_page=data[1] & 0x0F,
                data=data[2:],
                protocol_version=version,
            )
        case MessageType.SELF_ID:
            return SelfId(
                description=_c_string(data[2:], STR_SIZE),
                desc_type=data[1],
                protocol_version=version,
            )
        case MessageType.SYSTEM:
            return decode_system(data)
        case MessageType.OPERATOR_ID:
            return OperatorId(
                operator_id=_c_string(data[2 : 2 + ID_SIZE], ID_SIZE),
                operator_id_type=data[1],
                protocol_version=version,
            )
        case MessageType.PACKED:
            raise InputRejected(TrackReason.MALFORMED, "a message pack where one message belongs")


def _pack_content_problem(first_bytes: Sequence[int]) -> str | None:
    """Why the library's ``checkPackContent`` refuses these messages, or ``None``."""
    if not 1 <= len(first_bytes) <= PACK_MAX_MESSAGES:
        return f"a pack holds 1..{PACK_MAX_MESSAGES} messages, got {len(first_bytes)}"
    counts = dict.fromkeys(MessageType, 0)
    for byte in first_bytes:
        kind = message_type(byte)
        if kind is None or kind is MessageType.PACKED:
            return f"message type {byte >> 4} inside a pack"
        counts[kind] += 1
    limits = {
        MessageType.BASIC_ID: BASIC_ID_MAX_MESSAGES,
        MessageType.LOCATION: 1,
        MessageType.AUTH: AUTH_MAX_PAGES,
        MessageType.SELF_ID: 1,
        MessageType.SYSTEM: 1,
        MessageType.OPERATOR_ID: 1,
    }
    for kind, limit in limits.items():
        if counts[kind] > limit:
            return f"{counts[kind]} {kind.name} messages in a pack, at most {limit}"
    return None


def pack_size(data: bytes) -> int:
    """The bytes a pack starting at ``data`` occupies (header + messages), from its header.

    Raises
    ------
    InputRejected
        ``malformed`` when the header is short or its single message size is not 25.
    """
    if len(data) < PACK_HEADER_SIZE or message_type(data[0]) is not MessageType.PACKED:
        raise InputRejected(TrackReason.MALFORMED, "not a message pack header")
    if data[1] != MESSAGE_SIZE:
        raise InputRejected(
            TrackReason.MALFORMED, f"pack single message size {data[1]}, expected {MESSAGE_SIZE}"
        )
    return PACK_HEADER_SIZE + MESSAGE_SIZE * data[2]


def decode_pack(data: bytes) -> tuple[OdidMessage, ...]:
    """Every message of a pack (``decodeMessagePack``; module rule 3).

    ``data`` must be exactly the pack: 3 header bytes and 25 bytes per message it counts.

    Raises
    ------
    InputRejected
        ``malformed`` when the library would refuse the pack or the length does not match.
    """
    size = pack_size(data)
    count = data[2]
    if len(data) != size:
        raise InputRejected(
            TrackReason.MALFORMED, f"a pack of {count} messages is {size} bytes, got {len(data)}"
        )
    chunks = [
        data[PACK_HEADER_SIZE + i * MESSAGE_SIZE : PACK_HEADER_SIZE + (i + 1) * MESSAGE_SIZE]
        for i in range(count)
    ]
    problem = _pack_content_problem([c[0] for c in chunks])
    if problem is not None:
        raise InputRejected(TrackReason.MALFORMED, problem)
    return tuple(decode_message(c) for c in chunks)
