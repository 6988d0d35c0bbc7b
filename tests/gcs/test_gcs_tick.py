"""GcsCore: the ground station's tick, against the agents' own decisions and through failover."""

from __future__ import annotations

import math
from typing import TypedDict

import msgspec
import numpy as np
import pytest
from gcs_helpers import (
    DT_S,
    FLEET,
    ORIGIN,
    Aircraft,
    Trial,
    agent_config,
    gcs_config,
    head_on,
    now_ns,
    three_ship,
    to_samples,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_ca.agent.tick import AgentCore, TickInput
from swarm_ca.gcs.config import ConfigError, GcsConfig
from swarm_ca.gcs.tick import GcsCore, GcsTickInput
from swarm_ca.io.capture import Sample
from swarm_ca.io.keys import Category, data_key
from swarm_ca.io.messages import Command, Encoder, Reason, Track, TrackReport, VehicleState, decode


def _state_samples(fleet: list[Aircraft], t_s: float) -> list[Sample]:
    return [
        a.state_sample(Encoder(sender_id=a.vehicle_id, session=a.vehicle_id), t_s) for a in fleet
    ]


# ------------------------------------------------------------------ centralised == decentralised
@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 6),
    seed=st.integers(0, 2**32 - 1),
)
def test_centralised_and_decentralised_give_the_same_commands_on_one_snapshot(
    n: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    fleet = [
        Aircraft(
            vid,
            np.array([*rng.uniform(-250.0, 250.0, 2), 50.0 + rng.uniform(-8.0, 8.0)]),
            float(rng.uniform(0.0, 360.0)),
            float(rng.uniform(8.0, 20.0)),
        )
        for vid in range(1, n + 1)
    ]
    t = 3.0
    samples = _state_samples(fleet, t)
    gcs = GcsCore(gcs_config(), session=900).tick(GcsTickInput(now_ns=now_ns(t), samples=samples))
    assert sorted(gcs.commands) == list(range(1, n + 1))
    for a in fleet:
        others = [s for s in samples if not s.key.endswith(f"/{a.vehicle_id}")]
        agent = AgentCore(agent_config(a.vehicle_id), session=a.vehicle_id)
        d = agent.tick(TickInput(now_ns=now_ns(t), own=a.report(t), samples=others)).decision
        c = gcs.commands[a.vehicle_id]
        assert d.in_conflict == c.in_conflict
        assert (d.sense, d.bound_h, d.bound_v) == (c.sense, c.bound_h, c.bound_v)
        assert d.conflict_vehicle_ids == c.conflict_vehicle_ids
        for name in ("course_rate_radps", "fpa_rate_radps", "accel_mps2", "speed_cmd_mps"):
            assert getattr(d, name) == pytest.approx(getattr(c, name), rel=1e-9, abs=1e-12), name
        assert d.vel_setpoint_ned_mps == pytest.approx(c.vel_setpoint_ned_mps, abs=1e-9)


@pytest.mark.parametrize("scene", ["head_on", "three_ship"])
def test_centralised_and_decentralised_agree_over_a_whole_encounter(scene: str) -> None:
    """Agents flying their own decisions, a ground station watching the same bus: same commands.

    The agents learn each other's senses one tick late (through ``Intent``); the latched senses
    and the missing-Intent rule make that invisible in the commands.
    """
    fleet = head_on() if scene == "head_on" else three_ship()
    trial = Trial(fleet, agent_kw={"follow_gcs": False})
    trial.start_gcs()
    trial.run(40.0)
    compared = in_conflict = 0
    for decisions, g in zip(trial.history, trial.gcs_history, strict=True):
        assert g is not None
        for vid, d in decisions.items():
            c = g.commands[vid]
            compared += 1
            in_conflict += c.in_conflict
            assert d.in_conflict == c.in_conflict, (vid, d.now_ns)
            assert d.sense == c.sense, (vid, d.now_ns)
            assert d.course_rate_radps == pytest.approx(c.course_rate_radps, abs=1e-9)
            assert d.vel_setpoint_ned_mps == pytest.approx(c.vel_setpoint_ned_mps, abs=1e-9)
    assert in_conflict >= 2 * len(fleet)
    assert compared == len(fleet) * len(trial.history)
    assert trial.separation_kept()[0]


# ------------------------------------------------------------------------------------ failover
def _turn_signs(trial: Trial, vid: int) -> list[float]:
    return [
        math.copysign(1.0, h[vid].course_rate_radps)
        for h in trial.history
        if h[vid].in_conflict and abs(h[vid].course_rate_radps) > 1e-6
    ]


@pytest.mark.parametrize("how", ["killed", "hung"])
@pytest.mark.parametrize("scene", ["head_on", "three_ship"])
def test_ground_station_lost_mid_encounter_the_agents_carry_on(scene: str, how: str) -> None:
    fleet = head_on() if scene == "head_on" else three_ship()
    trial = Trial(fleet, agent_kw={"takeover_hysteresis_s": 2.0})
    trial.start_gcs()
    # Until the encounter is well under way, every agent flies the ground station's commands.
    while not any(d.in_conflict for d in (trial.history or [{}])[-1].values()):
        trial.run(DT_S)
    trial.run(1.0)
    assert all(d.source == "gcs" for d in trial.history[-1].values())
    lost_at = len(trial.history)
    trial.kill_gcs() if how == "killed" else trial.hang_gcs()
    trial.run(30.0)
    validity_ticks = 0 if how == "killed" else round(0.5 / DT_S)
    # Killed: the liveliness token goes, own decision at once. Hung: the last command expires
    # (valid_until_ns) and the agent decides alone at the next tick.
    for vid in trial.agents:
        sources = [h[vid].source for h in trial.history[lost_at:]]
        took_over = sources.index("own")
        assert took_over <= validity_ticks + 1, (vid, sources[:10])
        assert set(sources[took_over:]) == {"own"}
        # No reversal: the turn keeps its hand through the failover.
        assert len(set(_turn_signs(trial, vid))) == 1, vid
    kept, least = trial.separation_kept()
    assert kept, least


@pytest.mark.parametrize("scene", ["head_on", "three_ship"])
def test_ground_station_appearing_mid_encounter_continues_the_agents_manoeuvres(
    scene: str,
) -> None:
    fleet = head_on() if scene == "head_on" else three_ship()
    trial = Trial(fleet, agent_kw={"takeover_hysteresis_s": 1.0})
    while not any(d.in_conflict for d in (trial.history or [{}])[-1].values()):
        trial.run(DT_S)
    trial.run(0.5)
    senses = {vid: d.sense for vid, d in trial.history[-1].items()}
    appeared_at = len(trial.history)
    trial.start_gcs()
    trial.run(40.0)
    for vid in trial.agents:
        # The ground station adopted the agents' memory: its commands keep every sense and turn.
        for g in trial.gcs_history[appeared_at:]:
            assert g is not None
            c = g.commands[vid]
            if c.in_conflict:
                assert c.sense == senses[vid], vid
        assert len(set(_turn_signs(trial, vid))) == 1, vid
        # After the hysteresis every agent follows the ground station again.
        assert trial.history[-1][vid].source == "gcs"
    kept, least = trial.separation_kept()
    assert kept, least


# ------------------------------------------------------------------------------- the messages
def test_each_aircraft_gets_one_valid_command_per_tick() -> None:
    fleet = head_on(350.0)
    core = GcsCore(gcs_config(command_validity_s=0.5), session=900)
    t = 8.0
    out = core.tick(GcsTickInput(now_ns=now_ns(t), samples=_state_samples(fleet, t)))
    cmds = [m for m in out.publish if m.category == "cmd"]
    assert sorted(m.entity_id for m in cmds) == [1, 2]
    for m in cmds:
        c = decode(m.payload, category=Category.CMD, key_id=m.entity_id)
        assert isinstance(c, Command)
        assert c.sender_id == 900
        assert c.stamp_ns == now_ns(t)
        assert c.valid_until_ns == now_ns(t) + 500_000_000
        assert c.in_conflict
        assert c.evasion_h == 1
    # The two senses are opposite: the production vertical coordination ran.
    assert out.commands[1].sense == -out.commands[2].sense != 0


def test_command_ids_limit_who_is_commanded() -> None:
    fleet = head_on(350.0)
    core = GcsCore(gcs_config(command_ids=frozenset({2})), session=900)
    out = core.tick(GcsTickInput(now_ns=now_ns(8.0), samples=_state_samples(fleet, 8.0)))
    assert sorted(out.commands) == [2]
    assert out.commands[2].conflict_vehicle_ids == (1,)


def test_bad_input_is_rejected_and_counted_and_the_tick_goes_on() -> None:
    fleet = head_on(600.0)
    core = GcsCore(gcs_config(), session=900)
    t = 8.0
    bad = [
        Sample(data_key(FLEET, Category.STATE, 7), b"\x00garbage", now_ns(t)),
        Sample(data_key(FLEET, Category.TRACK, 8), b"", now_ns(t)),
        Sample(data_key(FLEET, Category.INTENT, 9), b"\x91\x01", now_ns(t)),
        Sample("swarm/test/state/007", b"", now_ns(t)),
    ]
    out = core.tick(GcsTickInput(now_ns=now_ns(t), samples=bad + _state_samples(fleet, t)))
    assert sorted(out.commands) == [1, 2]
    stats = core.inbox.stats()
    assert stats.rejected[Reason.MALFORMED] == 3
    assert stats.rejected[Reason.BAD_KEY] == 1


def test_a_bridged_aircraft_is_published_and_commanded_with_the_hold_rule() -> None:
    a, b = head_on(600.0)
    core = GcsCore(gcs_config(clear_hysteresis_s=3.0), session=900)
    wants = []
    for k in range(400):
        t = k * DT_S
        bridged = a.bridged(t)
        out = core.tick(
            GcsTickInput(now_ns=now_ns(t), samples=_state_samples([b], t), bridged=[bridged])
        )
        states = [m for m in out.publish if m.category == "state"]
        assert [m.entity_id for m in states] == [1]
        s = decode(states[0].payload, category=Category.STATE, key_id=1)
        assert isinstance(s, VehicleState)
        assert s.sender_id == 1
        assert out.commands[1].bridged
        assert not out.commands[2].bridged
        wants.append((out.commands[1].in_conflict, out.commands[1].want_avoidance))
        for f in (a, b):
            f.pos_enu_m = f.pos_enu_m + f.vel_enu_mps * DT_S
    in_conflict = [c for c, _ in wants]
    last_conflict = max(k for k, c in enumerate(in_conflict) if c)
    # Held past the conflict: the hysteresis at least, and while the other aircraft closes.
    assert all(w for _, w in wants[min(k for k, c in enumerate(in_conflict) if c) : last_conflict])
    assert wants[last_conflict + round(3.0 / DT_S) - 1][1]
    assert not wants[-1][1]


def test_a_stale_bridged_report_is_not_used() -> None:
    a = head_on(600.0)[0]
    core = GcsCore(gcs_config(max_age_s=1.0), session=900)
    old = a.bridged(0.0)
    out = core.tick(GcsTickInput(now_ns=now_ns(5.0), samples=[], bridged=[old]))
    assert out.commands == {}
    assert not out.publish


def test_a_bridged_report_the_bus_would_reject_is_counted_and_not_used() -> None:
    a = head_on(600.0)[0]
    core = GcsCore(gcs_config(), session=900)
    good = a.bridged(0.0)
    fast = msgspec.structs.replace(good, vel_ned_mps=(300.0, 0.0, 0.0))
    outs = [
        core.tick(GcsTickInput(now_ns=good.stamp_ns + k, samples=[], bridged=[fast]))
        for k in range(3)
    ]
    assert all(o.commands == {} and not o.publish for o in outs)
    assert core.bridged_rejected == {"range": 3}
    events = [e for o in outs for e in o.events]
    assert len(events) == 1
    assert "bridged vehicle 1: report rejected (range" in events[0]
    back = core.tick(GcsTickInput(now_ns=good.stamp_ns + 3, samples=[], bridged=[good]))
    assert "bridged vehicle 1: reports valid again" in back.events
    assert [m.entity_id for m in back.publish if m.category == "state"] == [1]


def test_intruder_tracks_are_avoided_and_never_coordinated() -> None:
    own = Aircraft(1, np.array([0.0, -150.0, 50.0]), 0.0)
    t = 0.0
    lat, lon, alt = ORIGIN.to_geodetic(np.array([[0.0, 150.0, 50.0]]))
    track = Track(
        track_id=42,
        lat_deg=float(lat[0]),
        lon_deg=float(lon[0]),
        alt_msl_m=float(alt[0]),
        vel_ned_mps=(-14.0, 0.0, 0.0),
        pos_sigma_h_m=5.0,
        pos_sigma_v_m=5.0,
        vel_sigma_h_mps=0.5,
        vel_sigma_v_mps=0.5,
        t_valid_ns=now_ns(t),
        source="sim",
    )
    report = Encoder(sender_id=77, session=77).stamp(
        TrackReport(sensor_id=77, stamp_ns=now_ns(t), tracks=(track,))
    )
    track_sample = Sample(
        data_key(FLEET, Category.TRACK, 77), msgspec.msgpack.encode(report), now_ns(t)
    )
    samples = [*_state_samples([own], t), track_sample]
    out = GcsCore(gcs_config(), session=900).tick(GcsTickInput(now_ns=now_ns(t), samples=samples))
    c = out.commands[1]
    assert c.in_conflict
    assert c.conflict_track_ids == (42,)
    assert c.conflict_vehicle_ids == ()
    assert sorted(out.commands) == [1]  # the intruder is not commanded


def test_published_commands_reach_an_agent_and_are_followed() -> None:
    a, b = head_on(600.0)
    core = GcsCore(gcs_config(), session=900)
    agent = AgentCore(agent_config(1, takeover_hysteresis_s=0.2), session=1)
    samples: list[Sample] = []
    for k in range(5):
        t = k * DT_S
        d = agent.tick(
            TickInput(now_ns=now_ns(t), own=a.report(t), samples=samples, gcs_alive=True)
        ).decision
        out = core.tick(GcsTickInput(now_ns=now_ns(t), samples=_state_samples([a, b], t)))
        samples = to_samples(out.publish, t) + _state_samples([b], t)
    assert d.source == "gcs"


class BadSettings(TypedDict, total=False):
    """The :class:`GcsConfig` fields the bad-configuration cases set."""

    command_validity_s: float
    gcs_id: int
    rate_hz: float


@pytest.mark.parametrize(
    ("kw", "text"),
    [
        ({"command_validity_s": 0.05}, "at least one decision period"),
        ({"command_validity_s": 2.0}, "must not exceed max_age_s"),
        ({"gcs_id": 0}, "gcs_id"),
        ({"rate_hz": -1.0}, "rate_hz"),
    ],
)
def test_bad_configuration_says_what_to_fix(kw: BadSettings, text: str) -> None:
    with pytest.raises(ConfigError, match=text):
        GcsConfig(fleet=FLEET, **kw)


def _intent(vid: int, *, sense: int, following: bool, t_s: float) -> Sample:
    from swarm_ca.io.messages import Intent

    msg = Encoder(sender_id=vid, session=vid).stamp(
        Intent(
            vehicle_id=vid,
            stamp_ns=now_ns(t_s),
            in_conflict=True,
            conflict_vehicle_ids=(3 - vid,),
            conflict_track_ids=(),
            sense=sense,
            bound_h=1,
            bound_v=2,
            violation=0,
            evasion_h=1,
            evasion_v=1,
            following_gcs=following,
        )
    )
    return Sample(data_key(FLEET, Category.INTENT, vid), msgspec.msgpack.encode(msg), now_ns(t_s))


@pytest.mark.parametrize("following", [False, True])
def test_the_memory_of_agents_flying_their_own_decisions_is_adopted(following: bool) -> None:
    """Rule 5: a ground station arriving mid-encounter keeps the senses the agents latched."""
    fleet = head_on(350.0)
    t = 8.0
    fresh = GcsCore(gcs_config(), session=900).tick(
        GcsTickInput(now_ns=now_ns(t), samples=_state_samples(fleet, t))
    )
    natural = {vid: c.sense for vid, c in fresh.commands.items()}
    assert natural[1] == -natural[2] != 0
    # The agents latched the other way round (e.g. after a lost Intent, or other traffic).
    intents = [
        _intent(1, sense=natural[2], following=following, t_s=t),
        _intent(2, sense=natural[1], following=following, t_s=t),
    ]
    out = GcsCore(gcs_config(), session=900).tick(
        GcsTickInput(now_ns=now_ns(t), samples=_state_samples(fleet, t) + intents)
    )
    got = {vid: c.sense for vid, c in out.commands.items()}
    if following:
        assert got == natural  # the agents fly our commands: our memory is the authority
    else:
        assert got == {1: natural[2], 2: natural[1]}
