"""Remote ID (Open Drone ID broadcast) as bus tracks: WGS-84 deg, metres MSL, NED m/s, UTC ns.

Input format of ``swarm-ca bridge remoteid`` (one UDP datagram per received broadcast)::

    bytes 0-5    transmitter address: the 6-byte MAC / BLE advertiser address the receiver heard
                 the broadcast from, or any 6-byte source id the receiver assigns
    bytes 6-30   one 25-byte Open Drone ID message                    (31 bytes in all), or
    bytes 6-     one message pack: 0xF? 0x19 n, then n 25-byte messages (9 + 25 n bytes, n 1..9)

The messages are the broadcast layouts of :mod:`~swarm_ca.io.tracks.odid` (ASTM F3411 /
ASD-STAN prEN 4709-002, byte for byte as opendroneid-core-c). :func:`decode_frame` parses a
datagram, :func:`location_track` turns a Location message into a
:class:`~swarm_ca.io.messages.Track`, :class:`RemoteIdTracker` associates the messages of each
UAS and holds its track. All of it is sans-I/O: time is passed in.

Rules
-----
1. A datagram is rejected as a whole (``malformed`` / ``unknown_type``) unless it is exactly a
   6-byte address and one message or one pack (:mod:`~swarm_ca.io.tracks.odid` rules 2, 3).
2. Association: a transmitter (address) belongs to one UAS. A Basic ID binds its transmitter to
   the UAS of that (ID type, UAS ID); a UAS known from another transmitter absorbs it (one UAS
   broadcasting on Bluetooth and Wi-Fi, or rotating its address, stays one track). A transmitter
   heard before its Basic ID is a UAS of its own until then. In a pack, Basic IDs are applied
   before the Location.
3. A UAS gets its ``track_id`` when it is first heard: CRC-32 of its UAS ID (or of its address,
   when the Location came first), the next free non-zero value on a collision. It keeps it while
   the bridge runs and it is heard within ``forget_after_s``.
4. Location checks, in this order, each rejecting with one reason: ``unknown_position``
   (latitude = longitude = 0), ``range`` (latitude, longitude), ``unknown_time`` (timestamp
   0xFFFF), ``range`` (timestamp beyond the hour), ``stale`` / ``future`` (time of validity
   beyond ``max_age_s`` / ``max_future_s`` of the receive time), ``unknown_velocity`` (direction
   361 or horizontal speed 255), ``range`` (any other direction >= 360, a vertical speed beyond
   +-62 m/s but 63), ``unknown_altitude`` (neither geodetic nor pressure altitude known),
   ``range`` (altitude beyond the bus limits). An unknown vertical speed (63) is taken as 0 with
   ``unknown_climb_sigma_mps``.
5. Time of validity: the timestamp counts tenths of a second since the full UTC hour; of the
   instants with that count, the one nearest the receive time is taken (so the hour wraps
   correctly for any delay under 30 min either way).
6. Altitude datum: geodetic altitude is WGS-84 ellipsoidal; MSL = HAE - N with N the configured
   geoid undulation at the site (EGM96; the geoid offset is nearly constant over an encounter).
   Without a geodetic altitude, the pressure altitude (1013.25 hPa reference) plus the
   configured pressure-to-MSL offset (the site's QNH correction) is used, its uncertainty grown
   by ``pressure_offset_sigma_m``.
7. Uncertainty: each accuracy category is a 95 % bound, converted with
   :mod:`~swarm_ca.io.tracks.kinematics` rule 2 (horizontal position and speed: radius / 2.448;
   vertical and baro: bound / 1.960; timestamp: bound / 1.960, times the speed). An unknown (0)
   or reserved category takes the configured default. The encodings' quantisation (1 degree,
   0.25/0.75 m/s, 0.5 m/s, 0.5 m, 0.1 s) is added in quadrature (rule 3 there).
8. ``source`` is ``"remote_id"``; ``vehicle_id_hint`` comes from the configured map of UAS IDs
   (as :attr:`~swarm_ca.io.tracks.odid.BasicId.uas_id_text` writes them) to fleet vehicle ids,
   so fleet aircraft that broadcast Remote ID are suppressed by the world model's rule 4.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Final

import msgspec

from swarm_ca.io.keys import MAX_ENTITY_ID
from swarm_ca.io.messages import (
    ALT_MAX_MSL_M,
    ALT_MIN_MSL_M,
    MAX_POS_SIGMA_M,
    MAX_VEL_SIGMA_MPS,
    Track,
)
from swarm_ca.io.tracks.kinematics import (
    ned_from_course,
    quantization_sigma,
    sigma_from_95_horizontal,
    sigma_from_95_vertical,
)
from swarm_ca.io.tracks.mavlink_frames import MavlinkFrames
from swarm_ca.io.tracks.odid import (
    INV_ALT,
    INV_DIR,
    INV_SPEED_H,
    INV_SPEED_V,
    INV_TIMESTAMP,
    MAX_SPEED_V,
    MAX_TIMESTAMP_S,
    MESSAGE_SIZE,
    SPEED_MULT_BASE_MPS,
    SPEED_STEP_MPS,
    BasicId,
    IdType,
    Location,
    MessageType,
    OdidMessage,
    decode_message,
    decode_pack,
    message_type,
)
from swarm_ca.io.tracks.scan import (
    InputRejected,
    RejectionCounter,
    ScanTable,
    TrackReason,
    check_sigma,
)

SOURCE: Final = "remote_id"
ADDRESS_SIZE: Final = 6
_NS_PER_S: Final = 1_000_000_000
_HOUR_NS: Final = 3600 * _NS_PER_S
_TENTH_NS: Final = _NS_PER_S // 10

# 95 % bounds of the accuracy categories (opendroneid.h; decodeHorizontalAccuracy & co.).
HORIZONTAL_ACCURACY_M: Final = MappingProxyType(
    {
        1: 18_520.0,
        2: 7_408.0,
        3: 3_704.0,
        4: 1_852.0,
        5: 926.0,
        6: 555.6,
        7: 185.2,
        8: 92.6,
        9: 30.0,
        10: 10.0,
        11: 3.0,
        12: 1.0,
    }
)
VERTICAL_ACCURACY_M: Final = MappingProxyType({1: 150.0, 2: 45.0, 3: 25.0, 4: 10.0, 5: 3.0, 6: 1.0})
SPEED_ACCURACY_MPS: Final = MappingProxyType({1: 10.0, 2: 3.0, 3: 1.0, 4: 0.3})
TIMESTAMP_ACCURACY_S: Final = MappingProxyType({n: n / 10.0 for n in range(1, 16)})

_DIRECTION_STEP_RAD: Final = math.radians(1.0)
_ALTITUDE_STEP_M: Final = 0.5
_VSPEED_STEP_MPS: Final = 0.5
_TIMESTAMP_STEP_S: Final = 0.1
_MAVLINK_KINDS: Final = frozenset({"OPEN_DRONE_ID_BASIC_ID", "OPEN_DRONE_ID_LOCATION"})
_MAVLINK_TEXT_ID_TYPES: Final = frozenset({IdType.SERIAL_NUMBER, IdType.CAA_REGISTRATION_ID})


@dataclass(frozen=True, slots=True)
class Frame:
    """One datagram of the bridge's input: the transmitter address and its messages."""

    transmitter: bytes
    messages: tuple[OdidMessage, ...]


def decode_frame(datagram: bytes) -> Frame:
    """The address and messages of one input datagram (module docstring; rule 1).

    Raises
    ------
    InputRejected
        ``malformed`` or ``unknown_type``; the datagram is then not used at all.
    """
    if len(datagram) < ADDRESS_SIZE + MESSAGE_SIZE:
        raise InputRejected(
            TrackReason.MALFORMED,
            f"datagram of {len(datagram)} bytes; at least {ADDRESS_SIZE + MESSAGE_SIZE} needed",
        )
    address, body = bytes(datagram[:ADDRESS_SIZE]), bytes(datagram[ADDRESS_SIZE:])
    if message_type(body[0]) is MessageType.PACKED:
        return Frame(address, decode_pack(body))
    return Frame(address, (decode_message(body),))


def encode_frame(transmitter: bytes, body: bytes) -> bytes:
    """An input datagram: a 6-byte transmitter address and one message or pack."""
    if len(transmitter) != ADDRESS_SIZE:
        raise ValueError(f"a transmitter address is {ADDRESS_SIZE} bytes, got {len(transmitter)}")
    return bytes(transmitter) + bytes(body)


def time_of_validity_ns(timestamp_tenths: int, *, recv_ns: int) -> int:
    """The UTC instant with this count of 0.1 s since the full hour that is nearest ``recv_ns``.

    Parameters
    ----------
    timestamp_tenths : int
        Tenths of a second since the full UTC hour, 0..36000.
    recv_ns : int
        UTC receive time, ns.

    Returns
    -------
    int
        UTC time of validity, ns (rule 5).
    """
    hour_start_ns = recv_ns - recv_ns % _HOUR_NS
    candidate_ns = hour_start_ns + timestamp_tenths * _TENTH_NS
    return min(
        (candidate_ns - _HOUR_NS, candidate_ns, candidate_ns + _HOUR_NS),
        key=lambda t: (abs(t - recv_ns), t),
    )


@dataclass(frozen=True, slots=True)
class RemoteIdConfig:
    """How Remote ID messages become tracks (module rules 3, 4, 6-8; SI units).

    Attributes
    ----------
    uas_to_vehicle : mapping of str to int
        UAS ID (as ``BasicId.uas_id_text``) -> fleet vehicle id (rule 8).
    max_age_s, max_future_s : float
        Locations older / further ahead of the receive (and scan) time are not used, s.
    forget_after_s : float
        A UAS not heard for this long is forgotten (its track id with it), s.
    geoid_undulation_m : float
        N at the site, m (rule 6).
    pressure_offset_m, pressure_offset_sigma_m : float
        MSL altitude minus pressure altitude at the site, and its 1-sigma uncertainty, m.
    unknown_pos_sigma_h_m, unknown_pos_sigma_v_m : float
        1-sigma position uncertainty for an unknown accuracy category, m. Defaults: the
        0.05 NM class (92.6 m, 95 %) horizontally, three classes worse than the 30 m (100 ft)
        that FAA standard Remote ID (14 CFR 89.310) requires; the 45 m class vertically.
    unknown_speed_sigma_h_mps, unknown_speed_sigma_v_mps : float
        1-sigma velocity uncertainty for an unknown speed category (the 10 m/s class), m/s.
    unknown_climb_sigma_mps : float
        1-sigma vertical velocity uncertainty when the vertical speed is unknown, m/s.
    unknown_time_sigma_s : float
        1-sigma timestamp uncertainty for an unknown timestamp category (the 1.5 s class), s.
    max_uas : int
        Most UAS held at once; the longest unheard is forgotten first.
    """

    uas_to_vehicle: Mapping[str, int] = field(default_factory=dict)
    max_age_s: float = 3.0
    max_future_s: float = 0.5
    forget_after_s: float = 30.0
    geoid_undulation_m: float = 0.0
    pressure_offset_m: float = 0.0
    pressure_offset_sigma_m: float = 50.0
    unknown_pos_sigma_h_m: float = sigma_from_95_horizontal(92.6)
    unknown_pos_sigma_v_m: float = sigma_from_95_vertical(45.0)
    unknown_speed_sigma_h_mps: float = sigma_from_95_horizontal(10.0)
    unknown_speed_sigma_v_mps: float = sigma_from_95_vertical(10.0)
    unknown_climb_sigma_mps: float = 10.0
    unknown_time_sigma_s: float = sigma_from_95_vertical(1.5)
    max_uas: int = 4096

    def __post_init__(self) -> None:
        mapping = {}
        for uas_id, vehicle_id in self.uas_to_vehicle.items():
            if not (isinstance(uas_id, str) and uas_id):
                raise ValueError(f"UAS ID must be a non-empty string, got {uas_id!r}")
            if not (isinstance(vehicle_id, int) and 1 <= vehicle_id <= MAX_ENTITY_ID):
                raise ValueError(f"vehicle id must be in 1..{MAX_ENTITY_ID}, got {vehicle_id!r}")
            mapping[uas_id] = vehicle_id
        object.__setattr__(self, "uas_to_vehicle", MappingProxyType(mapping))
        if not (math.isfinite(self.max_age_s) and self.max_age_s > 0.0):
            raise ValueError(f"max_age_s must be > 0, got {self.max_age_s}")
        if not (math.isfinite(self.max_future_s) and self.max_future_s >= 0.0):
            raise ValueError(f"max_future_s must be >= 0, got {self.max_future_s}")
        if not (math.isfinite(self.forget_after_s) and self.forget_after_s >= self.max_age_s):
            raise ValueError("forget_after_s must be finite and >= max_age_s")
        for name in ("geoid_undulation_m", "pressure_offset_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and abs(value) <= 1_000.0):
                raise ValueError(f"{name} must be within +-1000 m, got {value}")
        for name in ("pressure_offset_sigma_m", "unknown_pos_sigma_h_m", "unknown_pos_sigma_v_m"):
            check_sigma(name, getattr(self, name), MAX_POS_SIGMA_M)
        for name in (
            "unknown_speed_sigma_h_mps",
            "unknown_speed_sigma_v_mps",
            "unknown_climb_sigma_mps",
        ):
            check_sigma(name, getattr(self, name), MAX_VEL_SIGMA_MPS)
        check_sigma("unknown_time_sigma_s", self.unknown_time_sigma_s, 60.0)
        if self.max_uas < 1:
            raise ValueError(f"max_uas must be >= 1, got {self.max_uas}")


def location_track(
    location: Location,
    *,
    track_id: int,
    recv_ns: int,
    config: RemoteIdConfig,
    vehicle_id_hint: int | None = None,
) -> Track:
    """The track of one Location message received at ``recv_ns`` (module rules 4-7).

    Parameters
    ----------
    location : Location
        The decoded message.
    track_id : int
        The UAS's track id (rule 3).
    recv_ns : int
        UTC receive time, ns.
    config : RemoteIdConfig
        Datum, defaults and limits.
    vehicle_id_hint : int or None
        The fleet vehicle this UAS is, if known (rule 8).

    Returns
    -------
    Track
        A track that passes the bus's validation.

    Raises
    ------
    InputRejected
        With the first reason of rule 4 that applies.
    """
    loc = location
    name = f"track {track_id}"
    if loc.lat_deg == 0.0 and loc.lon_deg == 0.0:
        raise InputRejected(TrackReason.UNKNOWN_POSITION, f"{name}: latitude = longitude = 0")
    if not (abs(loc.lat_deg) <= 90.0 and abs(loc.lon_deg) <= 180.0):
        raise InputRejected(TrackReason.RANGE, f"{name}: position {loc.lat_deg}, {loc.lon_deg}")
    if loc.timestamp_s == INV_TIMESTAMP:
        raise InputRejected(TrackReason.UNKNOWN_TIME, f"{name}: timestamp unknown")
    tenths = round(loc.timestamp_s * 10.0)
    if not 0 <= tenths <= MAX_TIMESTAMP_S * 10:
        raise InputRejected(TrackReason.RANGE, f"{name}: timestamp {loc.timestamp_s} s")
    t_valid_ns = time_of_validity_ns(tenths, recv_ns=recv_ns)
    age_s = (recv_ns - t_valid_ns) / _NS_PER_S
    if age_s > config.max_age_s:
        raise InputRejected(TrackReason.STALE, f"{name}: {age_s:.1f} s old")
    if -age_s > config.max_future_s:
        raise InputRejected(TrackReason.FUTURE, f"{name}: {-age_s:.1f} s ahead of reception")
    if loc.direction_deg == INV_DIR or loc.speed_horizontal_mps == INV_SPEED_H:
        raise InputRejected(
            TrackReason.UNKNOWN_VELOCITY,
            f"{name}: direction {loc.direction_deg}, speed {loc.speed_horizontal_mps}",
        )
    if not 0.0 <= loc.direction_deg < 360.0:
        raise InputRejected(TrackReason.RANGE, f"{name}: direction {loc.direction_deg} deg")
    has_climb = loc.speed_vertical_mps != INV_SPEED_V
    if has_climb and abs(loc.speed_vertical_mps) > MAX_SPEED_V:
        raise InputRejected(
            TrackReason.RANGE, f"{name}: vertical speed {loc.speed_vertical_mps} m/s"
        )
    if loc.alt_geodetic_m != INV_ALT:
        alt_msl_m = loc.alt_geodetic_m - config.geoid_undulation_m
        bound_v = VERTICAL_ACCURACY_M.get(loc.vertical_accuracy)
        sigma_alt_m = (
            config.unknown_pos_sigma_v_m if bound_v is None else sigma_from_95_vertical(bound_v)
        )
    elif loc.alt_pressure_m != INV_ALT:
        alt_msl_m = loc.alt_pressure_m + config.pressure_offset_m
        bound_v = VERTICAL_ACCURACY_M.get(loc.baro_accuracy)
        sigma_alt_m = math.hypot(
            config.unknown_pos_sigma_v_m if bound_v is None else sigma_from_95_vertical(bound_v),
            config.pressure_offset_sigma_m,
        )
    else:
        raise InputRejected(TrackReason.UNKNOWN_ALTITUDE, f"{name}: no altitude")
    if not ALT_MIN_MSL_M <= alt_msl_m <= ALT_MAX_MSL_M:
        raise InputRejected(TrackReason.RANGE, f"{name}: altitude {alt_msl_m:.1f} m MSL")
    speed_h_mps = loc.speed_horizontal_mps
    climb_mps = loc.speed_vertical_mps if has_climb else 0.0
    bound_h = HORIZONTAL_ACCURACY_M.get(loc.horizontal_accuracy)
    sigma_h_m = (
        config.unknown_pos_sigma_h_m if bound_h is None else sigma_from_95_horizontal(bound_h)
    )
    bound_t = TIMESTAMP_ACCURACY_S.get(loc.timestamp_accuracy)
    sigma_t_s = math.hypot(
        config.unknown_time_sigma_s if bound_t is None else sigma_from_95_vertical(bound_t),
        quantization_sigma(_TIMESTAMP_STEP_S),
    )
    bound_s = SPEED_ACCURACY_MPS.get(loc.speed_accuracy)
    sigma_speed_h_mps = (
        config.unknown_speed_sigma_h_mps if bound_s is None else sigma_from_95_horizontal(bound_s)
    )
    sigma_speed_v_mps = (
        config.unknown_speed_sigma_v_mps if bound_s is None else sigma_from_95_vertical(bound_s)
    )
    speed_step_mps = SPEED_STEP_MPS[0] if speed_h_mps <= SPEED_MULT_BASE_MPS else SPEED_STEP_MPS[1]
    vel_sigma_h_mps = math.hypot(
        sigma_speed_h_mps,
        quantization_sigma(speed_step_mps),
        speed_h_mps * quantization_sigma(_DIRECTION_STEP_RAD),
    )
    vel_sigma_v_mps = (
        math.hypot(sigma_speed_v_mps, quantization_sigma(_VSPEED_STEP_MPS))
        if has_climb
        else config.unknown_climb_sigma_mps
    )
    return Track(
        track_id=track_id,
        lat_deg=loc.lat_deg,
        lon_deg=loc.lon_deg,
        alt_msl_m=alt_msl_m,
        vel_ned_mps=ned_from_course(
            course_deg=loc.direction_deg, speed_h_mps=speed_h_mps, climb_mps=climb_mps
        ),
        pos_sigma_h_m=min(math.hypot(sigma_h_m, speed_h_mps * sigma_t_s), MAX_POS_SIGMA_M),
        pos_sigma_v_m=min(
            math.hypot(sigma_alt_m, quantization_sigma(_ALTITUDE_STEP_M), climb_mps * sigma_t_s),
            MAX_POS_SIGMA_M,
        ),
        vel_sigma_h_mps=vel_sigma_h_mps,
        vel_sigma_v_mps=vel_sigma_v_mps,
        t_valid_ns=t_valid_ns,
        source=SOURCE,
        vehicle_id_hint=vehicle_id_hint,
    )


# ----------------------------------------------------------------------------- association

UasKey = tuple[int, bytes]
"""(ID type, UAS ID bytes) of a Basic ID."""


@dataclass(slots=True, eq=False)
class _Uas:
    track_id: int
    keys: set[UasKey]
    transmitters: set[bytes]
    heard_ns: int
    uas_ids: list[str] = field(default_factory=list)


class RemoteIdTracker:
    """Remote ID messages -> one latest track per UAS (sans I/O; module rules 2-8).

    Parameters
    ----------
    config : RemoteIdConfig
        Conversion settings.
    rejections : RejectionCounter, optional
        Where rejections are counted; a new counter by default.
    """

    def __init__(
        self, config: RemoteIdConfig, *, rejections: RejectionCounter | None = None
    ) -> None:
        self.config = config
        self.rejections = RejectionCounter() if rejections is None else rejections
        self.table = ScanTable(
            max_age_ns=round(config.max_age_s * _NS_PER_S),
            max_future_ns=round(config.max_future_s * _NS_PER_S),
            rejections=self.rejections,
        )
        self._by_transmitter: dict[bytes, _Uas] = {}
        self._by_key: dict[UasKey, _Uas] = {}
        self._by_track: dict[int, _Uas] = {}

    def __len__(self) -> int:
        return len(self._by_track)

    def track_id_of(self, *, transmitter: bytes | None = None, uas_id: str | None = None) -> int:
        """The track id held for a transmitter address or a UAS ID text (``KeyError`` if none)."""
        if transmitter is not None:
            return self._by_transmitter[transmitter].track_id
        for uas in self._by_track.values():
            if uas_id in uas.uas_ids:
                return uas.track_id
        raise KeyError(uas_id)

    def feed(self, frame: Frame, *, recv_ns: int) -> list[Track]:
        """Apply one datagram's messages (Basic IDs first); the tracks it produced.

        Rejected Location messages are counted in :attr:`rejections`; never raises.
        """
        basic_ids = [m for m in frame.messages if isinstance(m, BasicId)]
        locations = [m for m in frame.messages if isinstance(m, Location)]
        if not (basic_ids or locations):
            return []
        uas = self._uas_of(frame.transmitter, basic_ids, recv_ns=recv_ns)
        uas.heard_ns = max(uas.heard_ns, recv_ns)
        tracks = []
        for location in locations:
            try:
                track = location_track(
                    location,
                    track_id=uas.track_id,
                    recv_ns=recv_ns,
                    config=self.config,
                    vehicle_id_hint=self._hint(uas),
                )
                self.table.put(track)
            except InputRejected as rejected:
                self.rejections.add(rejected)
                continue
            tracks.append(track)
        return tracks

    def scan(self, *, now_ns: int) -> tuple[Track, ...]:
        """Every UAS's fresh track at ``now_ns``, with the current echo hints (rules 3, 8)."""
        forget_ns = round(self.config.forget_after_s * _NS_PER_S)
        for uas in list(self._by_track.values()):
            if now_ns - uas.heard_ns > forget_ns:
                self._forget(uas)
        tracks = self.table.scan(now_ns=now_ns)
        return tuple(
            msgspec.structs.replace(t, vehicle_id_hint=self._hint(self._by_track[t.track_id]))
            if t.track_id in self._by_track
            else t
            for t in tracks
        )

    # -------------------------------------------------------------------------- association

    def _hint(self, uas: _Uas) -> int | None:
        for uas_id in uas.uas_ids:
            vehicle_id = self.config.uas_to_vehicle.get(uas_id)
            if vehicle_id is not None:
                return vehicle_id
        return None

    def _uas_of(self, transmitter: bytes, basic_ids: Iterable[BasicId], *, recv_ns: int) -> _Uas:
        uas = self._by_transmitter.get(transmitter)
        for basic_id in basic_ids:
            if basic_id.id_type == IdType.NONE or not basic_id.uas_id.strip(b"\x00"):
                continue
            key: UasKey = (basic_id.id_type, basic_id.uas_id)
            known = self._by_key.get(key)
            if uas is None:
                uas = known if known is not None else self._new(key, recv_ns=recv_ns)
                uas.transmitters.add(transmitter)
                self._by_transmitter[transmitter] = uas
            elif known is None:
                uas.keys.add(key)
                self._by_key[key] = uas
                uas.uas_ids.append(basic_id.uas_id_text)
            elif known is not uas:
                uas = self._merge(into=known, other=uas)
        if uas is None:
            uas = self._new(None, recv_ns=recv_ns, seed=b"mac:" + transmitter)
            uas.transmitters.add(transmitter)
            self._by_transmitter[transmitter] = uas
        return uas

    def _new(self, key: UasKey | None, *, recv_ns: int, seed: bytes = b"") -> _Uas:
        if len(self._by_track) >= self.config.max_uas:
            self._forget(min(self._by_track.values(), key=lambda u: u.heard_ns))
            self.rejections.add(InputRejected(TrackReason.OVERFLOW, "too many UAS held"))
        if key is not None:
            seed = bytes((key[0],)) + key[1]
        track_id = zlib.crc32(seed) or 1
        while track_id in self._by_track:
            track_id = track_id % MAX_ENTITY_ID + 1
        uas = _Uas(track_id=track_id, keys=set(), transmitters=set(), heard_ns=recv_ns)
        if key is not None:
            uas.keys.add(key)
            self._by_key[key] = uas
            uas.uas_ids.append(BasicId(uas_id=key[1], id_type=key[0]).uas_id_text)
        self._by_track[track_id] = uas
        return uas

    def _merge(self, *, into: _Uas, other: _Uas) -> _Uas:
        """``other``'s transmitters, keys and (if newer) track become ``into``'s."""
        for transmitter in other.transmitters:
            self._by_transmitter[transmitter] = into
        into.transmitters |= other.transmitters
        for key in other.keys:
            self._by_key[key] = into
        into.keys |= other.keys
        into.uas_ids.extend(u for u in other.uas_ids if u not in into.uas_ids)
        into.heard_ns = max(into.heard_ns, other.heard_ns)
        moved = self.table.pop(other.track_id)
        del self._by_track[other.track_id]
        held = self.table.get(into.track_id)
        if moved is not None and (held is None or moved.t_valid_ns > held.t_valid_ns):
            self.table.put(msgspec.structs.replace(moved, track_id=into.track_id))
        return into

    def _forget(self, uas: _Uas) -> None:
        for transmitter in uas.transmitters:
            self._by_transmitter.pop(transmitter, None)
        for key in uas.keys:
            self._by_key.pop(key, None)
        self._by_track.pop(uas.track_id, None)
        self.table.pop(uas.track_id)


class RemoteIdReceiver:
    """The bridge's input datagrams -> its scans (sans I/O; module rules 1-8)."""

    def __init__(self, config: RemoteIdConfig) -> None:
        self.rejections = RejectionCounter()
        self.tracker = RemoteIdTracker(config, rejections=self.rejections)
        self.datagrams = 0
        self._frames = MavlinkFrames(self.rejections)

    def feed(self, datagram: bytes, *, recv_ns: int) -> list[Track]:
        """Apply one datagram received at ``recv_ns``; never raises for any bytes."""
        self.datagrams += 1
        try:
            frame = decode_frame(datagram)
        except InputRejected as rejected:
            self.rejections.add(rejected)
            return []
        return self.tracker.feed(frame, recv_ns=recv_ns)

    def feed_mavlink(self, msg: Any, *, recv_ns: int) -> list[Track]:
        """Apply one pymavlink OPEN_DRONE_ID_BASIC_ID or OPEN_DRONE_ID_LOCATION message."""
        try:
            frame = frame_from_mavlink(msg)
        except InputRejected as rejected:
            self.rejections.add(rejected)
            return []
        return self.tracker.feed(frame, recv_ns=recv_ns)

    def feed_mavlink_bytes(self, data: bytes, *, recv_ns: int) -> list[Track]:
        """Parse MAVLink bytes; apply their OPEN_DRONE_ID_BASIC_ID / _LOCATION messages.

        Other messages are ignored; bytes that do not frame as MAVLink are counted
        ``malformed``. Never raises for any input.
        """
        tracks = []
        for msg in self._frames.parse(data):
            if msg.get_type() in _MAVLINK_KINDS:
                tracks.extend(self.feed_mavlink(msg, recv_ns=recv_ns))
        return tracks

    def scan(self, *, now_ns: int) -> tuple[Track, ...]:
        """Every UAS's fresh track at ``now_ns``."""
        return self.tracker.scan(now_ns=now_ns)


def frame_from_mavlink(msg: Any) -> Frame:
    """The frame of a MAVLink OPEN_DRONE_ID_BASIC_ID / _LOCATION message (MAVLink units).

    The transmitter is the message's ``id_or_mac`` (the sender's MAC for received Remote ID,
    zeros for the vehicle's own) followed by its system id, so two vehicles forwarding their own
    IDs stay apart.

    Raises
    ------
    InputRejected
        ``unknown_type`` for any other message.
    """
    kind = msg.get_type()
    if kind not in _MAVLINK_KINDS:
        raise InputRejected(TrackReason.UNKNOWN_TYPE, f"MAVLink {kind}")
    address = bytes(msg.id_or_mac)[:ADDRESS_SIZE].ljust(ADDRESS_SIZE, b"\x00")
    get_src = getattr(msg, "get_srcSystem", None)
    transmitter = address + bytes((int(get_src()) & 0xFF,)) if get_src is not None else address
    if kind == "OPEN_DRONE_ID_BASIC_ID":
        raw = bytes(msg.uas_id)
        id_type = int(msg.id_type)
        uas_id = raw.split(b"\x00", 1)[0] if id_type in _MAVLINK_TEXT_ID_TYPES else raw
        basic_id = BasicId(uas_id=uas_id, id_type=id_type, ua_type=int(msg.ua_type))
        return Frame(transmitter, (basic_id,))
    location = Location(
        status=int(msg.status),
        direction_deg=int(msg.direction) / 100.0,
        speed_horizontal_mps=int(msg.speed_horizontal) / 100.0,
        speed_vertical_mps=int(msg.speed_vertical) / 100.0,
        lat_deg=int(msg.latitude) * 1e-7,
        lon_deg=int(msg.longitude) * 1e-7,
        alt_pressure_m=float(msg.altitude_barometric),
        alt_geodetic_m=float(msg.altitude_geodetic),
        height_type=int(msg.height_reference),
        height_m=float(msg.height),
        horizontal_accuracy=int(msg.horizontal_accuracy),
        vertical_accuracy=int(msg.vertical_accuracy),
        baro_accuracy=int(msg.barometer_accuracy),
        speed_accuracy=int(msg.speed_accuracy),
        timestamp_s=float(msg.timestamp),
        timestamp_accuracy=int(msg.timestamp_accuracy),
    )
    return Frame(transmitter, (location,))
