"""Helpers for the autopilot-link tests: simulated vehicles and harnesses."""

from __future__ import annotations

from typing import Unpack

import numpy as np
from testkit.typed import VehicleConfigExtras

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
from sim.vehicle.harness import SessionHarness
from sim.vehicle.personality import Personality
from swarm_ca.io.autopilot.session import SessionConfig

HOME = GeoPoint(35.0, -117.0, 600.0)
PERSONALITY: dict[str, Personality] = {
    "copter": ARDUCOPTER,
    "plane": ARDUPLANE,
    "px4": PX4_MULTICOPTER,
}


class VehicleOptions(VehicleConfigExtras, total=False):
    """What :func:`harness` passes on to :func:`vehicle`."""

    now_s: float
    system_id: int
    course_deg: float
    seed: int


def vehicle(
    personality: Personality = ARDUCOPTER,
    *,
    preset: Preset | None = None,
    now_s: float = 0.0,
    system_id: int = 1,
    course_deg: float = 90.0,
    seed: int = 0,
    **kw: Unpack[VehicleConfigExtras],
) -> VehicleCore:
    """A vehicle flying a 2 km leg through HOME, in its mission mode."""
    route = Route.leg(HOME, course_deg=course_deg, length_m=2000.0, alt_rel_m=50.0)
    cfg = VehicleConfig(
        personality=personality,
        system_id=system_id,
        home=HOME,
        preset=preset or ideal(),
        route=route,
        start_in_auto=True,
        cruise_speed_mps=14.0,
        **kw,
    )
    return VehicleCore(cfg, rng=np.random.default_rng(seed), now_s=now_s)


def harness(
    name: str = "copter",
    *,
    preset: Preset | None = None,
    config: SessionConfig | None = None,
    warmup_s: float = 1.0,
    step_s: float = 0.005,
    **kw: Unpack[VehicleOptions],
) -> SessionHarness:
    """A link session connected to a vehicle, warmed up (heartbeat and streams running)."""
    h = SessionHarness(
        vehicle(PERSONALITY[name], preset=preset, **kw), config=config, step_s=step_s
    )
    h.run(warmup_s)
    return h


def calm() -> Preset:
    """Realistic responses, no wind, noise or link impairments."""
    return realistic().calm()
