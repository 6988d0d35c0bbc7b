"""The centralised and mixed deployments as separate processes on loopback.

A Zenoh router, the ground station (``swarm-ca gcs``), simulated ArduCopter vehicles and agents,
driven by ``sim.demo.Demo`` with short legs so that the encounters happen about 20 s in.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from sim.demo import Demo, _pair_metrics, report
from swarm_ca.agent.ticklog import LogTick, read_log
from swarm_ca.io.keys import Category, parse_key
from swarm_ca.io.messages import Command, Rejected, decode

pytestmark = pytest.mark.integration

LEG_M = 600.0
PERIOD_NS = 100_000_000


def run(demo: Demo) -> None:
    try:
        demo.start()
        asyncio.run(demo.watch())
    finally:
        demo.stop()
    for proc in demo.procs:
        assert proc.popen.poll() is not None, f"{proc.name} still running"


def _ticks(path: Path) -> list[LogTick]:
    return [r for r in read_log(path) if isinstance(r, LogTick)]


def _last_valid_until(ticks: list[LogTick], vid: int) -> list[tuple[int, int]]:
    """(tick time, valid_until_ns of the newest command received so far) per tick."""
    out = []
    valid_until = 0
    for t in ticks:
        for s in t.input.samples:
            key = parse_key(s.key, fleet="demo")
            if key is None or key.category is not Category.CMD or key.entity_id != vid:
                continue
            try:
                msg = decode(s.payload, category=Category.CMD, key_id=vid)
            except Rejected:
                continue
            assert isinstance(msg, Command)
            valid_until = max(valid_until, msg.valid_until_ns)
        out.append((t.decision.now_ns, valid_until))
    return out


def test_centralised_failover_both_ways_during_the_encounters(tmp_path: Path) -> None:
    demo = Demo(
        tmp_path,
        duration_s=40.0,
        preset="ideal",
        groups=("head-on", "three-ship"),
        leg_m=LEG_M,
        mode="centralised",
    )
    # The encounters begin about 15 s in and reach their closest approach at 20-30 s: the
    # ground station dies inside them and comes back before they are over.
    demo.gcs_outage = (18.0, 24.0)
    run(demo)
    table = report(demo)
    print(table)
    assert "Separation kept in every pair: yes" in table
    assert [e for _, e in demo.gcs_events] == ["killed", "restarted"]
    killed_ns = demo.t0_ns + round(demo.gcs_events[0][0] * 1e9)
    for vid in range(1, 6):
        ticks = _ticks(tmp_path / "logs" / f"agent-{vid}.tlog")
        sources = [(t.decision.now_ns, t.decision.source) for t in ticks]
        assert any(s == "gcs" for n, s in sources if n < killed_ns), vid
        # It was following up to the kill ...
        assert all(s == "gcs" for n, s in sources if killed_ns - 2e9 < n < killed_ns), vid
        # ... and decides alone at the latest one decision period after the last command's
        # validity ran out (a SIGKILLed station's liveliness token usually goes even sooner:
        # its TCP link closes at once).
        validity = dict(_last_valid_until(ticks, vid))
        first_own = next(n for n, s in sources if n > killed_ns and s == "own")
        late_ns = first_own - validity[first_own]
        assert late_ns <= PERIOD_NS + 30_000_000, (vid, late_ns / 1e6)
        # Back: after the restart (and the takeover hysteresis) the agent follows again.
        assert sources[-1][1] == "gcs", vid


def test_mixed_trial_keeps_separation(tmp_path: Path) -> None:
    demo = Demo(tmp_path, duration_s=42.0, preset="ideal", leg_m=LEG_M, mode="mixed")
    demo.view_save = tmp_path / "gcs_view.rrd"
    run(demo)
    table = report(demo)
    print(table)
    pairs = _pair_metrics(demo.rec)
    assert {("1", "2"), ("3", "4"), ("3", "5"), ("4", "5"), ("6", "intruder"), ("7", "adsb")} <= (
        set(pairs)
    )
    assert "Separation kept in every pair: yes" in table
    # Everyone took part as laid out: agents alone, agents following, bridged aircraft.
    roles = {leg.vehicle_id: leg.role for leg in demo.legs}
    assert roles == {1: "agent", 2: "follow", 3: "bridged", 4: "follow", 5: "agent"} | {
        6: "follow",
        7: "bridged",
    }
    for vid, role in roles.items():
        if role == "agent":
            assert demo.rec.own_t.get(vid), vid
            assert not demo.rec.following_t.get(vid), vid
        elif role == "follow":
            assert demo.rec.following_t.get(vid), vid
        else:
            # No agent: the ground station commanded it in conflict over its MAVLink link,
            # and its state (published by the ground station) shows the avoidance.
            assert demo.rec.gcs_conflict_t.get(vid), vid
            assert demo.rec.avoiding_t.get(vid), vid
    # Non-cooperative intruders came through the simulated sensor and through ADS-B.
    assert demo.rec.tracks_seen.get("sim", 0) > 50
    assert demo.rec.tracks_seen.get("adsb", 0) > 20
    gcs_log = (tmp_path / "logs" / "gcs.log").read_text()
    assert "Traceback" not in gcs_log
    assert demo.view_save.stat().st_size > 100_000
