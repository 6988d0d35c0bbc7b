"""What each simulated autopilot looks like on the wire: mode numbers, HEARTBEAT fields, caps.

The numbers are the ones observed on ArduPilot SITL (shared MAVLINK.md) and PX4's public
``px4_custom_mode.h`` (custom_mode = main_mode << 16 | sub_mode << 24). They are written out here
on purpose rather than imported from ``swarm_ca.io.autopilot``: the simulated vehicle is the
conformance reference for that adapter, so the two must not share one (possibly wrong) table.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

# MAV_AUTOPILOT and MAV_TYPE values used in HEARTBEAT.
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2


class Behaviour(enum.Enum):
    """What the simulated autopilot does in a mode (one implementation serves every firmware)."""

    HOLD = "hold"  # copter: hold position; plane: loiter around the hold point
    MISSION = "mission"
    GUIDED = "guided"
    RTL = "rtl"
    LAND = "land"
    TAKEOFF = "takeoff"
    BRAKE = "brake"  # copter: stop as fast as possible, then hold
    WINGS_LEVEL = "wings_level"  # plane FBWA with centred sticks: hold heading and altitude
    MANUAL = "manual"  # no pilot in the loop: like HOLD for the sim


@dataclass(frozen=True, slots=True)
class Mode:
    """One flight mode: its wire number, its name and its simulated behaviour."""

    number: int
    name: str
    behaviour: Behaviour


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4's HEARTBEAT.custom_mode for a main/sub mode (``px4_custom_mode.h``)."""
    return (main_mode << 16) | (sub_mode << 24)


PX4_MAIN_MANUAL = 1
PX4_MAIN_ALTCTL = 2
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_ACRO = 5
PX4_MAIN_OFFBOARD = 6
PX4_MAIN_STABILIZED = 7
PX4_SUB_AUTO_READY = 1
PX4_SUB_AUTO_TAKEOFF = 2
PX4_SUB_AUTO_LOITER = 3
PX4_SUB_AUTO_MISSION = 4
PX4_SUB_AUTO_RTL = 5
PX4_SUB_AUTO_LAND = 6

B = Behaviour
COPTER_MODES: tuple[Mode, ...] = (
    Mode(0, "STABILIZE", B.MANUAL),
    Mode(2, "ALT_HOLD", B.HOLD),
    Mode(3, "AUTO", B.MISSION),
    Mode(4, "GUIDED", B.GUIDED),
    Mode(5, "LOITER", B.HOLD),
    Mode(6, "RTL", B.RTL),
    Mode(9, "LAND", B.LAND),
    Mode(16, "POSHOLD", B.HOLD),
    Mode(17, "BRAKE", B.BRAKE),
)
PLANE_MODES: tuple[Mode, ...] = (
    Mode(0, "MANUAL", B.WINGS_LEVEL),
    Mode(2, "STABILIZE", B.WINGS_LEVEL),
    Mode(5, "FBWA", B.WINGS_LEVEL),
    Mode(6, "FBWB", B.WINGS_LEVEL),
    Mode(7, "CRUISE", B.WINGS_LEVEL),
    Mode(10, "AUTO", B.MISSION),
    Mode(11, "RTL", B.RTL),
    Mode(12, "LOITER", B.HOLD),
    Mode(13, "TAKEOFF", B.TAKEOFF),
    Mode(15, "GUIDED", B.GUIDED),
)
PX4_MODES: tuple[Mode, ...] = (
    Mode(px4_custom_mode(PX4_MAIN_MANUAL), "MANUAL", B.MANUAL),
    Mode(px4_custom_mode(PX4_MAIN_STABILIZED), "STABILIZED", B.MANUAL),
    Mode(px4_custom_mode(PX4_MAIN_ALTCTL), "ALTCTL", B.HOLD),
    Mode(px4_custom_mode(PX4_MAIN_POSCTL), "POSCTL", B.HOLD),
    Mode(px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_READY), "AUTO.READY", B.HOLD),
    Mode(px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_TAKEOFF), "AUTO.TAKEOFF", B.TAKEOFF),
    Mode(px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER), "AUTO.LOITER", B.HOLD),
    Mode(px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_MISSION), "AUTO.MISSION", B.MISSION),
    Mode(px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_RTL), "AUTO.RTL", B.RTL),
    Mode(px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND), "AUTO.LAND", B.LAND),
    Mode(px4_custom_mode(PX4_MAIN_OFFBOARD), "OFFBOARD", B.GUIDED),
)


@dataclass(frozen=True, slots=True)
class Personality:
    """A firmware and airframe as seen on the wire."""

    name: str
    autopilot: int
    mav_type: int
    fixed_wing: bool
    modes: tuple[Mode, ...]
    boot_mode: str
    mission_mode: str
    guided_mode: str
    hold_mode: str
    rtl_mode: str
    land_mode: str
    telemetry_max_hz: float
    """Highest rate a stream is delivered at; faster requests are ACKed but get this."""
    mission_has_home: bool
    """ArduPilot keeps home as mission item 0; PX4 does not."""

    def mode_named(self, name: str) -> Mode:
        """The mode called ``name``; KeyError if this firmware has none."""
        for m in self.modes:
            if m.name == name:
                return m
        raise KeyError(name)

    def mode_numbered(self, number: int) -> Mode | None:
        """The mode with custom_mode ``number``, or None."""
        for m in self.modes:
            if m.number == number:
                return m
        return None

    @property
    def is_px4(self) -> bool:
        """True for the PX4 personality."""
        return self.autopilot == MAV_AUTOPILOT_PX4


ARDUCOPTER = Personality(
    name="copter",
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    mav_type=MAV_TYPE_QUADROTOR,
    fixed_wing=False,
    modes=COPTER_MODES,
    boot_mode="STABILIZE",
    mission_mode="AUTO",
    guided_mode="GUIDED",
    hold_mode="LOITER",
    rtl_mode="RTL",
    land_mode="LAND",
    telemetry_max_hz=200.0,
    mission_has_home=True,
)
ARDUPLANE = Personality(
    name="plane",
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    mav_type=MAV_TYPE_FIXED_WING,
    fixed_wing=True,
    modes=PLANE_MODES,
    boot_mode="MANUAL",
    mission_mode="AUTO",
    guided_mode="GUIDED",
    hold_mode="LOITER",
    rtl_mode="RTL",
    land_mode="RTL",
    telemetry_max_hz=25.0,  # half of SCHED_LOOP_RATE 50
    mission_has_home=True,
)
PX4_MULTICOPTER = Personality(
    name="px4",
    autopilot=MAV_AUTOPILOT_PX4,
    mav_type=MAV_TYPE_QUADROTOR,
    fixed_wing=False,
    modes=PX4_MODES,
    boot_mode="AUTO.LOITER",
    mission_mode="AUTO.MISSION",
    guided_mode="OFFBOARD",
    hold_mode="AUTO.LOITER",
    rtl_mode="AUTO.RTL",
    land_mode="AUTO.LAND",
    telemetry_max_hz=250.0,
    mission_has_home=False,
)
PERSONALITIES: dict[str, Personality] = {
    p.name: p for p in (ARDUCOPTER, ARDUPLANE, PX4_MULTICOPTER)
}
