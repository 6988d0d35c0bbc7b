"""The whole decentralised stack as separate processes on loopback.

A Zenoh router (``swarm-ca router``), simulated ArduCopter vehicles (``python -m sim.vehicle``)
and one ``swarm-ca agent`` per vehicle, driven by ``sim.demo.Demo`` with short legs so that the
encounters happen about 20 s into the trial.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from sim.demo import Demo, _pair_metrics, _track, report
from swarm_ca.agent.replay import replay
from swarm_ca.agent.ticklog import LogTick, read_log

pytestmark = pytest.mark.integration

LEG_M = 600.0


def run(demo: Demo) -> None:
    try:
        demo.start()
        asyncio.run(demo.watch())
    finally:
        demo.stop()
    for proc in demo.procs:
        assert proc.popen.poll() is not None, f"{proc.name} still running"


def test_ideal_head_on_and_three_ship_keep_separation_through_the_stack(tmp_path: Path) -> None:
    demo = Demo(
        tmp_path, duration_s=32.0, preset="ideal", groups=("head-on", "three-ship"), leg_m=LEG_M
    )
    demo.garbage = True
    run(demo)
    table = report(demo)
    print(table)
    pairs = _pair_metrics(demo.rec)
    assert {("1", "2"), ("3", "4"), ("3", "5"), ("4", "5")} <= set(pairs)
    assert "Separation kept in every pair: yes" in table
    for (a, b), (_, min_r, t_cpa, _) in pairs.items():
        # A pair that comes close meets when its legs cross (a three-ship pair that stays far
        # apart while the others hold their avoidance has no encounter, and no CPA to speak of).
        # Separation is R laterally or VO vertically: a pair may pass over each other.
        if min_r < 100.0:
            assert 15.0 < t_cpa < 30.0, (a, b, t_cpa)
    conflict_ticks = {}
    for vid in range(1, 6):
        res = replay(tmp_path / "logs" / f"agent-{vid}.tlog")
        # Every decision of the live agent is reproduced from its log, conflicts included
        # (every aircraft the bus saw in conflict has conflict ticks in its log) ...
        assert res.ticks > 250
        assert res.mismatches == 0
        conflict_ticks[vid] = res.conflict_ticks
        if demo.rec.conflict_t.get(vid):
            assert res.conflict_ticks > 0, vid
        # ... and it rejected the bad input on every key kind while its loop ran on.
        for reason in ("malformed", "schema", "non_finite", "range", "key_mismatch", "wrong_kind"):
            assert res.rejected.get(reason, 0) > 10, (vid, res.rejected)
    # Every encounter was avoided, by one aircraft of the pair or both (decentralised, one may
    # open the miss distance before the other's cone ever holds its velocity).
    for a, b in (("1", "2"), ("3", "4"), ("3", "5"), ("4", "5")):
        assert conflict_ticks[int(a)] + conflict_ticks[int(b)] > 0, (a, b, conflict_ticks)


def test_realistic_preset_separation_is_measured_and_reported(tmp_path: Path) -> None:
    demo = Demo(
        tmp_path, duration_s=32.0, preset="realistic", groups=("head-on", "three-ship"), leg_m=LEG_M
    )
    run(demo)
    table = report(demo)
    # The thesis's own software-in-the-loop three-ship lost lateral separation to command delay
    # (Ch. IV §2.2): with lags, wind and noise this is measured, not promised.
    print(table)
    pairs = _pair_metrics(demo.rec)
    assert {("1", "2"), ("3", "4"), ("3", "5"), ("4", "5")} <= set(pairs)
    for metrics in pairs.values():
        assert all(math.isfinite(v) for v in metrics)
    (tmp_path / "realistic_table.md").write_text(table)


def test_a_killed_agent_leaves_presence_and_is_avoided_until_its_state_goes_stale(
    tmp_path: Path,
) -> None:
    demo = Demo(tmp_path, duration_s=14.0, preset="ideal", groups=("head-on",), leg_m=LEG_M)
    demo.kill_at = {2: 8.0}  # shortly after the conflict begins (about 7 s)
    run(demo)
    killed = demo.killed_at_ns[2]
    # Liveliness: the neighbours see agent 2 leave within one lease (1000 ms).
    left = demo.presence_left_ns.get(2)
    assert left is not None
    assert 0 <= left - killed < 1_500_000_000
    # Agent 1 keeps avoiding vehicle 2's last state, propagated, until it is older than
    # max_age_s (1.5 s by default), then drops it.
    ticks = [r for r in read_log(tmp_path / "logs" / "agent-1.tlog") if isinstance(r, LogTick)]
    t_last_state = max(_track(demo.rec, 2)[0]) * 1e9 + demo.t0_ns
    after = [t for t in ticks if t.decision.now_ns > killed]
    seen = [t for t in after if t.decision.neighbours == 1]
    gone = [t for t in after if t.decision.neighbours == 0]
    assert seen, "vehicle 2 vanished at once instead of being dead-reckoned"
    assert all(t.decision.want_avoidance for t in seen)
    assert gone, "vehicle 2 never went stale"
    assert max(t.decision.now_ns for t in seen) - t_last_state <= 1.6e9
    assert min(t.decision.now_ns for t in gone) - t_last_state >= 1.4e9
