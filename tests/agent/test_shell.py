"""AgentShell with the in-memory bus, the fake autopilot link and a virtual clock."""

from __future__ import annotations

import asyncio
import dataclasses

import msgspec
import pytest
from agent_helpers import FLEET, T0_NS, Flyer, config, head_on

from swarm_ca.agent.shell import AgentShell
from swarm_ca.io.autopilot import AvoidanceState, FakeAutopilotLink, ManualClock, Telemetry
from swarm_ca.io.autopilot.modes import Firmware
from swarm_ca.io.autopilot.setpoints import VelocityNed
from swarm_ca.io.bus import InMemoryNetwork
from swarm_ca.io.keys import Category, data_key
from swarm_ca.io.messages import Encoder, Intent, decode

DT_S = 0.1


class VirtualClock:
    """UTC and monotonic time that move only when told."""

    def __init__(self) -> None:
        self.t_s = 0.0

    def utc_ns(self) -> int:
        return T0_NS + round(self.t_s * 1e9)

    def monotonic_s(self) -> float:
        return self.t_s


def _state(link: FakeAutopilotLink) -> AvoidanceState:
    """The link's state, read afresh: mypy keeps a property narrowed across calls that change it."""
    return link.avoidance_state


def telemetry(flyer: Flyer, t_s: float, mode: str) -> Telemetry:
    r = flyer.report(t_s)
    return Telemetry(
        vehicle_id=flyer.vehicle_id,
        system_id=flyer.vehicle_id,
        firmware=Firmware.ARDUCOPTER,
        lat_deg=r.lat_deg,
        lon_deg=r.lon_deg,
        alt_msl_m=r.alt_msl_m,
        alt_rel_home_m=50.0,
        vel_ned_mps=r.vel_ned_mps,
        position_monotonic_s=t_s,
        position_boot_ms=round(t_s * 1e3),
        position_stamp_ns=r.stamp_ns,
        mode=mode,
        custom_mode=3,
        armed=True,
        heartbeat_monotonic_s=t_s,
    )


class Trial:
    """Agent 1 on a fake copter; aircraft 2 is only bus traffic the test injects."""

    def __init__(self, distance_m: float = 600.0) -> None:
        self.clock = VirtualClock()
        self.net = InMemoryNetwork(clock_ns=self.clock.utc_ns)
        self.link_clock = ManualClock()
        self.link = FakeAutopilotLink(
            vehicle_id=1, firmware=Firmware.ARDUCOPTER, clock=self.link_clock
        )
        self.own, self.other = head_on(distance_m)
        self.shell = AgentShell(
            config(1, clear_hysteresis_s=1.0),
            self.net.bus(fleet=FLEET),
            self.link,
            clock=self.clock,
        )
        self.enc = Encoder(sender_id=2, session=2)
        self.observer = self.net.bus(fleet=FLEET)
        self.seen: list[bytes] = []

    async def step(self, k: int) -> None:
        t = k * DT_S
        self.clock.t_s = t
        self.link_clock.set(t)
        self.link.set_telemetry(telemetry(self.own, t, self.link.mode))
        state = self.other.state(self.enc, t)
        self.net.inject(data_key(FLEET, Category.STATE, 2), msgspec.msgpack.encode(state))
        self.shell.step()
        await asyncio.sleep(0)  # let an enter/hand-back request run


@pytest.mark.asyncio
async def test_enters_guided_streams_setpoints_and_hands_back() -> None:
    trial = Trial()
    link = trial.link
    states = []
    for k in range(260):
        await trial.step(k)
        states.append(link.avoidance_state)
    first_active = states.index(AvoidanceState.ACTIVE)
    assert 6.5 <= first_active * DT_S <= 8.0
    # While active every tick hands over exactly one (latest) setpoint: nothing is queued.
    active_ticks = sum(s is AvoidanceState.ACTIVE for s in states)
    assert len(link.setpoints) == pytest.approx(active_ticks, abs=2)
    assert all(isinstance(sp, VelocityNed) for _, sp in link.setpoints)
    # The first setpoint turns right: for an aircraft flying north, towards the east.
    first_sp = link.setpoints[0][1]
    assert isinstance(first_sp, VelocityNed)
    assert first_sp.vel_ned_mps[1] > 0.0
    # Handed back to the mission (AUTO) after the encounter.
    assert states[-1] is AvoidanceState.IDLE
    assert link.mode == "AUTO"
    assert trial.shell.commander.counters.entered == 1
    assert trial.shell.commander.counters.handed_back == 1


@pytest.mark.asyncio
async def test_someone_else_taking_the_vehicle_is_respected_for_the_encounter() -> None:
    trial = Trial()
    link = trial.link
    k = 0
    while link.avoidance_state is not AvoidanceState.ACTIVE:
        await trial.step(k)
        k += 1
    for _ in range(3):
        await trial.step(k)
        k += 1
    link.autopilot_sets_mode("RTL")  # a pilot or a failsafe
    assert link.yielded
    n_setpoints = len(link.setpoints)
    for _ in range(30):  # still in conflict: the agent must not take control back
        await trial.step(k)
        k += 1
        assert _state(link) is AvoidanceState.YIELDED
        assert trial.shell.last_decision is not None
    assert trial.shell.last_decision is not None
    assert trial.shell.last_decision.in_conflict
    assert len(link.setpoints) == n_setpoints
    assert link.mode == "RTL"
    assert trial.shell.commander.counters.yielded == 1
    # Once the encounter is over the link is released for the next one, still in RTL.
    while not trial.shell.last_decision.encounter_over:
        await trial.step(k)
        k += 1
    assert _state(link) is AvoidanceState.IDLE
    assert link.mode == "RTL"
    assert trial.shell.commander.counters.entered == 1


@pytest.mark.asyncio
async def test_publishes_state_and_intent_every_tick() -> None:
    trial = Trial()
    got: list[tuple[str, bytes]] = []

    class Sink:
        def put(self, key: str, payload: bytes, *, recv_ns: int) -> None:
            got.append((key, payload))

    trial.observer.subscribe(Sink(), category=Category.STATE)
    trial.observer.subscribe(Sink(), category=Category.INTENT)
    for k in range(5):
        await trial.step(k)
    own_keys = [key for key, _ in got if key.endswith("/1")]
    assert own_keys.count(data_key(FLEET, Category.STATE, 1)) == 5
    assert own_keys.count(data_key(FLEET, Category.INTENT, 1)) == 5
    intent = decode(
        next(p for k, p in got if k == data_key(FLEET, Category.INTENT, 1)),
        category=Category.INTENT,
        key_id=1,
    )
    assert isinstance(intent, Intent)
    assert trial.shell.core.inbox.stats().rejected_total == 0


@pytest.mark.asyncio
async def test_the_autopilots_bad_messages_and_unused_reports_are_counted_for_the_log() -> None:
    trial = Trial()
    trial.link.rejected_counts = {"position_out_of_range": 4}
    await trial.step(0)
    trial.clock.t_s = 0.1
    trial.link_clock.set(0.1)
    trial.link.set_telemetry(
        dataclasses.replace(telemetry(trial.own, 0.1, trial.link.mode), alt_msl_m=30_000.0)
    )
    trial.shell.step()
    assert trial.shell.input_rejections() == {
        "message position_out_of_range": 4,
        "own state range": 1,
    }


@pytest.mark.asyncio
async def test_a_second_publisher_of_a_neighbours_id_is_reported() -> None:
    # A spoofer (or a misconfigured second agent) publishes vehicle 2's state just after the
    # real one, at the same rate: every tick the newest sample is the spoofer's.
    trial = Trial()
    spoofer = Encoder(sender_id=2, session=999)
    for k in range(5):
        trial.clock.t_s = t = k * DT_S
        trial.link_clock.set(t)
        trial.link.set_telemetry(telemetry(trial.own, t, trial.link.mode))
        for enc in (trial.enc, spoofer):
            state = trial.other.state(enc, t)
            trial.net.inject(data_key(FLEET, Category.STATE, 2), msgspec.msgpack.encode(state))
        trial.shell.step()
    dup = trial.shell.core.inbox.stats().duplicates[data_key(FLEET, Category.STATE, 2)]
    assert dup.sessions == (2, 999)
