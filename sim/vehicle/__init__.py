"""Simulated MAVLink vehicles: ArduCopter, ArduPlane and PX4 personalities on a point-mass plant."""

from sim.vehicle.core import AutopilotTimings, TrafficTarget, Truth, VehicleConfig, VehicleCore
from sim.vehicle.mission import GeoPoint, MissionItem, Route
from sim.vehicle.personality import ARDUCOPTER, ARDUPLANE, PERSONALITIES, PX4_MULTICOPTER
from sim.vehicle.plant import PRESETS, Preset, ideal, realistic

__all__ = [
    "ARDUCOPTER",
    "ARDUPLANE",
    "PERSONALITIES",
    "PRESETS",
    "PX4_MULTICOPTER",
    "AutopilotTimings",
    "GeoPoint",
    "MissionItem",
    "Preset",
    "Route",
    "TrafficTarget",
    "Truth",
    "VehicleConfig",
    "VehicleCore",
    "ideal",
    "realistic",
]
