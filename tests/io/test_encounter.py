"""The encounter hold rule: when an aircraft's avoidance ends (agent and ground station)."""

from __future__ import annotations

import math

import pytest

from swarm_ca.core import Snapshot, Traffic
from swarm_ca.io.encounter import RELEASE_R, Encounter, hold_step
from swarm_ca.io.world import TrackTable

S = 1_000_000_000
R = 30.0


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
        r_lat_m=R,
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


@pytest.mark.parametrize(
    ("dx_m", "partner_speed_mps", "held"),
    [
        (50.0, 15.5, True),  # near, drawing away at 0.5 m/s: in 5 s still within 2 R
        (RELEASE_R * R - 1.0, 16.0, False),  # near, but beyond 2 R within the look-ahead
        (50.0, 25.0, False),  # near, drawing away fast: released at once
        (RELEASE_R * R + 1.0, 15.0, False),  # beyond 2 R, not closing
    ],
)
def test_a_partner_that_stopped_closing_close_by_still_holds_the_encounter(
    dx_m: float, partner_speed_mps: float, held: bool
) -> None:
    # The partner ahead on the own course, as fast or faster: not closing.
    enc, _ = _step(Encounter(), 0.0, _pair(dx_m, 0.0), in_conflict=True)
    _, want = _step(enc, 4.0, _pair(dx_m, 0.0, partner_speed_mps), in_conflict=False)
    assert want is held


def test_a_track_is_held_within_release_r_of_its_own_widened_radius() -> None:
    own = Traffic.create([1], [[0.0, 0.0, 0.0]], [15.0], [0.0])
    wide_r = 100.0  # an ADS-B track's widened R
    track = Traffic.create([1], [[150.0, 0.0, 0.0]], [16.0], [0.0], r_lat_m=[wide_r])
    snap = Snapshot(own, track)
    table = TrackTable((7,), (70,), 0)
    enc, _ = _step(Encounter(), 0.0, snap, in_conflict=True, table=table)
    _, want = _step(enc, 4.0, snap, in_conflict=False, table=table)
    assert want  # 150 m (+5 m in 5 s) < 2 x 100 m, although beyond 2 x the default 30 m
