"""Records the autopilot link hands out: telemetry, events, avoidance states (SI, NED, WGS-84).

Times: ``*_monotonic_s`` are the host's ``time.monotonic()`` (or the injected clock's) seconds;
``*_boot_ms`` the autopilot's own time since boot as it stamped the message; ``stamp_ns`` UTC
nanoseconds of validity (the wire convention of DESIGN.md §2).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from swarm_ca.io.autopilot.modes import Firmware


class AvoidanceState(enum.Enum):
    """Who flies the vehicle: see the rules of :mod:`swarm_ca.io.autopilot.avoidance`."""

    IDLE = "idle"
    """The autopilot flies its mission (or what someone else chose); the link commands nothing."""
    ENTERING = "entering"
    """The switch to the guided/offboard mode is requested; setpoints may already stream."""
    ACTIVE = "active"
    """The vehicle is in the guided/offboard mode and flies the streamed setpoints."""
    RETURNING = "returning"
    """Streaming stopped; the hand-back to the mission mode is requested."""
    YIELDED = "yielded"
    """Someone else changed the mode during avoidance: the link commands nothing until the
    caller ends the encounter (:meth:`AutopilotLink.end_encounter`)."""


class ModeSource(enum.Enum):
    """Who changed the flight mode, as far as the link can tell."""

    US = "us"
    OTHER = "other"
    """A pilot, a ground station, a failsafe or the autopilot's own logic."""


@dataclass(frozen=True, slots=True)
class Telemetry:
    """The latest state of one vehicle, assembled from its MAVLink stream.

    ``vel_ned_mps`` is velocity over ground; ``yaw_rad`` the heading, clockwise from north;
    ``alt_msl_m`` above mean sea level, ``alt_rel_home_m`` above home. Fields whose message has
    not arrived yet are None.
    """

    vehicle_id: int
    system_id: int
    firmware: Firmware
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    alt_rel_home_m: float
    vel_ned_mps: tuple[float, float, float]
    position_monotonic_s: float
    """Time of validity of the position on the host's clock (boot time mapped through the
    lower envelope of observed delays; see :class:`BootClock`)."""
    position_boot_ms: int
    position_stamp_ns: int
    mode: str
    custom_mode: int
    armed: bool
    heartbeat_monotonic_s: float
    roll_rad: float | None = None
    pitch_rad: float | None = None
    yaw_rad: float | None = None
    attitude_boot_ms: int | None = None
    groundspeed_mps: float | None = None
    airspeed_mps: float | None = None
    climb_mps: float | None = None
    mission_seq: int | None = None
    home_alt_msl_m: float | None = None

    @property
    def course_rad(self) -> float:
        """Course over ground, counter-clockwise from east (the core's alpha, ENU)."""
        return math.atan2(self.vel_ned_mps[0], self.vel_ned_mps[1])

    @property
    def speed_mps(self) -> float:
        """Speed over ground (3-D)."""
        n, e, d = self.vel_ned_mps
        return math.sqrt(n * n + e * e + d * d)


@dataclass(frozen=True, slots=True)
class AdsbReport:
    """One ADSB_VEHICLE as received (SI units; heading clockwise from north)."""

    vehicle_id: int
    icao_address: int
    callsign: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    altitude_type: int
    """ADSB_VEHICLE's ``altitude_type``: 0 pressure (QNH), 1 geometric (GNSS)."""
    heading_deg: float
    hor_speed_mps: float
    ver_speed_mps: float
    tslc_s: int
    flags: int
    received_monotonic_s: float


# ----------------------------------------------------------------------------- events
@dataclass(frozen=True, slots=True)
class ModeChanged:
    """The vehicle's HEARTBEAT shows a new mode."""

    vehicle_id: int
    mode: str
    previous: str | None
    by: ModeSource
    monotonic_s: float


@dataclass(frozen=True, slots=True)
class AvoidanceChanged:
    """The link's avoidance state changed."""

    vehicle_id: int
    state: AvoidanceState
    previous: AvoidanceState
    reason: str
    monotonic_s: float


@dataclass(frozen=True, slots=True)
class LinkStatus:
    """Heartbeats of a vehicle stopped (``connected`` False) or came back."""

    vehicle_id: int
    connected: bool
    monotonic_s: float


@dataclass(frozen=True, slots=True)
class CommandRejected:
    """A command was answered with something other than ACCEPTED, or never answered."""

    vehicle_id: int
    command: int
    result: int | None
    """MAV_RESULT, or None for no answer after every retry."""
    monotonic_s: float


LinkEvent = ModeChanged | AvoidanceChanged | LinkStatus | CommandRejected


@dataclass(frozen=True, slots=True)
class AvoidanceOutcome:
    """How a request to enter or end avoidance finished."""

    state: AvoidanceState
    reason: str


class LinkError(Exception):
    """The link cannot do what was asked (bad URL, closed, unknown vehicle)."""
