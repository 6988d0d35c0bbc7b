"""Decentralised agents flying lagged multirotors in virtual time: the real stack's logic, fast.

``swarm-ca demo`` runs the real stack (router, MAVLink vehicles, agent processes) in real time,
about 40 s a trial. This runs the same agent logic many times faster, to measure what a plant's
lags do to separation over hundreds of trials:

1. Each aircraft is a :class:`~sim.vehicle.plant.MultirotorPlant` of a plant preset (dead time,
   velocity lag, acceleration and climb limits, wind and gusts) stepped every ``dt_s``, flying its
   leg as the simulated autopilot's mission mode does (``MultirotorPlant.velocity_to``, what
   ``sim.vehicle.core`` flies: toward the next waypoint at cruise speed, altitude error times
   1/s, no dead time), from the leg's first
   waypoint at cruise speed. Positions are ENU metres about :data:`sim.demo.ORIGIN`.
2. Each aircraft's agent is a :class:`~swarm_ca.agent.tick.AgentCore` ticking at its rate on its
   own phase (drawn per trial). Its own report is the plant state ``downlink_latency_s`` old with
   the preset's telemetry noise, as WGS-84 and NED. What the agents publish (states, intents) is
   delivered to the others, as bytes, ``bus_latency_s`` after the tick.
3. While an agent wants avoidance its velocity setpoint is commanded to the plant as the
   autopilot's guided mode takes it (external: the dead time applies); when it stops, the
   mission resumes ``mission_resume_s`` later. Mode changes are otherwise instant and no
   setpoint is lost.
4. Separation is measured on the true positions every ``dt_s``.

What is left out: MAVLink framing and loss, bus loss, mode-change acknowledgements, the
ground station. ``tests/sim/test_lagged.py`` checks it against the ideal plant's behaviour.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sim.demo import ORIGIN, ROUTE_ALT_M, SPEED_MPS, Leg, layout
from sim.vehicle.plant import MultirotorPlant, MultirotorState, Preset
from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.tick import CATEGORY, AgentCore, OwnReport, TickInput
from swarm_ca.core import AvoidanceParams
from swarm_ca.io.capture import Sample
from swarm_ca.io.keys import data_key

FLEET = "lagged"
T0_NS = 1_800_000_000_000_000_000
"""Virtual UTC of the trial's start (any fixed value; messages carry UTC stamps)."""


@dataclass(frozen=True, slots=True)
class Trial:
    """One trial's set-up."""

    legs: Sequence[Leg]
    preset: Preset
    params: AvoidanceParams = field(default_factory=AvoidanceParams)
    seed: int = 0
    duration_s: float = 32.0
    leg_m: float = 600.0
    dt_s: float = 0.02
    rate_hz: float = 10.0
    downlink_latency_s: float = 0.05
    bus_latency_s: float = 0.005
    mission_resume_s: float = 0.3
    clear_hysteresis_s: float = 3.0
    separation_r_m: float = 30.0
    separation_vo_m: float = 10.0
    """The separation that counts as kept (thesis Table 3-7), whatever volume the agents use."""


@dataclass(frozen=True, slots=True)
class PairResult:
    """Closest approach of one pair of aircraft (true positions)."""

    min_lateral_m: float
    min_slant_m: float
    kept: bool
    """Lateral >= ``separation_r_m`` or vertical >= ``separation_vo_m`` at every step."""


@dataclass(frozen=True, slots=True)
class TrialResult:
    """Per pair its closest approach, per aircraft its largest distance from its leg's line."""

    pairs: dict[tuple[int, int], PairResult]
    deviation_m: dict[int, float]
    avoiding_s: dict[int, float]


@dataclass(slots=True)
class _Aircraft:
    leg: Leg
    start_enu: np.ndarray
    end_enu: np.ndarray
    plant: MultirotorPlant
    agent: AgentCore
    rng: np.random.Generator
    phase_s: float
    history: deque[tuple[float, tuple[float, ...], tuple[float, ...]]]
    mailbox: deque[tuple[float, Sample]] = field(default_factory=deque)
    """What the others published, with the time it arrives."""
    avoiding: bool = False
    resume_at_s: float = 0.0
    avoiding_s: float = 0.0

    @property
    def end_ned(self) -> tuple[float, float, float]:
        """The leg's last waypoint in the plant's frame (NED about the origin)."""
        e, n, u = (float(v) for v in self.end_enu)
        return (n, e, -u)


def _waypoints(leg: Leg, leg_m: float) -> tuple[np.ndarray, np.ndarray]:
    c = math.radians(leg.course_deg)
    along = np.array([math.sin(c), math.cos(c), 0.0])
    centre = np.array([leg.centre_enu_m[0], leg.centre_enu_m[1], ROUTE_ALT_M])
    return centre - along * (leg_m / 2.0), centre + along * (leg_m / 2.0)


def _setup(trial: Trial) -> list[_Aircraft]:
    rng = np.random.default_rng(trial.seed)
    fleet = []
    for leg in trial.legs:
        start, end = _waypoints(leg, trial.leg_m)
        c = math.radians(leg.course_deg)
        state = MultirotorState(
            pos_ned_m=[float(start[1]), float(start[0]), -float(start[2])],
            vel_ned_mps=[SPEED_MPS * math.cos(c), SPEED_MPS * math.sin(c), 0.0],
            on_ground=False,
        )
        plant = MultirotorPlant(trial.preset.multirotor, trial.preset.wind, state)
        config = AgentConfig(
            vehicle_id=leg.vehicle_id,
            fleet=FLEET,
            mavlink="sim",
            rate_hz=trial.rate_hz,
            clear_hysteresis_s=trial.clear_hysteresis_s,
            origin=ORIGIN,
            follow_gcs=False,
            avoidance=trial.params,
        )
        fleet.append(
            _Aircraft(
                leg=leg,
                start_enu=start,
                end_enu=end,
                plant=plant,
                agent=AgentCore(config, session=leg.vehicle_id),
                rng=np.random.default_rng(rng.integers(2**63)),
                phase_s=float(rng.uniform(0.0, 1.0 / trial.rate_hz)),
                history=deque(),
            )
        )
    return fleet


def _own_report(ac: _Aircraft, t_s: float, trial: Trial) -> OwnReport:
    """The plant state ``downlink_latency_s`` old, with the preset's telemetry noise."""
    lk = trial.preset.link
    while len(ac.history) > 1 and ac.history[1][0] <= t_s - trial.downlink_latency_s:
        ac.history.popleft()
    stamp_s, pos_ned, vel_ned = ac.history[0]
    r = ac.rng
    e = pos_ned[1] + lk.pos_noise_m * r.standard_normal()
    n = pos_ned[0] + lk.pos_noise_m * r.standard_normal()
    u = -pos_ned[2] + lk.alt_noise_m * r.standard_normal()
    lat, lon, alt = ORIGIN.to_geodetic(np.array([[e, n, u]]))
    vel = tuple(v + lk.vel_noise_mps * float(r.standard_normal()) for v in vel_ned)
    return OwnReport(
        lat_deg=float(lat[0]),
        lon_deg=float(lon[0]),
        alt_msl_m=float(alt[0]),
        vel_ned_mps=(vel[0], vel[1], vel[2]),
        stamp_ns=T0_NS + round(stamp_s * 1e9),
        mode="AUTO",
    )


def fly(trial: Trial) -> TrialResult:
    """Fly one trial (module rules); deterministic for a given ``trial``."""
    fleet = _setup(trial)
    tick_s = 1.0 / trial.rate_hz
    next_tick = [ac.phase_s for ac in fleet]
    r_m, vo_m = trial.separation_r_m, trial.separation_vo_m
    ids = [ac.leg.vehicle_id for ac in fleet]
    closest: dict[tuple[int, int], list[float]] = {}
    kept: dict[tuple[int, int], bool] = {}
    deviation = dict.fromkeys(ids, 0.0)
    steps = round(trial.duration_s / trial.dt_s)
    for ac in fleet:
        s = ac.plant.state
        ac.history.append((0.0, tuple(s.pos_ned_m), ac.plant.ground_velocity_ned_mps()))
    for k in range(1, steps + 1):
        t = k * trial.dt_s
        for i, ac in enumerate(fleet):
            while next_tick[i] <= t:
                now_s = next_tick[i]
                next_tick[i] += tick_s
                now_ns = T0_NS + round(now_s * 1e9)
                due = []
                while ac.mailbox and ac.mailbox[0][0] <= now_s:
                    due.append(ac.mailbox.popleft()[1])
                out = ac.agent.tick(
                    TickInput(now_ns=now_ns, own=_own_report(ac, now_s, trial), samples=due)
                )
                arrive_s = now_s + trial.bus_latency_s
                for msg in out.publish:
                    key = data_key(FLEET, CATEGORY[msg.category], msg.entity_id)
                    sample = Sample(key, msg.payload, T0_NS + round(arrive_s * 1e9))
                    for other in fleet:
                        if other is not ac:
                            other.mailbox.append((arrive_s, sample))
                d = out.decision
                if d.want_avoidance:
                    ac.avoiding = True
                    ac.plant.command_velocity(now_s, d.vel_setpoint_ned_mps, external=True)
                elif ac.avoiding:
                    ac.avoiding = False
                    ac.resume_at_s = now_s + trial.mission_resume_s
        for ac in fleet:
            if not ac.avoiding and t >= ac.resume_at_s:
                vel, _ = ac.plant.velocity_to(ac.end_ned, SPEED_MPS, trial.dt_s)
                ac.plant.command_velocity(t, vel, external=False)
            if ac.avoiding:
                ac.avoiding_s += trial.dt_s
            ac.plant.step(t, trial.dt_s, ac.rng)
            s = ac.plant.state
            ac.history.append((t, tuple(s.pos_ned_m), ac.plant.ground_velocity_ned_mps()))
        pos = {ac.leg.vehicle_id: ac.plant.state.pos_ned_m for ac in fleet}
        for ac in fleet:
            deviation[ac.leg.vehicle_id] = max(
                deviation[ac.leg.vehicle_id], _off_line_m(pos[ac.leg.vehicle_id], ac)
            )
        for a_i, a in enumerate(ids):
            for b in ids[a_i + 1 :]:
                pa, pb = pos[a], pos[b]
                lat = math.hypot(pa[0] - pb[0], pa[1] - pb[1])
                dz = abs(pa[2] - pb[2])
                c = closest.setdefault((a, b), [math.inf, math.inf])
                c[0] = min(c[0], lat)
                c[1] = min(c[1], math.hypot(lat, dz))
                if lat < r_m and dz < vo_m:
                    kept[(a, b)] = False
    pairs = {key: PairResult(v[0], v[1], kept.get(key, True)) for key, v in closest.items()}
    return TrialResult(pairs, deviation, {ac.leg.vehicle_id: ac.avoiding_s for ac in fleet})


def _off_line_m(pos_ned: Sequence[float], ac: _Aircraft) -> float:
    """Horizontal distance from the leg's line (ENU start -> end)."""
    e, n = pos_ned[1], pos_ned[0]
    d = ac.end_enu[:2] - ac.start_enu[:2]
    rel = np.array([e, n]) - ac.start_enu[:2]
    return float(abs(d[0] * rel[1] - d[1] * rel[0]) / math.hypot(d[0], d[1]))


def demo_legs(groups: Sequence[str]) -> list[Leg]:
    """The demo's legs of ``groups`` (each flown by its own agent)."""
    return layout(groups, "decentralised")
