"""Setpoints the autopilots accept, and the pure conversion from an avoidance decision.

Frames: the core decides in local ENU (course alpha counter-clockwise from east, flight-path
angle gamma up positive); autopilots take NED velocities and true headings (clockwise from
north). The forms, per shared MAVLINK.md:

- :class:`VelocityNed` - ArduCopter GUIDED (SET_POSITION_TARGET_GLOBAL_INT, frame 6,
  type_mask 0x0DC7) and PX4 OFFBOARD (SET_POSITION_TARGET_LOCAL_NED, frame 1, 0x0DC7);
- :class:`PlaneGuidedTargets` - ArduPlane GUIDED: MAV_CMD_GUIDED_CHANGE_HEADING (43002, p1 = 0
  course over ground), _CHANGE_SPEED (43000, p1 = 0 airspeed), _CHANGE_ALTITUDE (43001, frame 3,
  p3 = 0), all COMMAND_INT;
- :class:`AttitudeTarget` - ArduPlane GUIDED SET_ATTITUDE_TARGET (type_mask 0b00000111).

:func:`setpoint_for` turns a decision (course/flight-path rates and acceleration, or a velocity
vector) into one of them; :func:`setpoint_from_kestrel` does the same for the thesis's Kestrel
triple (turn rate, pitch, airspeed; Smith 2009, Eqs. (8)-(10)). Both are memoryless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarm_ca.io.autopilot.modes import Firmware

GRAVITY_MPS2 = 9.80665
TYPE_MASK_VELOCITY = 0x0DC7
"""Ignore position, acceleration, yaw and yaw rate: a pure velocity setpoint."""
TYPE_MASK_ATTITUDE_THRUST = 0b00000111
"""SET_ATTITUDE_TARGET: ignore the body rates, use the quaternion and thrust."""
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_CMD_GUIDED_CHANGE_SPEED = 43000
MAV_CMD_GUIDED_CHANGE_ALTITUDE = 43001
MAV_CMD_GUIDED_CHANGE_HEADING = 43002
HEADING_TYPE_COURSE_OVER_GROUND = 0


@dataclass(frozen=True, slots=True)
class VelocityNed:
    """A velocity over ground, NED m/s (multirotors, PX4 offboard)."""

    vel_ned_mps: tuple[float, float, float]

    @staticmethod
    def from_enu(vel_enu_mps: tuple[float, float, float]) -> VelocityNed:
        """From the core's ENU velocity setpoint (``Decision.velocity_setpoint_enu_mps``)."""
        e, n, u = vel_enu_mps
        return VelocityNed((float(n), float(e), float(-u)))


@dataclass(frozen=True, slots=True)
class PlaneGuidedTargets:
    """ArduPlane GUIDED targets; a None field is left as the autopilot has it."""

    course_deg: float | None
    """True course over ground to fly, clockwise from north, [0, 360)."""
    airspeed_mps: float | None = None
    alt_rel_home_m: float | None = None
    """Altitude above home (MAV_CMD_GUIDED_CHANGE_ALTITUDE uses frame 3)."""
    lateral_accel_mps2: float = 3.0
    """The turn's lateral-acceleration limit (p3 of CHANGE_HEADING): sets the turn rate."""


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """ArduPlane GUIDED attitude and thrust (SET_ATTITUDE_TARGET)."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float = 0.0
    thrust: float = 0.5
    """0..1 throttle."""

    def quaternion(self) -> tuple[float, float, float, float]:
        """(w, x, y, z) of roll-pitch-yaw (ZYX)."""
        cr, sr = math.cos(self.roll_rad / 2), math.sin(self.roll_rad / 2)
        cp, sp = math.cos(self.pitch_rad / 2), math.sin(self.pitch_rad / 2)
        cy, sy = math.cos(self.yaw_rad / 2), math.sin(self.yaw_rad / 2)
        return (
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        )


Setpoint = VelocityNed | PlaneGuidedTargets | AttitudeTarget


def setpoint_kinds(firmware: Firmware) -> tuple[type, ...]:
    """The setpoint types a firmware flies."""
    if firmware is Firmware.ARDUPLANE:
        return (PlaneGuidedTargets, AttitudeTarget)
    if firmware in (Firmware.ARDUCOPTER, Firmware.PX4):
        return (VelocityNed,)
    return ()


def validate_setpoint(setpoint: object) -> str | None:
    """Why a setpoint is unusable (non-finite, out of range), or None."""
    if isinstance(setpoint, VelocityNed):
        if len(setpoint.vel_ned_mps) != 3 or not all(
            math.isfinite(v) for v in setpoint.vel_ned_mps
        ):
            return "velocity must be three finite numbers"
        if math.hypot(*setpoint.vel_ned_mps) > 100.0:
            return "velocity above 100 m/s"
        return None
    if isinstance(setpoint, PlaneGuidedTargets):
        for name in ("course_deg", "airspeed_mps", "alt_rel_home_m"):
            v = getattr(setpoint, name)
            if v is not None and not math.isfinite(v):
                return f"{name} must be finite"
        if not (math.isfinite(setpoint.lateral_accel_mps2) and setpoint.lateral_accel_mps2 > 0):
            return "lateral_accel_mps2 must be > 0"
        return None
    if isinstance(setpoint, AttitudeTarget):
        vals = (setpoint.roll_rad, setpoint.pitch_rad, setpoint.yaw_rad, setpoint.thrust)
        if not all(math.isfinite(v) for v in vals):
            return "attitude must be finite"
        if not 0.0 <= setpoint.thrust <= 1.0:
            return "thrust must be in 0..1"
        return None
    return f"unknown setpoint type {type(setpoint).__name__}"


# ----------------------------------------------------------------------------- conversion
@dataclass(frozen=True, slots=True)
class OwnState:
    """What the conversion needs of the own-ship (core frame: ENU, alpha CCW from east)."""

    course_rad: float
    fpa_rad: float
    speed_mps: float
    alt_rel_home_m: float = 0.0

    @staticmethod
    def from_velocity(
        vel_ned_mps: tuple[float, float, float], *, alt_rel_home_m: float = 0.0
    ) -> OwnState:
        """From a velocity over ground (``Telemetry.vel_ned_mps``, NED m/s)."""
        n, e, d = vel_ned_mps
        h = math.hypot(n, e)
        return OwnState(
            course_rad=math.atan2(n, e),
            fpa_rad=math.atan2(-d, h),
            speed_mps=math.sqrt(h * h + d * d),
            alt_rel_home_m=alt_rel_home_m,
        )


@dataclass(frozen=True, slots=True)
class PlaneLimits:
    """ArduPlane envelope used to shape the targets."""

    airspeed_min_mps: float = 9.0
    airspeed_max_mps: float = 30.0
    bank_max_rad: float = math.radians(45.0)
    lateral_accel_min_mps2: float = 1.0
    """Floor of p3, so a straight-line target can still correct its course."""


def _true_course_deg(course_enu_rad: float) -> float:
    return (90.0 - math.degrees(course_enu_rad)) % 360.0


def setpoint_for(
    firmware: Firmware,
    own: OwnState,
    *,
    course_rate_radps: float = 0.0,
    fpa_rate_radps: float = 0.0,
    accel_mps2: float = 0.0,
    velocity_enu_mps: tuple[float, float, float] | None = None,
    lead_s: float = 1.0,
    plane_form: str = "targets",
    plane_limits: PlaneLimits = PlaneLimits(),
) -> Setpoint:
    """The setpoint that flies an avoidance decision on ``firmware``.

    Parameters
    ----------
    firmware
        The autopilot to command.
    own
        Current course (rad, CCW from east), flight-path angle, speed and altitude above home.
    course_rate_radps, fpa_rate_radps, accel_mps2
        The decision's commands (Smith 2009, Eqs. (5)-(7); course rate counter-clockwise
        positive). Used when ``velocity_enu_mps`` is None, and always for the plane.
    velocity_enu_mps
        A velocity-vector setpoint (ENU m/s), e.g. ``Decision.velocity_setpoint_enu_mps``;
        multirotors fly it directly.
    lead_s
        Look-ahead over which the rates are integrated into a target (course, speed, climb).
    plane_form
        ``"targets"`` (heading/speed/altitude commands) or ``"attitude"`` (SET_ATTITUDE_TARGET).

    Returns
    -------
    VelocityNed for ArduCopter and PX4; PlaneGuidedTargets or AttitudeTarget for ArduPlane.
    """
    if not all(math.isfinite(v) for v in (course_rate_radps, fpa_rate_radps, accel_mps2, lead_s)):
        raise ValueError("decision rates must be finite")
    course = own.course_rad + course_rate_radps * lead_s
    fpa = own.fpa_rad + fpa_rate_radps * lead_s
    speed = max(own.speed_mps + accel_mps2 * lead_s, 0.0)
    if firmware in (Firmware.ARDUCOPTER, Firmware.PX4):
        if velocity_enu_mps is not None:
            return VelocityNed.from_enu(velocity_enu_mps)
        h = speed * math.cos(fpa)
        return VelocityNed((h * math.sin(course), h * math.cos(course), -speed * math.sin(fpa)))
    if firmware is Firmware.ARDUPLANE:
        lim = plane_limits
        airspeed = min(max(speed, lim.airspeed_min_mps), lim.airspeed_max_mps)
        v = max(own.speed_mps, 1.0)
        if plane_form == "attitude":
            # Coordinated turn: tan(roll) = V * turn rate / g; roll right = clockwise turn.
            roll = math.atan(v * -course_rate_radps / GRAVITY_MPS2)
            roll = max(-lim.bank_max_rad, min(lim.bank_max_rad, roll))
            thrust = (airspeed - lim.airspeed_min_mps) / (
                lim.airspeed_max_mps - lim.airspeed_min_mps
            )
            return AttitudeTarget(
                roll_rad=roll,
                pitch_rad=fpa,
                yaw_rad=math.radians(_true_course_deg(own.course_rad)),
                thrust=min(max(thrust, 0.0), 1.0),
            )
        lat = v * abs(course_rate_radps)
        lat = min(max(lat, lim.lateral_accel_min_mps2), GRAVITY_MPS2 * math.tan(lim.bank_max_rad))
        alt = own.alt_rel_home_m + v * math.sin(fpa) * lead_s
        return PlaneGuidedTargets(
            course_deg=_true_course_deg(course),
            airspeed_mps=airspeed,
            alt_rel_home_m=alt,
            lateral_accel_mps2=lat,
        )
    raise ValueError(f"no setpoint form for firmware {firmware.value}")


def setpoint_from_kestrel(
    firmware: Firmware,
    own: OwnState,
    *,
    heading_rate_cmd_radps: float,
    pitch_cmd_rad: float,
    speed_cmd_mps: float,
    lead_s: float = 1.0,
    plane_form: str = "targets",
    plane_limits: PlaneLimits = PlaneLimits(),
) -> Setpoint:
    """The setpoint for the thesis's Kestrel triple (Smith 2009, Eqs. (8)-(10)).

    ``heading_rate_cmd_radps`` is clockwise positive (psi_dot = -alpha_dot), ``pitch_cmd_rad``
    the integrated flight-path angle, ``speed_cmd_mps`` the integrated airspeed.
    """
    if not all(math.isfinite(v) for v in (heading_rate_cmd_radps, pitch_cmd_rad, speed_cmd_mps)):
        raise ValueError("Kestrel commands must be finite")
    accel = (speed_cmd_mps - own.speed_mps) / lead_s
    fpa_rate = (pitch_cmd_rad - own.fpa_rad) / lead_s
    return setpoint_for(
        firmware,
        own,
        course_rate_radps=-heading_rate_cmd_radps,
        fpa_rate_radps=fpa_rate,
        accel_mps2=accel,
        lead_s=lead_s,
        plane_form=plane_form,
        plane_limits=plane_limits,
    )
