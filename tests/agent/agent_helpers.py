"""Synthetic worlds for the agent tests: straight-line aircraft as bus samples and own reports."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Unpack

import msgspec
import numpy as np
from numpy.typing import NDArray
from testkit.typed import AgentOptions

from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.tick import OwnReport, TickInput
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.capture import Sample
from swarm_ca.io.keys import Category, data_key
from swarm_ca.io.messages import Encoder, Intent, VehicleState
from swarm_ca.io.world import Origin

FLEET = "test"
ORIGIN = Origin(39.78, -84.08, 300.0)
T0_NS = 1_800_000_000_000_000_000
DT_NS = 100_000_000

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Flyer:
    """An aircraft flying straight: start ENU (m), course (deg clockwise from north), speed."""

    vehicle_id: int
    start_enu_m: tuple[float, float, float]
    course_deg: float
    speed_mps: float = 14.0

    def vel_enu(self) -> FloatArray:
        c = math.radians(self.course_deg)
        return np.array([math.sin(c), math.cos(c), 0.0], dtype=np.float64) * self.speed_mps

    def position(self, t_s: float) -> FloatArray:
        return np.array(self.start_enu_m, dtype=np.float64) + self.vel_enu() * t_s

    def turned(self, at_s: float, course_deg: float) -> Flyer:
        """The same aircraft after turning instantly to ``course_deg`` at ``at_s``."""
        c = math.radians(course_deg)
        v = np.array([math.sin(c), math.cos(c), 0.0]) * self.speed_mps
        start = self.position(at_s) - v * at_s
        return Flyer(
            self.vehicle_id,
            (float(start[0]), float(start[1]), float(start[2])),
            course_deg,
            self.speed_mps,
        )

    def geodetic(self, t_s: float) -> tuple[float, float, float]:
        lat, lon, alt = ORIGIN.to_geodetic(self.position(t_s)[None, :])
        return float(lat[0]), float(lon[0]), float(alt[0])

    def vel_ned(self) -> tuple[float, float, float]:
        v = self.vel_enu()
        return (float(v[1]), float(v[0]), float(-v[2]))

    def report(self, t_s: float) -> OwnReport:
        lat, lon, alt = self.geodetic(t_s)
        return OwnReport(
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            vel_ned_mps=self.vel_ned(),
            stamp_ns=T0_NS + round(t_s * 1e9),
            mode="AUTO",
        )

    def state(self, encoder: Encoder, t_s: float) -> VehicleState:
        lat, lon, alt = self.geodetic(t_s)
        return encoder.stamp(
            VehicleState(
                vehicle_id=self.vehicle_id,
                lat_deg=lat,
                lon_deg=lon,
                alt_msl_m=alt,
                vel_ned_mps=self.vel_ned(),
                stamp_ns=T0_NS + round(t_s * 1e9),
                mode="AUTO",
            )
        )


def sample(category: Category, entity_id: int, payload: bytes, t_s: float) -> Sample:
    return Sample(data_key(FLEET, category, entity_id), payload, T0_NS + round(t_s * 1e9))


def state_sample(flyer: Flyer, encoder: Encoder, t_s: float) -> Sample:
    return sample(
        Category.STATE, flyer.vehicle_id, msgspec.msgpack.encode(flyer.state(encoder, t_s)), t_s
    )


def intent_sample(intent: Intent, t_s: float) -> Sample:
    return sample(Category.INTENT, intent.vehicle_id, msgspec.msgpack.encode(intent), t_s)


def config(vehicle_id: int = 1, **kw: Unpack[AgentOptions]) -> AgentConfig:
    return AgentConfig(
        vehicle_id=vehicle_id,
        fleet=FLEET,
        mavlink="udpin:127.0.0.1:1",
        origin=ORIGIN,
        bus=BusConfig(mode="client"),
        **kw,
    )


def head_on(distance_m: float = 600.0) -> tuple[Flyer, Flyer]:
    """Two aircraft on one line, flying at each other (an exact tie, co-altitude)."""
    half = distance_m / 2.0
    return (Flyer(1, (0.0, -half, 50.0), 0.0), Flyer(2, (0.0, half, 50.0), 180.0))


def tick_input(
    t_s: float, own: Flyer | None, samples: list[Sample], *, gcs_alive: bool = False
) -> TickInput:
    return TickInput(
        now_ns=T0_NS + round(t_s * 1e9),
        own=None if own is None else own.report(t_s),
        samples=samples,
        gcs_alive=gcs_alive,
    )
