"""Flight modes of the autopilots the link commands: numbers, names, and which mode is which.

ArduCopter and ArduPlane put the mode number in HEARTBEAT.custom_mode (shared MAVLINK.md);
PX4 packs main_mode << 16 | sub_mode << 24 (``px4_custom_mode.h``). Names are the firmwares' own
(PX4 as MAVSDK/QGroundControl spell them: ``AUTO.MISSION``, ``OFFBOARD``).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_FIXED_WING = 1
_MULTIROTOR_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29, 35})  # quad, coax, heli, hexa, octo...


class Firmware(enum.Enum):
    """Which autopilot (and airframe) a system id is."""

    ARDUCOPTER = "arducopter"
    ARDUPLANE = "arduplane"
    PX4 = "px4"
    UNKNOWN = "unknown"


def firmware_from_heartbeat(*, autopilot: int, mav_type: int) -> Firmware:
    """The firmware a HEARTBEAT's autopilot and type fields announce."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return Firmware.PX4
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        if mav_type == MAV_TYPE_FIXED_WING:
            return Firmware.ARDUPLANE
        if mav_type in _MULTIROTOR_TYPES:
            return Firmware.ARDUCOPTER
    return Firmware.UNKNOWN


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """HEARTBEAT.custom_mode of a PX4 main/sub mode."""
    return (main_mode << 16) | (sub_mode << 24)


@dataclass(frozen=True, slots=True)
class ModeTable:
    """One firmware's modes and the roles the link gives them."""

    names: dict[int, str]
    mission: str
    """Where a mission is flown and where avoidance hands back to (thesis: NAV)."""
    guided: str
    """Where external setpoints are flown during avoidance (thesis: MANUAL)."""

    def name_of(self, custom_mode: int) -> str:
        """The mode's name, or ``MODE(<number>)`` if unknown."""
        return self.names.get(custom_mode, f"MODE({custom_mode})")

    def number_of(self, name: str) -> int:
        """The custom_mode of a mode name; KeyError if unknown."""
        for number, n in self.names.items():
            if n == name:
                return number
        raise KeyError(name)


ARDUCOPTER_MODES = ModeTable(
    names={
        0: "STABILIZE",
        1: "ACRO",
        2: "ALT_HOLD",
        3: "AUTO",
        4: "GUIDED",
        5: "LOITER",
        6: "RTL",
        7: "CIRCLE",
        9: "LAND",
        11: "DRIFT",
        13: "SPORT",
        16: "POSHOLD",
        17: "BRAKE",
        18: "THROW",
        21: "SMART_RTL",
        27: "AUTO_RTL",
    },
    mission="AUTO",
    guided="GUIDED",
)
ARDUPLANE_MODES = ModeTable(
    names={
        0: "MANUAL",
        1: "CIRCLE",
        2: "STABILIZE",
        3: "TRAINING",
        4: "ACRO",
        5: "FBWA",
        6: "FBWB",
        7: "CRUISE",
        8: "AUTOTUNE",
        10: "AUTO",
        11: "RTL",
        12: "LOITER",
        13: "TAKEOFF",
        14: "AVOID_ADSB",
        15: "GUIDED",
    },
    mission="AUTO",
    guided="GUIDED",
)
PX4_MODES = ModeTable(
    names={
        px4_custom_mode(1): "MANUAL",
        px4_custom_mode(2): "ALTCTL",
        px4_custom_mode(3): "POSCTL",
        px4_custom_mode(4, 1): "AUTO.READY",
        px4_custom_mode(4, 2): "AUTO.TAKEOFF",
        px4_custom_mode(4, 3): "AUTO.LOITER",
        px4_custom_mode(4, 4): "AUTO.MISSION",
        px4_custom_mode(4, 5): "AUTO.RTL",
        px4_custom_mode(4, 6): "AUTO.LAND",
        px4_custom_mode(5): "ACRO",
        px4_custom_mode(6): "OFFBOARD",
        px4_custom_mode(7): "STABILIZED",
    },
    mission="AUTO.MISSION",
    guided="OFFBOARD",
)
_TABLES = {
    Firmware.ARDUCOPTER: ARDUCOPTER_MODES,
    Firmware.ARDUPLANE: ARDUPLANE_MODES,
    Firmware.PX4: PX4_MODES,
}


def mode_table(firmware: Firmware) -> ModeTable | None:
    """The mode table of a firmware (None when unknown)."""
    return _TABLES.get(firmware)


def set_mode_params(firmware: Firmware, custom_mode: int) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE p1-p3 for a custom mode (p1 = 1, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)."""
    if firmware is Firmware.PX4:
        return (1.0, float((custom_mode >> 16) & 0xFF), float((custom_mode >> 24) & 0xFF))
    return (1.0, float(custom_mode), 0.0)
