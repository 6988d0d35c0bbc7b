"""Missions of a simulated autopilot: the upload/download protocol and the route pattern.

Upload (MAVLink mission protocol): MISSION_COUNT -> the vehicle requests every item with
MISSION_REQUEST_INT -> MISSION_ITEM_INT -> MISSION_ACK. Download: MISSION_REQUEST_LIST ->
MISSION_COUNT -> MISSION_REQUEST_INT/MISSION_REQUEST -> MISSION_ITEM_INT. ArduPilot keeps home
as item 0 (never flown); PX4 does not. Coordinates are degE7, altitude metres in the item's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import pymap3d

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_JUMP = 177
MAV_CMD_DO_CHANGE_SPEED = 178
NAV_COMMANDS = frozenset(
    {
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_NAV_LOITER_UNLIM,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        MAV_CMD_NAV_LAND,
        MAV_CMD_NAV_TAKEOFF,
    }
)
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """WGS-84 latitude/longitude (degrees) and altitude (metres, MSL)."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float

    @staticmethod
    def parse(text: str) -> GeoPoint:
        """``LAT,LON[,ALT]`` (altitude MSL, default 0)."""
        parts = [float(p) for p in text.split(",")]
        if len(parts) not in (2, 3) or not all(math.isfinite(p) for p in parts):
            raise ValueError(f"expected LAT,LON[,ALT], got {text!r}")
        if not (-90.0 <= parts[0] <= 90.0 and -180.0 <= parts[1] <= 180.0):
            raise ValueError(f"latitude/longitude out of range in {text!r}")
        return GeoPoint(parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One MISSION_ITEM_INT (x/y in degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1

    @property
    def is_nav(self) -> bool:
        """A navigation command (flown), as opposed to a DO command (executed at once)."""
        return self.command in NAV_COMMANDS


@dataclass(frozen=True, slots=True)
class Route:
    """The thesis's route-surveillance pattern: back and forth between two waypoints."""

    a: GeoPoint
    b: GeoPoint
    alt_rel_m: float
    """Altitude above home of both legs."""

    @staticmethod
    def leg(center: GeoPoint, *, course_deg: float, length_m: float, alt_rel_m: float) -> Route:
        """A leg of ``length_m`` through ``center`` flown first along ``course_deg`` (true)."""
        half = 0.5 * length_m
        c = math.radians(course_deg)
        a = pymap3d.ned2geodetic(
            -half * math.cos(c),
            -half * math.sin(c),
            0.0,
            center.lat_deg,
            center.lon_deg,
            center.alt_msl_m,
        )
        b = pymap3d.ned2geodetic(
            half * math.cos(c),
            half * math.sin(c),
            0.0,
            center.lat_deg,
            center.lon_deg,
            center.alt_msl_m,
        )
        return Route(
            GeoPoint(float(a[0]), float(a[1]), center.alt_msl_m),
            GeoPoint(float(b[0]), float(b[1]), center.alt_msl_m),
            alt_rel_m,
        )

    def mission(self, *, home: GeoPoint, with_home: bool) -> list[MissionItem]:
        """Mission items: [home,] take-off, WP A, WP B, DO_JUMP to A forever."""

        def at(frame: int, command: int, p: GeoPoint, z: float) -> MissionItem:
            return MissionItem(0, frame, command, x=_e7(p.lat_deg), y=_e7(p.lon_deg), z=z)

        rel = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        items = (
            [at(MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, home, home.alt_msl_m)] if with_home else []
        )
        items.append(at(rel, MAV_CMD_NAV_TAKEOFF, self.a, self.alt_rel_m))
        first = len(items)
        items += [at(rel, MAV_CMD_NAV_WAYPOINT, p, self.alt_rel_m) for p in (self.a, self.b)]
        items.append(
            MissionItem(0, MAV_FRAME_MISSION, MAV_CMD_DO_JUMP, param1=float(first), param2=-1.0)
        )
        return [replace(item, seq=seq) for seq, item in enumerate(items)]


def _e7(deg: float) -> int:
    return round(deg * 1e7)


# --------------------------------------------------------------------------------- protocol
@dataclass(slots=True)
class Upload:
    """An upload in progress from one client."""

    count: int
    partner: tuple[int, int]
    mission_type: int
    items: list[MissionItem]
    last_request_s: float
    retries: int = 0

    @property
    def next_seq(self) -> int:
        """The item the vehicle asks for next."""
        return len(self.items)


class MissionRunner:
    """Which item AUTO flies: advances over DO commands, counts DO_JUMP repeats."""

    def __init__(self, items: list[MissionItem], *, first_seq: int) -> None:
        self.items = items
        self.first_seq = first_seq
        self.current_seq = first_seq
        self._jumps_done: dict[int, int] = {}
        self.finished = False
        self.speed_override_mps: float | None = None
        self.settle()

    def restart(self) -> None:
        """Start again from the first item (MISSION_START, new upload)."""
        self.current_seq = self.first_seq
        self._jumps_done.clear()
        self.finished = False
        self.settle()

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT; False if out of range."""
        if not (self.first_seq <= seq < len(self.items)):
            return False
        self.current_seq = seq
        self.finished = False
        self.settle()
        return True

    def current(self) -> MissionItem | None:
        """The navigation item being flown, None when the mission is over or empty."""
        if self.finished or self.current_seq >= len(self.items):
            return None
        return self.items[self.current_seq]

    def reached(self) -> None:
        """The current navigation item is done: move on."""
        self.current_seq += 1
        self.settle()

    def settle(self) -> None:
        """Execute DO commands until the current item is a navigation one (or the end)."""
        for _ in range(4 * len(self.items) + 4):
            if self.current_seq >= len(self.items):
                self.finished = True
                self.current_seq = max(len(self.items) - 1, self.first_seq)
                return
            item = self.items[self.current_seq]
            if item.is_nav:
                return
            if item.command == MAV_CMD_DO_JUMP:
                target, repeat = int(item.param1), int(item.param2)
                done = self._jumps_done.get(item.seq, 0)
                if repeat < 0 or done < repeat:
                    self._jumps_done[item.seq] = done + 1
                    self.current_seq = target if target >= self.first_seq else self.first_seq
                    continue
            elif item.command == MAV_CMD_DO_CHANGE_SPEED and item.param2 > 0.0:
                self.speed_override_mps = item.param2
            self.current_seq += 1
        self.finished = True
