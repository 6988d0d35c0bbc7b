"""Types the helpers of more than one test directory use."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypedDict

from sim.vehicle import AutopilotTimings, TrafficTarget
from swarm_ca.core import AvoidanceParams
from swarm_ca.io.world import TrackPolicy

MavMessage = Any
"""A decoded MAVLink message: pymavlink ships no type information, so its messages are untyped."""


class AgentOptions(TypedDict, total=False):
    """The :class:`swarm_ca.agent.config.AgentConfig` fields a test helper passes through."""

    system_id: int | None
    rate_hz: float
    max_age_s: float
    max_future_s: float
    clear_hysteresis_s: float
    follow_gcs: bool
    takeover_hysteresis_s: float
    log: Path | None
    avoidance: AvoidanceParams
    tracks: TrackPolicy


class VehicleConfigExtras(TypedDict, total=False):
    """The :class:`sim.vehicle.VehicleConfig` fields a test helper passes through unchanged."""

    component_id: int
    timings: AutopilotTimings
    physics_dt_s: float
    loiter_radius_m: float
    rtl_alt_m: float
    takeoff_alt_m: float
    traffic: tuple[TrafficTarget, ...]
    traffic_rate_hz: float
