"""Helpers for the simulated-vehicle tests: cores in virtual time, common constants."""

from __future__ import annotations

import math
from typing import Unpack

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from testkit.typed import MavMessage, VehicleConfigExtras

from sim.vehicle import (
    ARDUCOPTER,
    ARDUPLANE,
    PX4_MULTICOPTER,
    GeoPoint,
    Preset,
    Route,
    VehicleConfig,
    VehicleCore,
    ideal,
    realistic,
)
from sim.vehicle.personality import Personality
from sim.vehicle.virtual import VirtualClient

M = mavlink
HOME = GeoPoint(35.0, -117.0, 600.0)
PERSONALITY = {"copter": ARDUCOPTER, "plane": ARDUPLANE, "px4": PX4_MULTICOPTER}


def make(
    personality: Personality = ARDUCOPTER,
    *,
    preset: Preset | None = None,
    route: bool = True,
    start_in_auto: bool = True,
    system_id: int = 1,
    seed: int = 0,
    course_deg: float = 90.0,
    speed_mps: float = 14.0,
    step_s: float = 0.001,
    **kw: Unpack[VehicleConfigExtras],
) -> VirtualClient:
    """A vehicle (on a route by default, flying it) and a client at t = 0."""
    r = Route.leg(HOME, course_deg=course_deg, length_m=2000.0, alt_rel_m=50.0) if route else None
    cfg = VehicleConfig(
        personality=personality,
        system_id=system_id,
        home=HOME,
        preset=preset or ideal(),
        route=r,
        start_in_auto=start_in_auto and r is not None,
        cruise_speed_mps=speed_mps,
        **kw,
    )
    core = VehicleCore(cfg, rng=np.random.default_rng(seed), now_s=0.0)
    return VirtualClient(core, step_s=step_s)


def calm() -> Preset:
    """The realistic responses without wind, noise or link impairments."""
    return realistic().calm()


def ack_of(c: VirtualClient, command: int, *, timeout_s: float = 1.0) -> tuple[float, MavMessage]:
    """Wait for the COMMAND_ACK of ``command``; (delay, message)."""
    t0 = c.now_s
    t, msg = c.wait_for("COMMAND_ACK", timeout_s=timeout_s, where=lambda m: m.command == command)
    return t - t0, msg


def set_mode(c: VirtualClient, number: int, sub: int = 0) -> MavMessage:
    """DO_SET_MODE and its ACK."""
    c.command_long(M.MAV_CMD_DO_SET_MODE, 1, number, sub)
    return ack_of(c, M.MAV_CMD_DO_SET_MODE)[1]


def velocity(c: VirtualClient, vn: float, ve: float, vd: float, *, frame: int = 6) -> None:
    """One SET_POSITION_TARGET_GLOBAL_INT velocity setpoint (type_mask 0x0DC7)."""
    c.send(
        c.mav.set_position_target_global_int_encode(
            0, *c.target, frame, 0x0DC7, 0, 0, 0.0, vn, ve, vd, 0, 0, 0, 0, 0
        )
    )


def heading_deg(c: VirtualClient) -> float:
    """True heading of the vehicle, degrees [0, 360)."""
    return math.degrees(c.core.truth().yaw_rad) % 360.0


def angle_diff_deg(a: float, b: float) -> float:
    """A - b wrapped to [-180, 180)."""
    return (a - b + 180.0) % 360.0 - 180.0
