"""ADS-B traffic (MAVLink ADSB_VEHICLE) as bus tracks: WGS-84 deg, metres MSL, NED m/s, UTC ns.

An autopilot forwarding its ADS-B receiver, or a standalone receiver that speaks MAVLink (e.g. a
uAvionix pingRX), sends one ADSB_VEHICLE per aircraft heard. :func:`adsb_track` turns one into a
:class:`~swarm_ca.io.messages.Track`; :class:`AdsbReceiver` does it for a MAVLink byte stream and
keeps the scan of one receiver. Both are sans-I/O: bytes and receive times in, tracks out.

Rules
-----
1. Input is the content of one ADSB_VEHICLE (MAVLink common.xml): from a pymavlink message
   (:func:`adsb_from_mavlink`) or the autopilot link's ``AdsbReport`` (:func:`adsb_from_report`),
   held in SI units as :class:`AdsbVehicle`.
2. Checks, in this order, each rejecting the report with one reason: ``missing_flags`` (all of
   VALID_COORDS, VALID_ALTITUDE, VALID_HEADING and VALID_VELOCITY are needed), ``no_address``
   (ICAO address 0), ``non_finite``, ``range`` (an address beyond 24 bits, latitude, longitude or
   altitude beyond the bus limits, a heading outside [0, 360) degrees, a negative horizontal
   speed, a speed above ``MAX_TRACK_SPEED_MPS``), ``altitude_type`` (neither PRESSURE_QNH nor
   GEOMETRIC), ``stale`` (``tslc`` beyond ``max_age_s``).
3. ``track_id`` and ``icao_address`` are the ICAO address; ``source`` is ``"adsb"``. The ICAO map
   (the own aircraft's and the fleet's transponders -> fleet vehicle ids) sets
   ``vehicle_id_hint``, so that the world model's rule 4 suppresses own echoes and fleet
   duplicates.
4. Altitude datum. MAVLink defines ``altitude`` as "Altitude (ASL)" whatever the type, and the wire
   carries metres above mean sea level: PRESSURE_QNH (barometric altitude set to the local QNH,
   the altimeter's estimate of MSL height) is used as MSL with the pressure sigma; GEOMETRIC (GNSS)
   is used as MSL too, unless the receiver is configured as reporting the WGS-84 ellipsoidal height
   there (``geometric_datum="hae"``, as DO-260B's geometric altitude is): then
   MSL = HAE - N, with N the configured geoid undulation at the site.
5. Velocity: ``heading`` is the course over ground (cdeg clockwise from true north),
   ``hor_velocity`` the speed along it (cm/s), ``ver_velocity`` the climb (cm/s, up positive), so
   NED down = -climb. Without VERTICAL_VELOCITY_VALID the climb is taken as 0 with
   ``unknown_climb_sigma_mps``.
6. Time of validity = receive time - ``tslc`` (whole seconds since the receiver last heard the
   aircraft; it truncates, so a track is up to 1 s older than stated at worst).
7. Uncertainty: ADSB_VEHICLE carries no NACp/NACv/GVA, so configured 1-sigma values are used.
   The defaults are the least that 14 CFR 91.227 lets an ADS-B Out aircraft transmit, converted
   with :mod:`~swarm_ca.io.tracks.kinematics` rule 2: NACp >= 8 (EPU < 0.05 NM = 92.6 m, 95 %
   radius) -> sigma_h = 92.6 / 2.448 = 37.8 m; NACv >= 1 (horizontal velocity error < 10 m/s,
   95 %) -> 10 / 2.448 = 4.1 m/s, vertical rate error < 50 ft/s = 15.24 m/s, 95 %
   -> 15.24 / 1.960 = 7.8 m/s. Vertically: GEOMETRIC at GVA 2 (< 45 m, 95 %)
   -> 45 / 1.960 = 23.0 m; PRESSURE_QNH at the +-125 ft (38.1 m) correspondence tolerance of an
   altitude encoder (TSO-C88b) taken as a 95 % bound -> 38.1 / 1.960 = 19.4 m.
8. A scan of :class:`AdsbReceiver` is every fresh report of that receiver (scan rules of
   :mod:`~swarm_ca.io.tracks.scan`): the latest per ICAO address, none older than ``max_age_s``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Final, Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from swarm_ca.io.autopilot.types import AdsbReport
from swarm_ca.io.keys import MAX_ENTITY_ID
from swarm_ca.io.messages import (
    ALT_MAX_MSL_M,
    ALT_MIN_MSL_M,
    LAT_LIMIT_DEG,
    LON_LIMIT_DEG,
    MAX_POS_SIGMA_M,
    MAX_TRACK_SPEED_MPS,
    MAX_VEL_SIGMA_MPS,
    Track,
)
from swarm_ca.io.tracks.kinematics import (
    ned_from_course,
    sigma_from_95_horizontal,
    sigma_from_95_vertical,
)
from swarm_ca.io.tracks.mavlink_frames import MavlinkFrames
from swarm_ca.io.tracks.scan import (
    InputRejected,
    RejectionCounter,
    ScanTable,
    TrackReason,
    check_sigma,
)

SOURCE: Final = "adsb"
MAX_ICAO_ADDRESS: Final = 0xFFFFFF
ALTITUDE_TYPE_PRESSURE_QNH: Final = int(mavlink.ADSB_ALTITUDE_TYPE_PRESSURE_QNH)
ALTITUDE_TYPE_GEOMETRIC: Final = int(mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC)
REQUIRED_FLAGS: Final = {
    "VALID_COORDS": int(mavlink.ADSB_FLAGS_VALID_COORDS),
    "VALID_ALTITUDE": int(mavlink.ADSB_FLAGS_VALID_ALTITUDE),
    "VALID_HEADING": int(mavlink.ADSB_FLAGS_VALID_HEADING),
    "VALID_VELOCITY": int(mavlink.ADSB_FLAGS_VALID_VELOCITY),
}
FLAG_VERTICAL_VELOCITY_VALID: Final = int(mavlink.ADSB_FLAGS_VERTICAL_VELOCITY_VALID)
_NS_PER_S: Final = 1_000_000_000

GeometricDatum = Literal["msl", "hae"]


@dataclass(frozen=True, slots=True)
class AdsbVehicle:
    """The content of one ADSB_VEHICLE in SI units (rule 1).

    Attributes
    ----------
    icao_address : int
        24-bit ICAO address.
    lat_deg, lon_deg : float
        WGS-84 latitude and longitude, degrees.
    altitude_type : int
        ADSB_ALTITUDE_TYPE: 0 pressure (QNH), 1 geometric (GNSS).
    alt_m : float
        Altitude as sent (see rule 4 for its datum), metres.
    heading_deg : float
        Course over ground, degrees clockwise from true north.
    hor_speed_mps : float
        Horizontal speed, m/s.
    ver_speed_mps : float
        Vertical speed, m/s, up positive.
    tslc_s : int
        Seconds since the receiver last heard the aircraft.
    flags : int
        ADSB_FLAGS bit set.
    callsign : str
        Callsign, without padding.
    system_id : int
        MAVLink system id of the sender (0 when unknown).
    """

    icao_address: int
    lat_deg: float
    lon_deg: float
    altitude_type: int
    alt_m: float
    heading_deg: float
    hor_speed_mps: float
    ver_speed_mps: float
    tslc_s: int
    flags: int
    callsign: str = ""
    system_id: int = 0


def adsb_from_mavlink(msg: Any) -> AdsbVehicle:
    """The :class:`AdsbVehicle` of a pymavlink ADSB_VEHICLE message (units as in MAVLink)."""
    callsign = msg.callsign
    if not isinstance(callsign, str):
        callsign = bytes(callsign).decode("ascii", "replace")
    get_src = getattr(msg, "get_srcSystem", None)
    return AdsbVehicle(
        icao_address=int(msg.ICAO_address),
        lat_deg=int(msg.lat) * 1e-7,
        lon_deg=int(msg.lon) * 1e-7,
        altitude_type=int(msg.altitude_type),
        alt_m=int(msg.altitude) * 1e-3,
        heading_deg=int(msg.heading) * 1e-2,
        hor_speed_mps=int(msg.hor_velocity) * 1e-2,
        ver_speed_mps=int(msg.ver_velocity) * 1e-2,
        tslc_s=int(msg.tslc),
        flags=int(msg.flags),
        callsign=callsign.rstrip("\x00 "),
        system_id=int(get_src()) if get_src is not None else 0,
    )


def adsb_from_report(report: AdsbReport) -> AdsbVehicle:
    """The :class:`AdsbVehicle` of the autopilot link's ``AdsbReport`` (the same fields)."""
    return AdsbVehicle(
        icao_address=report.icao_address,
        lat_deg=report.lat_deg,
        lon_deg=report.lon_deg,
        altitude_type=report.altitude_type,
        alt_m=report.alt_m,
        heading_deg=report.heading_deg,
        hor_speed_mps=report.hor_speed_mps,
        ver_speed_mps=report.ver_speed_mps,
        tslc_s=report.tslc_s,
        flags=report.flags,
        callsign=report.callsign,
    )


@dataclass(frozen=True, slots=True)
class AdsbConfig:
    """How ADSB_VEHICLE reports become tracks (module rules 3, 4, 7; SI units).

    Attributes
    ----------
    icao_to_vehicle : mapping of int to int
        ICAO address -> fleet vehicle id, for the own aircraft and every fleet aircraft with a
        transponder (rule 3).
    max_age_s : float
        Reports (and tracks in a scan) older than this are not used, s.
    max_future_s : float
        Tracks stamped further ahead of the scan than this are dropped, s.
    geometric_datum : {"msl", "hae"}
        What a GEOMETRIC altitude is measured from (rule 4).
    geoid_undulation_m : float
        N, the geoid's height above the WGS-84 ellipsoid at the site (EGM96), m; used with
        ``geometric_datum="hae"``.
    pos_sigma_h_m, vel_sigma_h_mps, vel_sigma_v_mps : float
        1-sigma horizontal position, horizontal and vertical velocity uncertainty (rule 7).
    pos_sigma_v_geometric_m, pos_sigma_v_pressure_m : float
        1-sigma altitude uncertainty per altitude type (rule 7), m.
    unknown_climb_sigma_mps : float
        1-sigma vertical velocity uncertainty when the report has no vertical velocity, m/s.
    """

    icao_to_vehicle: Mapping[int, int] = field(default_factory=dict)
    max_age_s: float = 3.0
    max_future_s: float = 0.5
    geometric_datum: GeometricDatum = "msl"
    geoid_undulation_m: float = 0.0
    pos_sigma_h_m: float = sigma_from_95_horizontal(92.6)
    vel_sigma_h_mps: float = sigma_from_95_horizontal(10.0)
    vel_sigma_v_mps: float = sigma_from_95_vertical(15.24)
    pos_sigma_v_geometric_m: float = sigma_from_95_vertical(45.0)
    pos_sigma_v_pressure_m: float = sigma_from_95_vertical(38.1)
    unknown_climb_sigma_mps: float = 10.0

    def __post_init__(self) -> None:
        mapping = {}
        for icao, vehicle_id in self.icao_to_vehicle.items():
            if not (isinstance(icao, int) and 1 <= icao <= MAX_ICAO_ADDRESS):
                raise ValueError(f"ICAO address must be in 0x000001..0xFFFFFF, got {icao!r}")
            if not (isinstance(vehicle_id, int) and 1 <= vehicle_id <= MAX_ENTITY_ID):
                raise ValueError(f"vehicle id must be in 1..{MAX_ENTITY_ID}, got {vehicle_id!r}")
            mapping[icao] = vehicle_id
        object.__setattr__(self, "icao_to_vehicle", MappingProxyType(mapping))
        if not (math.isfinite(self.max_age_s) and self.max_age_s > 0.0):
            raise ValueError(f"max_age_s must be > 0, got {self.max_age_s}")
        if not (math.isfinite(self.max_future_s) and self.max_future_s >= 0.0):
            raise ValueError(f"max_future_s must be >= 0, got {self.max_future_s}")
        if self.geometric_datum not in ("msl", "hae"):
            raise ValueError(
                f"geometric_datum must be 'msl' or 'hae', got {self.geometric_datum!r}"
            )
        if not (math.isfinite(self.geoid_undulation_m) and abs(self.geoid_undulation_m) <= 150.0):
            raise ValueError(
                f"geoid_undulation_m must be within +-150 m, got {self.geoid_undulation_m}"
            )
        for name in ("pos_sigma_h_m", "pos_sigma_v_geometric_m", "pos_sigma_v_pressure_m"):
            check_sigma(name, getattr(self, name), MAX_POS_SIGMA_M)
        for name in ("vel_sigma_h_mps", "vel_sigma_v_mps", "unknown_climb_sigma_mps"):
            check_sigma(name, getattr(self, name), MAX_VEL_SIGMA_MPS)


def _missing_flags(flags: int) -> list[str]:
    return [name for name, bit in REQUIRED_FLAGS.items() if not flags & bit]


def adsb_track(report: AdsbVehicle, *, recv_ns: int, config: AdsbConfig) -> Track:
    """The track of one ADS-B report received at ``recv_ns`` (module rules 2-7).

    Parameters
    ----------
    report : AdsbVehicle
        The ADSB_VEHICLE content.
    recv_ns : int
        UTC time the report was received, ns.
    config : AdsbConfig
        Datum, uncertainty and echo map.

    Returns
    -------
    Track
        A track that passes the bus's validation.

    Raises
    ------
    InputRejected
        With the first reason of rule 2 that applies.
    """
    missing = _missing_flags(report.flags)
    if missing:
        raise InputRejected(
            TrackReason.MISSING_FLAGS,
            f"ICAO {report.icao_address:06X}: flags 0x{report.flags:04X} lack {', '.join(missing)}",
        )
    if report.icao_address == 0:
        raise InputRejected(TrackReason.NO_ADDRESS, "ICAO address 0")
    floats = (
        report.lat_deg,
        report.lon_deg,
        report.alt_m,
        report.heading_deg,
        report.hor_speed_mps,
        report.ver_speed_mps,
    )
    if not all(math.isfinite(v) for v in floats):
        raise InputRejected(TrackReason.NON_FINITE, f"ICAO {report.icao_address:06X}: {floats}")
    name = f"ICAO {report.icao_address:06X}"
    alt_msl_m = report.alt_m
    if report.altitude_type == ALTITUDE_TYPE_GEOMETRIC and config.geometric_datum == "hae":
        alt_msl_m = report.alt_m - config.geoid_undulation_m
    speed_mps = math.hypot(report.hor_speed_mps, report.ver_speed_mps)
    for ok, what in (
        (0 < report.icao_address <= MAX_ICAO_ADDRESS, "address beyond 24 bits"),
        (abs(report.lat_deg) <= LAT_LIMIT_DEG, f"latitude {report.lat_deg}"),
        (abs(report.lon_deg) <= LON_LIMIT_DEG, f"longitude {report.lon_deg}"),
        (ALT_MIN_MSL_M <= alt_msl_m <= ALT_MAX_MSL_M, f"altitude {alt_msl_m:.1f} m MSL"),
        (0.0 <= report.heading_deg < 360.0, f"heading {report.heading_deg} deg"),
        (report.hor_speed_mps >= 0.0, f"horizontal speed {report.hor_speed_mps} m/s"),
        (speed_mps <= MAX_TRACK_SPEED_MPS, f"speed {speed_mps:.1f} m/s"),
    ):
        if not ok:
            raise InputRejected(TrackReason.RANGE, f"{name}: {what}")
    if report.altitude_type == ALTITUDE_TYPE_PRESSURE_QNH:
        sigma_v_m = config.pos_sigma_v_pressure_m
    elif report.altitude_type == ALTITUDE_TYPE_GEOMETRIC:
        sigma_v_m = config.pos_sigma_v_geometric_m
    else:
        raise InputRejected(
            TrackReason.ALTITUDE_TYPE, f"{name}: altitude type {report.altitude_type}"
        )
    if report.tslc_s < 0 or report.tslc_s > config.max_age_s:
        raise InputRejected(TrackReason.STALE, f"{name}: last heard {report.tslc_s} s ago")
    has_climb = bool(report.flags & FLAG_VERTICAL_VELOCITY_VALID)
    return Track(
        track_id=report.icao_address,
        lat_deg=report.lat_deg,
        lon_deg=report.lon_deg,
        alt_msl_m=alt_msl_m,
        vel_ned_mps=ned_from_course(
            course_deg=report.heading_deg,
            speed_h_mps=report.hor_speed_mps,
            climb_mps=report.ver_speed_mps if has_climb else 0.0,
        ),
        pos_sigma_h_m=config.pos_sigma_h_m,
        pos_sigma_v_m=sigma_v_m,
        vel_sigma_h_mps=config.vel_sigma_h_mps,
        vel_sigma_v_mps=config.vel_sigma_v_mps if has_climb else config.unknown_climb_sigma_mps,
        t_valid_ns=recv_ns - report.tslc_s * _NS_PER_S,
        source=SOURCE,
        icao_address=report.icao_address,
        vehicle_id_hint=config.icao_to_vehicle.get(report.icao_address),
    )


class AdsbReceiver:
    """One ADS-B receiver's MAVLink byte stream -> its scans (sans I/O; module rules 1-8).

    Parameters
    ----------
    config : AdsbConfig
        Conversion settings.
    system_id : int or None
        Only ADSB_VEHICLE sent by this MAVLink system counts (a link may carry several
        receivers); any system by default.
    """

    def __init__(self, config: AdsbConfig, *, system_id: int | None = None) -> None:
        self.config = config
        self.system_id = system_id
        self.rejections = RejectionCounter()
        self.table = ScanTable(
            max_age_ns=round(config.max_age_s * _NS_PER_S),
            max_future_ns=round(config.max_future_s * _NS_PER_S),
            rejections=self.rejections,
        )
        self._frames = MavlinkFrames(self.rejections)
        self.messages = 0
        self.adsb_messages = 0

    def feed(self, data: bytes, *, recv_ns: int) -> list[Track]:
        """Parse MAVLink bytes received at ``recv_ns``; the tracks they produced.

        Bytes that do not frame as MAVLink are counted ``malformed``; every ADSB_VEHICLE either
        becomes a track or is counted with its reason. Never raises for any input.
        """
        tracks = []
        for msg in self._frames.parse(data):
            self.messages += 1
            if msg.get_type() != "ADSB_VEHICLE":
                continue
            if self.system_id is not None and msg.get_srcSystem() != self.system_id:
                continue
            self.adsb_messages += 1
            track = self.put(adsb_from_mavlink(msg), recv_ns=recv_ns)
            if track is not None:
                tracks.append(track)
        return tracks

    def put(self, report: AdsbVehicle, *, recv_ns: int) -> Track | None:
        """Convert and hold one report; the track, or ``None`` when it was rejected (counted)."""
        try:
            track = adsb_track(report, recv_ns=recv_ns, config=self.config)
            self.table.put(track)
        except InputRejected as rejected:
            self.rejections.add(rejected)
            return None
        return track

    def scan(self, *, now_ns: int) -> tuple[Track, ...]:
        """Every fresh track of this receiver at ``now_ns`` (rule 8)."""
        return self.table.scan(now_ns=now_ns)
