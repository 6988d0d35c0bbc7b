"""A closed loop in virtual time: agents and a ground station exchanging bus samples in memory.

Aircraft fly their mission course until their agent wants avoidance, then the agent's velocity
setpoint (perfect tracking, the plant's "ideal" preset); after the encounter they turn back to
their mission course. Each tick everyone's state of that tick is on the bus
before anyone decides (agents publish their state before deciding), and the intents and commands
of the previous tick: agents and ground station decide on the same snapshot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypedDict, Unpack

import msgspec
import numpy as np
from numpy.typing import NDArray
from testkit.typed import AgentOptions

from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.tick import AgentCore, OwnReport, TickDecision, TickInput
from swarm_ca.core import AvoidanceParams
from swarm_ca.gcs.config import GcsConfig, HubConfig, ViewConfig
from swarm_ca.gcs.tick import BridgedReport, GcsCore, GcsTickInput, GcsTickOutput
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.capture import Outgoing, Sample
from swarm_ca.io.keys import Category, data_key
from swarm_ca.io.messages import Encoder, VehicleState
from swarm_ca.io.world import Origin, TrackPolicy

FLEET = "test"
ORIGIN = Origin(39.78, -84.08, 300.0)
T0_NS = 1_800_000_000_000_000_000
DT_S = 0.1

FloatArray = NDArray[np.float64]


class GcsOptions(TypedDict, total=False):
    """The :class:`GcsConfig` fields a test may set through :func:`gcs_config`."""

    rate_hz: float
    max_age_s: float
    max_future_s: float
    command_validity_s: float
    clear_hysteresis_s: float
    command_ids: frozenset[int]
    bus: BusConfig
    hub: HubConfig | None
    view: ViewConfig
    avoidance: AvoidanceParams
    tracks: TrackPolicy
    log: Path | None


def agent_config(vehicle_id: int, **kw: Unpack[AgentOptions]) -> AgentConfig:
    return AgentConfig(
        vehicle_id=vehicle_id,
        fleet=FLEET,
        mavlink="udpin:127.0.0.1:1",
        origin=ORIGIN,
        bus=BusConfig(mode="client"),
        **kw,
    )


def gcs_config(**kw: Unpack[GcsOptions]) -> GcsConfig:
    return GcsConfig(fleet=FLEET, gcs_id=900, origin=ORIGIN, **kw)


def now_ns(t_s: float) -> int:
    return T0_NS + round(t_s * 1e9)


def to_samples(out: list[Outgoing], t_s: float) -> list[Sample]:
    return [
        Sample(data_key(FLEET, Category(m.category), m.entity_id), m.payload, now_ns(t_s))
        for m in out
    ]


@dataclass(slots=True)
class Aircraft:
    vehicle_id: int
    pos_enu_m: FloatArray
    course_deg: float
    """Mission course, clockwise from north."""
    speed_mps: float = 14.0
    vel_enu_mps: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self.vel_enu_mps = self.mission_velocity()

    def mission_velocity(self) -> FloatArray:
        c = math.radians(self.course_deg)
        return np.array([math.sin(c), math.cos(c), 0.0], dtype=np.float64) * self.speed_mps

    def report(self, t_s: float) -> OwnReport:
        lat, lon, alt = ORIGIN.to_geodetic(self.pos_enu_m[None, :])
        v = self.vel_enu_mps
        return OwnReport(
            lat_deg=float(lat[0]),
            lon_deg=float(lon[0]),
            alt_msl_m=float(alt[0]),
            vel_ned_mps=(float(v[1]), float(v[0]), float(-v[2])),
            stamp_ns=now_ns(t_s),
            mode="AUTO",
        )

    def state(self, encoder: Encoder, t_s: float) -> VehicleState:
        """Its report as the ``VehicleState`` its agent publishes, stamped by ``encoder``."""
        r = self.report(t_s)
        return encoder.stamp(
            VehicleState(
                vehicle_id=self.vehicle_id,
                lat_deg=r.lat_deg,
                lon_deg=r.lon_deg,
                alt_msl_m=r.alt_msl_m,
                vel_ned_mps=r.vel_ned_mps,
                stamp_ns=r.stamp_ns,
                mode=r.mode,
            )
        )

    def state_sample(self, encoder: Encoder, t_s: float) -> Sample:
        """That state as the bus sample a ground station receives at ``t_s``."""
        key = data_key(FLEET, Category.STATE, self.vehicle_id)
        return Sample(key, msgspec.msgpack.encode(self.state(encoder, t_s)), now_ns(t_s))

    def bridged(self, t_s: float) -> BridgedReport:
        """Its report as the ground station's MAVLink link hands it over (a bridged aircraft)."""
        r = self.report(t_s)
        return BridgedReport(
            vehicle_id=self.vehicle_id,
            lat_deg=r.lat_deg,
            lon_deg=r.lon_deg,
            alt_msl_m=r.alt_msl_m,
            vel_ned_mps=r.vel_ned_mps,
            stamp_ns=r.stamp_ns,
            mode=r.mode,
        )


def head_on(distance_m: float = 700.0) -> list[Aircraft]:
    half = distance_m / 2.0
    return [
        Aircraft(1, np.array([0.0, -half, 50.0]), 0.0),
        Aircraft(2, np.array([0.0, half, 50.0]), 180.0),
    ]


def three_ship(distance_m: float = 420.0) -> list[Aircraft]:
    """Three aircraft converging on one point from 120 degrees apart (the thesis's three-ship)."""
    out = []
    for k, course in enumerate((0.0, 120.0, 240.0)):
        c = math.radians(course)
        start = -np.array([math.sin(c), math.cos(c), 0.0]) * distance_m + [0.0, 0.0, 50.0]
        out.append(Aircraft(3 + k, start, course))
    return out


@dataclass(slots=True)
class Trial:
    """Agents (one per aircraft) and an optional ground station, in virtual time."""

    aircraft: list[Aircraft]
    agent_kw: AgentOptions = field(default_factory=AgentOptions)
    gcs_kw: GcsOptions = field(default_factory=GcsOptions)
    agents: dict[int, AgentCore] = field(init=False)
    gcs: GcsCore | None = None
    gcs_ticking: bool = True
    """The ground station runs its ticks (False: it hangs or died)."""
    gcs_token: bool = True
    """Its liveliness token is present (a hung process keeps it; a dead one loses it)."""
    t_s: float = 0.0
    _to_agents: list[Sample] = field(default_factory=list)
    _to_gcs: list[Sample] = field(default_factory=list)
    _encoders: dict[int, Encoder] = field(default_factory=dict)
    history: list[dict[int, TickDecision]] = field(default_factory=list)
    gcs_history: list[GcsTickOutput | None] = field(default_factory=list)
    positions: list[FloatArray] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.agents = {
            a.vehicle_id: AgentCore(
                agent_config(a.vehicle_id, **self.agent_kw), session=a.vehicle_id
            )
            for a in self.aircraft
        }

    def start_gcs(self) -> None:
        self.gcs = GcsCore(gcs_config(**self.gcs_kw), session=900)
        self.gcs_ticking = self.gcs_token = True

    def kill_gcs(self) -> None:
        """The ground station dies: no more commands and its token disappears."""
        self.gcs_ticking = self.gcs_token = False

    def hang_gcs(self) -> None:
        """The ground station hangs: no more commands, but its token stays (its lease lives)."""
        self.gcs_ticking = False

    def _states(self, t_s: float) -> list[Sample]:
        out = []
        for a in self.aircraft:
            enc = self._encoders.setdefault(
                a.vehicle_id, Encoder(sender_id=a.vehicle_id, session=1000 + a.vehicle_id)
            )
            out.append(a.state_sample(enc, t_s))
        return out

    def step(self) -> None:
        """One tick: everyone's state of this tick, the intents and commands of the last one."""
        t = self.t_s
        states = self._states(t)
        gcs_alive = self.gcs is not None and self.gcs_token
        decisions = {}
        intents: list[Outgoing] = []
        for a in self.aircraft:
            out = self.agents[a.vehicle_id].tick(
                TickInput(
                    now_ns=now_ns(t),
                    own=a.report(t),
                    samples=states + self._to_agents,
                    gcs_alive=gcs_alive,
                )
            )
            decisions[a.vehicle_id] = out.decision
            # The agents' own states are those of ``states`` (one publisher per key).
            intents += [m for m in out.publish if m.category == "intent"]
        gcs_out = None
        commands: list[Sample] = []
        if self.gcs is not None and self.gcs_ticking:
            gcs_out = self.gcs.tick(GcsTickInput(now_ns=now_ns(t), samples=states + self._to_gcs))
            commands = to_samples([m for m in gcs_out.publish if m.category == "cmd"], t)
        self._to_gcs = to_samples(intents, t)
        self._to_agents = self._to_gcs + commands
        self.history.append(decisions)
        self.gcs_history.append(gcs_out)
        for a in self.aircraft:
            d = decisions[a.vehicle_id]
            if d.want_avoidance:
                n, e, dn = d.vel_setpoint_ned_mps
                a.vel_enu_mps = np.array([e, n, -dn])
            else:
                a.vel_enu_mps = a.mission_velocity()
            a.pos_enu_m = a.pos_enu_m + a.vel_enu_mps * DT_S
        self.positions.append(np.array([a.pos_enu_m for a in self.aircraft]))
        self.t_s = round(t + DT_S, 9)

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / DT_S)):
            self.step()

    def separation_kept(self, r_m: float = 30.0, vo_m: float = 10.0) -> tuple[bool, float]:
        """Whether every pair stayed outside R x VO at every tick; and the least slant range."""
        kept, least = True, math.inf
        for p in self.positions:
            for i in range(len(p)):
                for j in range(i + 1, len(p)):
                    d = p[i] - p[j]
                    h, v = math.hypot(d[0], d[1]), abs(d[2])
                    least = min(least, math.hypot(h, v))
                    if h < r_m and v < vo_m:
                        kept = False
        return kept, least
