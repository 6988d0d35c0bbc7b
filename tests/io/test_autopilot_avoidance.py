"""The avoidance state machine's rules (swarm_ca.io.autopilot.avoidance), one test per rule."""

from __future__ import annotations

from swarm_ca.io.autopilot import (
    AvoidanceChanged,
    AvoidanceMachine,
    AvoidanceState,
    ModeChanged,
    ModeSource,
)

S = AvoidanceState


def machine(mode: str = "AUTO") -> AvoidanceMachine:
    m = AvoidanceMachine(vehicle_id=7, mission_mode="AUTO", guided_mode="GUIDED")
    m.on_mode(0.0, mode)
    m.take_events()
    return m


def _state(m: AvoidanceMachine) -> AvoidanceState:
    """``m.state``, read afresh: mypy keeps it narrowed across the calls that change it."""
    return m.state


def test_rule1_enter_only_from_the_mission_mode_and_armed() -> None:
    m = machine("LOITER")
    out = m.enter(1.0, armed=True)
    assert out is not None
    assert out.state is S.IDLE
    assert "LOITER" in out.reason
    m = machine()
    out = m.enter(1.0, armed=False)
    assert out is not None
    assert "disarmed" in out.reason
    assert (
        AvoidanceMachine(vehicle_id=1, mission_mode="AUTO", guided_mode="GUIDED").enter(
            0.0, armed=True
        )
        is not None
    )  # no heartbeat yet
    m = machine()
    assert m.enter(1.0, armed=True) is None
    assert m.state is S.ENTERING
    assert m.wanted_mode == "GUIDED"
    assert m.streaming


def test_rule2_entering_becomes_active_on_ack_or_heartbeat_and_idle_on_refusal() -> None:
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.01, "AUTO")  # still the old mode: not someone else's
    assert m.state is S.ENTERING
    m.on_mode_answer(1.02, "GUIDED", accepted=True, detail="ACCEPTED")
    assert _state(m) is S.ACTIVE
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.02, "GUIDED")
    assert m.state is S.ACTIVE
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode_answer(1.3, "GUIDED", accepted=False, detail="DENIED")
    assert m.state is S.IDLE
    assert not m.streaming
    assert "DENIED" in m.last_reason


def test_rule4_someone_elses_mode_yields_and_rule5_until_the_encounter_ends() -> None:
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.02, "GUIDED")
    m.take_events()
    m.on_mode(5.0, "RTL")
    assert m.state is S.YIELDED
    assert not m.streaming
    assert m.wanted_mode is None
    ev = m.take_events()
    assert ModeChanged(7, "RTL", "GUIDED", ModeSource.OTHER, 5.0) in ev
    assert any(isinstance(e, AvoidanceChanged) and e.state is S.YIELDED for e in ev)
    m.on_mode(6.0, "AUTO")  # the pilot hands back: still yielded for this encounter
    out = m.enter(6.5, armed=True)
    assert out is not None
    assert out.state is S.YIELDED
    m.end_encounter(7.0)
    assert _state(m) is S.IDLE
    assert m.enter(8.0, armed=True) is None


def test_rule4_applies_while_entering_and_returning() -> None:
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.02, "LAND")
    assert m.state is S.YIELDED
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.02, "GUIDED")
    m.end(3.0)
    m.on_mode(3.01, "GUIDED")  # not switched yet
    assert m.state is S.RETURNING
    m.on_mode(3.02, "RTL")
    assert _state(m) is S.YIELDED


def test_rule6_end_hands_back_to_the_mode_it_left() -> None:
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.02, "GUIDED")
    assert m.end(3.0) is None
    assert m.state is S.RETURNING
    assert m.wanted_mode == "AUTO"
    assert not m.streaming
    m.on_mode(3.02, "AUTO")
    assert _state(m) is S.IDLE
    assert m.end(4.0) is not None  # nothing to hand back


def test_rule6_refused_hand_back_goes_idle_with_the_reason() -> None:
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.02, "GUIDED")
    m.end(3.0)
    m.on_mode_answer(3.3, "AUTO", accepted=False, detail="no answer")
    assert m.state is S.IDLE
    assert "no answer" in m.last_reason


def test_rule7_attribution() -> None:
    m = machine()
    m.enter(1.0, armed=True)
    m.on_mode(1.02, "GUIDED")
    ev = [e for e in m.take_events() if isinstance(e, ModeChanged)]
    assert ev[0].by is ModeSource.US
    m.end(2.0)
    m.on_mode(2.02, "AUTO")
    ev = [e for e in m.take_events() if isinstance(e, ModeChanged)]
    assert ev[0].by is ModeSource.US
    m.on_mode(9.0, "GUIDED")  # long after any request of ours: someone else's
    ev = [e for e in m.take_events() if isinstance(e, ModeChanged)]
    assert ev[0].by is ModeSource.OTHER


def test_takeover_modes_are_configurable() -> None:
    m = AvoidanceMachine(
        vehicle_id=1,
        mission_mode="AUTO",
        guided_mode="GUIDED",
        takeover_modes=frozenset({"AUTO", "LOITER"}),
    )
    m.on_mode(0.0, "LOITER")
    assert m.enter(1.0, armed=True) is None
    assert m.handback_mode == "LOITER"
