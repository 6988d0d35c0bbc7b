"""AgentCore: one tick without I/O, driven by synthetic bus samples and own reports."""

from __future__ import annotations

import math
from collections.abc import Callable

import msgspec
import numpy as np
import pytest
from agent_helpers import (
    T0_NS,
    Flyer,
    config,
    head_on,
    sample,
    state_sample,
    tick_input,
)

from swarm_ca.agent.tick import AgentCore, IntentFlags, TickDecision
from swarm_ca.core import AvoidanceFlags
from swarm_ca.io.capture import Sample
from swarm_ca.io.inbox import Received
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import (
    SCHEMA_VERSION,
    Command,
    Encoder,
    Intent,
    Reason,
    VehicleState,
    decode,
)

DT_S = 0.1


def fly(core: AgentCore, own: Flyer, others: list[Flyer], ticks: int) -> list[TickDecision]:
    enc = {f.vehicle_id: Encoder(sender_id=f.vehicle_id, session=f.vehicle_id) for f in others}
    out = []
    for k in range(ticks):
        t = k * DT_S
        samples = [state_sample(f, enc[f.vehicle_id], t) for f in others]
        out.append(core.tick(tick_input(t, own, samples)).decision)
    return out


def test_head_on_is_detected_at_dmax_and_flown_to_the_right() -> None:
    a, b = head_on(600.0)
    core = AgentCore(config(1), session=11)
    decisions = fly(core, a, [b], 100)
    first = next(k for k, d in enumerate(decisions) if d.in_conflict)
    # Closing at 28 m/s from 600 m: DMAX (400 m) is reached after about 7.1 s.
    assert 6.5 <= first * DT_S <= 7.6
    d = decisions[first]
    assert d.source == "own"
    assert d.want_avoidance
    assert d.course_rate_radps < 0.0  # the tie rule: a right turn
    assert d.sense == 1  # the lower id keeps the tie rule's climb
    assert d.conflict_vehicle_ids == (2,)
    assert d.neighbours == 1


def test_every_tick_publishes_a_valid_state_and_intent() -> None:
    a, b = head_on(600.0)
    core = AgentCore(config(1), session=11)
    enc = Encoder(sender_id=2, session=2)
    out = core.tick(tick_input(7.5, a, [state_sample(b, enc, 7.5)]))
    kinds = {m.category: m for m in out.publish}
    assert set(kinds) == {"state", "intent"}
    state = decode(kinds["state"].payload, category=Category.STATE, key_id=1)
    intent = decode(kinds["intent"].payload, category=Category.INTENT, key_id=1)
    assert isinstance(state, VehicleState)
    assert isinstance(intent, Intent)
    assert state.stamp_ns == a.report(7.5).stamp_ns
    assert intent.in_conflict == out.decision.in_conflict
    assert intent.sense == out.decision.sense


def test_two_agents_reach_opposite_vertical_senses() -> None:
    a, b = head_on(600.0)
    cores = {1: AgentCore(config(1), session=1), 2: AgentCore(config(2), session=2)}
    flyers = {1: a, 2: b}
    inbox: dict[int, list[Sample]] = {1: [], 2: []}
    both = []
    for k in range(120):
        t = k * DT_S
        outs = {
            vid: core.tick(tick_input(t, flyers[vid], inbox[vid])) for vid, core in cores.items()
        }
        inbox = {1: [], 2: []}
        for vid, out in outs.items():
            other = 2 if vid == 1 else 1
            for m in out.publish:
                inbox[other].append(sample(Category(m.category), m.entity_id, m.payload, t))
        if outs[1].decision.in_conflict and outs[2].decision.in_conflict:
            both.append((outs[1].decision.sense, outs[2].decision.sense))
    assert both
    assert all(s1 == -s2 != 0 for s1, s2 in both)


@pytest.mark.parametrize(("age_s", "reason"), [(5.0, Reason.STALE), (-2.0, Reason.FUTURE)])
def test_stale_and_future_states_are_not_used(age_s: float, reason: Reason) -> None:
    a, b = head_on(600.0)
    core = AgentCore(config(1), session=11)
    enc = Encoder(sender_id=2, session=2)
    t = 7.5
    old = b.state(enc, t - age_s)
    d = core.tick(tick_input(t, a, [sample(Category.STATE, 2, msgspec.msgpack.encode(old), t)]))
    assert d.decision.neighbours == 0
    assert not d.decision.in_conflict
    assert core.inbox.stats().rejected.get(reason) == 1


def _garbage(t: float) -> list[Sample]:
    """Bad input on every key kind: each of these must be rejected with its reason."""
    enc3 = Encoder(sender_id=3, session=3)
    b = head_on(600.0)[1]
    good = b.state(Encoder(sender_id=2, session=2), t)
    out = [
        sample(Category.STATE, 7, b"\x00\xffnot msgpack", t),
        sample(Category.TRACK, 5, b"\x93\x01\x02", t),
        sample(Category.INTENT, 8, b"", t),
        sample(Category.CMD, 1, b"garbage", t),
    ]
    raw = msgspec.to_builtins(good)
    out.append(sample(Category.STATE, 9, msgspec.msgpack.encode({**raw, "schema": 99}), t))
    nan = msgspec.structs.replace(good, vehicle_id=10, sender_id=10, lat_deg=math.nan)
    out.append(sample(Category.STATE, 10, msgspec.msgpack.encode(nan), t))
    far = msgspec.structs.replace(good, vehicle_id=11, sender_id=11, lat_deg=95.0)
    out.append(sample(Category.STATE, 11, msgspec.msgpack.encode(far), t))
    spoof = b.state(enc3, t)  # a state of vehicle 3 ...
    spoof = msgspec.structs.replace(spoof, vehicle_id=3)
    out.append(sample(Category.STATE, 12, msgspec.msgpack.encode(spoof), t))  # ... on key 12
    intent_as_state = Intent(
        schema=SCHEMA_VERSION,
        sender_id=13,
        seq=0,
        stamp_ns=good.stamp_ns,
        session=13,
        vehicle_id=13,
        in_conflict=False,
        conflict_vehicle_ids=(),
        conflict_track_ids=(),
        sense=0,
        bound_h=0,
        bound_v=0,
        violation=0,
        evasion_h=0,
        evasion_v=0,
    )
    out.append(sample(Category.STATE, 13, msgspec.msgpack.encode(intent_as_state), t))
    out.append(Sample("swarm/other-fleet/state/2", msgspec.msgpack.encode(good), 0))
    return out


def test_bad_input_is_rejected_counted_and_the_loop_runs_on() -> None:
    a, b = head_on(600.0)
    core = AgentCore(config(1), session=11)
    enc = Encoder(sender_id=2, session=2)
    conflict_at = None
    for k in range(100):
        t = k * DT_S
        samples = [state_sample(b, enc, t), *(_garbage(t) if k % 2 else [])]
        d = core.tick(tick_input(t, a, samples)).decision
        if d.in_conflict and conflict_at is None:
            conflict_at = t
        assert d.neighbours == 1  # the good neighbour is never lost to the bad input
    assert conflict_at is not None
    assert 6.5 <= conflict_at <= 7.6
    rejected = core.inbox.stats().rejected
    for reason in (
        Reason.MALFORMED,
        Reason.SCHEMA,
        Reason.NON_FINITE,
        Reason.RANGE,
        Reason.KEY_MISMATCH,
        Reason.WRONG_KIND,
        Reason.BAD_KEY,
    ):
        assert rejected.get(reason, 0) >= 40, (reason, rejected)
    stats = core.inbox.stats()
    assert stats.received == stats.used + stats.rejected_total + stats.superseded + stats.pending


def test_without_own_report_the_last_decision_is_kept_then_released() -> None:
    a, b = head_on(600.0)
    core = AgentCore(config(1, max_age_s=1.0), session=11)
    enc = Encoder(sender_id=2, session=2)
    for k in range(80):
        core.tick(tick_input(k * DT_S, a, [state_sample(b, enc, k * DT_S)]))
    last = core.last_decision
    assert last is not None
    assert last.want_avoidance
    held = [core.tick(tick_input(8.0 + k * DT_S, None, [])).decision for k in range(1, 15)]
    assert all(d.want_avoidance for d in held[:9])
    assert held[-1].want_avoidance is False
    assert held[-1].source == "none"


OWN_HEAD_ON = Flyer(1, (0.0, -300.0, 50.0), 0.0)


def _partner_turns_away(
    ticks: int, report: Callable[[int, float, bool], Flyer] = lambda k, t, hold: OWN_HEAD_ON
) -> tuple[list[TickDecision], Flyer]:
    """Head-on; the neighbour turns 40 degrees away 1 s into the conflict.

    ``report(k, t, in_hold)`` is the own aircraft as its autopilot reports it at tick k (in_hold:
    the previous decision was in the hold). Returns the decisions and the neighbour as it flew.
    """
    core = AgentCore(config(1, clear_hysteresis_s=1.0), session=11)
    enc = Encoder(sender_id=2, session=2)
    other = Flyer(2, (0.0, 300.0, 50.0), 180.0)
    decisions: list[TickDecision] = []
    turned = False
    for k in range(ticks):
        t = k * DT_S
        if not turned and decisions and decisions[-1].in_conflict and t > 1.0:
            other, turned = other.turned(t, 220.0), True
        in_hold = bool(decisions) and decisions[-1].want_avoidance and not decisions[-1].in_conflict
        own = report(k, t, in_hold)
        decisions.append(core.tick(tick_input(t, own, [state_sample(other, enc, t)])).decision)
    assert turned
    return decisions, other


def test_avoidance_is_held_until_the_partner_has_passed() -> None:
    # The conflict ends when the neighbour turns away, but the two are still closing, so
    # avoidance is held (straight, on the tangent) until the closest approach has passed and
    # the hysteresis has run out.
    own = OWN_HEAD_ON
    decisions, other = _partner_turns_away(300)
    end_conflict = max(k for k, d in enumerate(decisions) if d.in_conflict)
    released = next(k for k, d in enumerate(decisions) if k > end_conflict and not d.want_avoidance)
    gaps = [
        float(np.linalg.norm(own.position(k * DT_S) - other.position(k * DT_S))) for k in range(300)
    ]
    k_cpa = int(np.argmin(gaps))
    assert end_conflict < k_cpa <= released
    assert all(d.want_avoidance for d in decisions[end_conflict:released])
    assert decisions[released].encounter_over


def test_the_hold_flies_one_setpoint_while_the_reports_alternate() -> None:
    # A link that reports a tick late: in the hold, the own reports give the last two
    # velocities by turns (seen in the real stack). The setpoint stays the last command before
    # the hold (encounter rule 5).
    def report(k: int, t: float, in_hold: bool) -> Flyer:
        return OWN_HEAD_ON.turned(t, 8.0) if in_hold and k % 2 else OWN_HEAD_ON

    decisions, _ = _partner_turns_away(150, report)
    held = [d.vel_setpoint_ned_mps for d in decisions if d.want_avoidance and not d.in_conflict]
    assert len(held) > 10
    assert len(set(held)) == 1, sorted(set(held))
    first_hold = next(k for k, d in enumerate(decisions) if d.want_avoidance and not d.in_conflict)
    assert decisions[first_hold - 1].in_conflict
    assert held[0] == decisions[first_hold - 1].vel_setpoint_ned_mps


def _command(t: float, *, turn: float, sense: int, in_conflict: bool) -> Sample:

    stamp = T0_NS + round(t * 1e9)
    cmd = Command(
        schema=SCHEMA_VERSION,
        sender_id=900,
        seq=round(t * 10),
        stamp_ns=stamp,
        session=900,
        vehicle_id=1,
        valid_until_ns=stamp + 500_000_000,
        in_conflict=in_conflict,
        course_rate_radps=turn,
        fpa_rate_radps=0.01 * sense,
        accel_mps2=0.0,
        heading_rate_cmd_radps=-turn,
        pitch_cmd_rad=0.0,
        speed_cmd_mps=14.0,
        vel_setpoint_ned_mps=(14.0, 0.0, 0.0),
        sense=sense,
        bound_h=2 if in_conflict else 0,
        bound_v=1 if in_conflict else 0,
        violation=0,
        evasion_h=int(in_conflict),
        evasion_v=int(in_conflict),
    )
    return sample(Category.CMD, 1, msgspec.msgpack.encode(cmd), t)


def test_ground_station_is_followed_after_the_hysteresis_and_dropped_at_once() -> None:
    a = Flyer(1, (0.0, 0.0, 50.0), 0.0)
    core = AgentCore(config(1, takeover_hysteresis_s=2.0), session=11)
    sources = []
    for k in range(40):
        t = k * DT_S
        cmd = _command(t, turn=-0.05, sense=-1, in_conflict=True)
        sources.append(core.tick(tick_input(t, a, [cmd], gcs_alive=True)).decision.source)
    assert sources[:19] == ["own"] * 19
    assert sources[-1] == "gcs"
    d = core.last_decision
    assert d is not None
    assert d.course_rate_radps == -0.05
    assert d.sense == -1
    # The agent's memory follows the ground station's, so a failover continues its manoeuvre.
    assert core.memory.flags.sense == -1
    assert core.memory.flags.bound_h == 2
    # The ground station's liveliness token disappears: own decision within the same tick.
    t = 40 * DT_S
    cmd = _command(t, turn=-0.05, sense=-1, in_conflict=True)
    d2 = core.tick(tick_input(t, a, [cmd], gcs_alive=False)).decision
    assert d2.source == "own"


def test_ground_station_commands_go_stale_and_the_agent_takes_over() -> None:
    a = Flyer(1, (0.0, 0.0, 50.0), 0.0)
    core = AgentCore(config(1, takeover_hysteresis_s=0.5), session=11)
    for k in range(10):
        t = k * DT_S
        core.tick(
            tick_input(t, a, [_command(t, turn=0.0, sense=0, in_conflict=False)], gcs_alive=True)
        )
    assert core.last_decision is not None
    assert core.last_decision.source == "gcs"
    # No new command: the last one is valid for 0.5 s, then the agent decides alone.
    sources = [
        core.tick(tick_input(1.0 + k * DT_S, a, [], gcs_alive=True)).decision.source
        for k in range(10)
    ]
    assert sources[0] == "gcs"
    assert sources[-1] == "own"
    assert sources.index("own") <= 6


def test_ground_station_is_not_taken_back_mid_encounter_if_it_would_reverse() -> None:
    a, b = head_on(600.0)
    core = AgentCore(config(1, takeover_hysteresis_s=0.5), session=11)
    enc = Encoder(sender_id=2, session=2)
    for k in range(75):  # own avoidance running (right turn)
        core.tick(tick_input(k * DT_S, a, [state_sample(b, enc, k * DT_S)]))
    assert core.last_decision is not None
    assert core.last_decision.in_conflict
    sources = []
    for k in range(75, 95):  # a ground station appears commanding a LEFT turn
        t = k * DT_S
        samples = [state_sample(b, enc, t), _command(t, turn=+0.05, sense=1, in_conflict=True)]
        sources.append(core.tick(tick_input(t, a, samples, gcs_alive=True)).decision.source)
    assert set(sources) == {"own"}


def test_intent_flags_are_the_others_published_flags_built_on_access() -> None:
    def intent(vid: int, sense: int, bound_h: int) -> Received[Intent]:
        msg = Intent(
            stamp_ns=T0_NS,
            vehicle_id=vid,
            in_conflict=True,
            conflict_vehicle_ids=(),
            conflict_track_ids=(),
            sense=sense,
            bound_h=bound_h,
            bound_v=2,
            violation=0,
            evasion_h=1,
            evasion_v=1,
        )
        return Received(key=f"k/{vid}", message=msg, recv_ns=T0_NS)

    intents = {3: intent(3, 1, 1), 5: intent(5, -1, 2), 9: intent(9, 0, 0)}
    flags = IntentFlags(intents, own_id=5)
    assert sorted(flags) == [3, 9]
    assert len(flags) == 2
    assert flags[3] == AvoidanceFlags(0, 1, 1, 1, 2, 1)
    assert dict(flags) == {3: AvoidanceFlags(0, 1, 1, 1, 2, 1), 9: AvoidanceFlags(0, 1, 1, 0, 2, 0)}
    with pytest.raises(KeyError):
        flags[5]  # the own-ship's memory is its own, never its echoed intent
    assert flags.get(4) is None
    assert len(IntentFlags(intents, own_id=1)) == 3


@pytest.mark.parametrize(
    ("bad", "reason"),
    [
        ({"alt_msl_m": 25_000.0}, "range"),
        ({"vel_ned_mps": (300.0, 0.0, 0.0)}, "range"),
        ({"alt_msl_m": math.nan}, "non_finite"),
    ],
)
def test_an_own_report_the_bus_would_reject_is_counted_and_counts_as_none(
    bad: dict[str, object], reason: str
) -> None:
    a, b = head_on(600.0)
    core = AgentCore(config(1, max_age_s=1.0), session=11)
    enc = Encoder(sender_id=2, session=2)
    for k in range(80):
        core.tick(tick_input(k * DT_S, a, [state_sample(b, enc, k * DT_S)]))
    assert core.last_decision is not None
    assert core.last_decision.want_avoidance
    outs = []
    for k in range(1, 15):
        t = 8.0 + k * DT_S
        inp = tick_input(t, a, [state_sample(b, enc, t)])
        assert inp.own is not None
        inp = msgspec.structs.replace(inp, own=msgspec.structs.replace(inp.own, **bad))
        outs.append(core.tick(inp))
    # Never published, never used: the last decision is held for max_age_s, then released
    # (tick rule 2), exactly as without any report.
    assert not any(m.category == "state" for o in outs for m in o.publish)
    assert all(o.decision.want_avoidance for o in outs[:9])
    assert outs[-1].decision.source == "none"
    assert core.own_rejected == {reason: 14}
    # Reported once when the reports turn bad, and once when they are good again.
    events = [e for o in outs for e in o.events if "own report" in e]
    assert len(events) == 1
    assert reason in events[0]
    good = core.tick(tick_input(9.5, a, [state_sample(b, enc, 9.5)]))
    assert good.events == ["own reports valid again"]
    assert any(m.category == "state" for m in good.publish)
