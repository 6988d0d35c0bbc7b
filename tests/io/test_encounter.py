"""The encounter hold rule: when an aircraft's avoidance ends (agent and ground station)."""

from __future__ import annotations

import math

from swarm_ca.core import Snapshot, Traffic
from swarm_ca.io.encounter import Encounter, held_setpoint, hold_step
from swarm_ca.io.world import TrackTable

S = 1_000_000_000


def _step(
    enc: Encounter,
    t_s: float,
    snap: Snapshot,
    *,
    in_conflict: bool,
    table: TrackTable | None = None,
) -> tuple[Encounter, bool]:
    return hold_step(
        enc,
        now_ns=round(t_s * S),
        in_conflict=in_conflict,
        partners=frozenset({(0, 2)}) if table is None else frozenset({(7, 70)}),
        snapshot=snap,
        table=TrackTable((), (), 0) if table is None else table,
        own_id=1,
        clear_hysteresis_s=3.0,
        dmax_m=400.0,
    )


def _pair(dx_m: float, partner_course_rad: float, partner_speed_mps: float = 15.0) -> Snapshot:
    """Own-ship at the origin flying east at 15 m/s; the partner dx_m east of it."""
    return Snapshot.of(
        Traffic.create(
            [1, 2],
            [[0.0, 0.0, 0.0], [dx_m, 0.0, 0.0]],
            [15.0, partner_speed_mps],
            [0.0, partner_course_rad],
        )
    )


def test_avoidance_is_held_for_the_hysteresis_then_while_the_partner_closes() -> None:
    enc, want = _step(Encounter(), 0.0, _pair(300.0, math.pi), in_conflict=True)
    assert want
    enc, want = _step(enc, 1.0, _pair(300.0, 0.0), in_conflict=False)  # parallel, 300 m
    assert want  # within the hysteresis
    enc, want = _step(enc, 4.0, _pair(300.0, math.pi), in_conflict=False)  # closing head-on
    assert want
    enc, want = _step(enc, 5.0, _pair(300.0, 0.0), in_conflict=False)  # not closing, far
    assert not want
    assert not enc.active


def test_a_partner_that_stopped_closing_releases_the_encounter_after_the_hysteresis() -> None:
    # The partner ahead on the own course and faster: drawing away, however near.
    enc, _ = _step(Encounter(), 0.0, _pair(40.0, 0.0), in_conflict=True)
    _, want = _step(enc, 2.0, _pair(40.0, 0.0, 16.0), in_conflict=False)
    assert want  # within the hysteresis
    _, want = _step(enc, 4.0, _pair(40.0, 0.0, 16.0), in_conflict=False)
    assert not want


def test_a_closing_track_partner_holds_the_encounter() -> None:
    own = Traffic.create([1], [[0.0, 0.0, 0.0]], [15.0], [0.0])
    track = Traffic.create([1], [[150.0, 0.0, 0.0]], [10.0], [math.pi], r_lat_m=[100.0])
    snap = Snapshot(own, track)
    table = TrackTable((7,), (70,), 0)
    enc, _ = _step(Encounter(), 0.0, snap, in_conflict=True, table=table)
    _, want = _step(enc, 4.0, snap, in_conflict=False, table=table)
    assert want
    gone = Snapshot(own, Traffic.empty())  # rule 3: a partner no longer in the snapshot
    _, want = _step(enc, 4.0, gone, in_conflict=False, table=TrackTable((), (), 0))
    assert not want


def _fly(
    enc: Encounter, t_s: float, *, in_conflict: bool, setpoint: tuple[float, float, float]
) -> tuple[Encounter, tuple[float, float, float], bool]:
    enc, want = _step(enc, t_s, _pair(300.0, math.pi), in_conflict=in_conflict)
    enc, flown = held_setpoint(enc, in_conflict=in_conflict, want=want, setpoint_ned_mps=setpoint)
    return enc, flown, want


def test_the_hold_flies_the_last_command_whatever_the_reports_say() -> None:
    # A link that reports a tick late gives, in the hold, the last two setpoints by turns; an
    # autopilot that lags reports a velocity that has not yet flown the last commands.
    enc, flown, _ = _fly(Encounter(), 0.0, in_conflict=True, setpoint=(10.0, 5.0, 0.0))
    assert flown == (10.0, 5.0, 0.0)  # in conflict: the decision's own
    last = (11.0, 4.5, 0.5)
    enc, flown, _ = _fly(enc, 0.1, in_conflict=True, setpoint=last)
    assert flown == last
    lagging = (12.0, 3.0, 0.0)  # first tick out of conflict: the velocity as reported
    enc, flown, want = _fly(enc, 0.2, in_conflict=False, setpoint=lagging)
    assert want
    assert flown == last
    for k, reported in enumerate([(10.0, 5.0, 0.0), lagging, (11.0, 4.0, -1.0)] * 3):
        enc, flown, want = _fly(enc, 0.3 + 0.1 * k, in_conflict=False, setpoint=reported)
        assert want
        assert flown == last
    # In conflict again: the decision's own; the next hold latches that tick's command.
    enc, flown, _ = _fly(enc, 2.0, in_conflict=True, setpoint=(9.0, 6.0, 0.0))
    assert flown == (9.0, 6.0, 0.0)
    enc, flown, _ = _fly(enc, 2.1, in_conflict=False, setpoint=(8.0, 7.0, 0.0))
    assert flown == (9.0, 6.0, 0.0)
    enc, flown, _ = _fly(enc, 2.2, in_conflict=False, setpoint=(1.0, 1.0, 0.0))
    assert flown == (9.0, 6.0, 0.0)


def test_a_hold_without_a_command_before_it_latches_its_first_setpoint() -> None:
    # An encounter whose memory has no command (e.g. restored from before this rule).
    enc, want = _step(Encounter(), 0.0, _pair(300.0, math.pi), in_conflict=True)
    enc, want = _step(enc, 0.1, _pair(300.0, math.pi), in_conflict=False)
    assert want
    assert enc.commanded_ned_mps is None
    enc, flown = held_setpoint(enc, in_conflict=False, want=want, setpoint_ned_mps=(7.0, 1.0, 0.0))
    assert flown == (7.0, 1.0, 0.0)
    enc, flown = held_setpoint(enc, in_conflict=False, want=want, setpoint_ned_mps=(2.0, 2.0, 0.0))
    assert flown == (7.0, 1.0, 0.0)


def test_an_encounter_over_forgets_the_held_setpoint() -> None:
    enc, _, _ = _fly(Encounter(), 0.0, in_conflict=True, setpoint=(10.0, 5.0, 0.0))
    enc, _, _ = _fly(enc, 0.1, in_conflict=False, setpoint=(12.0, 3.0, 0.0))
    enc, want = _step(enc, 5.0, _pair(300.0, 0.0), in_conflict=False)  # not closing, far
    assert not want
    assert enc == Encounter()
    enc, flown = held_setpoint(enc, in_conflict=False, want=want, setpoint_ned_mps=(1.0, 2.0, 3.0))
    assert flown == (1.0, 2.0, 3.0)
    assert enc.held_ned_mps is None
    assert enc.commanded_ned_mps is None
