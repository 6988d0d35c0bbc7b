"""Agents benchmark: N full agents (``AgentCore``) at 10 Hz over one local Zenoh router.

Each agent is the real decision tick — snapshot, ``decide_own``, ``VehicleState`` and ``Intent``
out — fed with synthetic own telemetry of an aircraft flying a straight line through a shared
area (so that everyone has neighbours and some are in conflict). On 2 cores the agents are
grouped several to a process (``swarm_ca.agent.group.AgentGroup``): one Zenoh client session and
one inbox per process, each sample decoded once for all its agents. Measured on one host clock:

- state age at receipt: the Zenoh callback's receive time minus ``stamp_ns`` (the bus's delay);
- state age at use: the agent's tick time minus ``stamp_ns`` of the neighbour states it used;
- tick time: wall time of one agent's tick (what limits how many fit on a core).

    python benchmarks/bench_agents.py                   # 100 agents, 4 processes, 10 s
    python benchmarks/bench_agents.py --agents 500 --groups 4
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from sim.vehicle.spawn import free_port
from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.group import AgentGroup
from swarm_ca.agent.tick import CATEGORY, OwnReport
from swarm_ca.io.bus import ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.capture import Capture, Outgoing
from swarm_ca.io.keys import Category, parse_key
from swarm_ca.io.messages import decode
from swarm_ca.io.world import Origin

FLEET = "bench"
ORIGIN = Origin(39.78, -84.08, 300.0)
RATE_HZ = 10.0


def _aircraft(vid: int, n_total: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Start position (ENU) and velocity of aircraft ``vid``: about 5 neighbours within 400 m."""
    rng = np.random.default_rng(seed * 100_003 + vid)
    side = math.sqrt(n_total * math.pi * 400.0**2 / 5.0)
    pos = np.array([rng.uniform(0, side), rng.uniform(0, side), 50.0 + rng.uniform(-10, 10)])
    c = rng.uniform(-math.pi, math.pi)
    return pos, np.array([14.0 * math.cos(c), 14.0 * math.sin(c), 0.0])


async def run_group(a: argparse.Namespace) -> dict[str, Any]:
    ids = list(range(a.first_id, a.first_id + a.count))
    bus = await ZenohBus.open(fleet=FLEET, config=BusConfig(mode="client", connect=(a.connect,)))
    capture = Capture()
    bus.subscribe(capture, category=Category.STATE)
    bus.subscribe(capture, category=Category.INTENT)
    group = AgentGroup(
        [
            AgentConfig(vehicle_id=vid, fleet=FLEET, mavlink="udpin:127.0.0.1:1", origin=ORIGIN)
            for vid in ids
        ],
        sessions=ids,
    )
    kin = {vid: _aircraft(vid, a.total, a.seed) for vid in ids}
    age_rx: list[float] = []
    age_use: list[float] = []
    tick_ms: list[float] = []
    conflicts = 0
    period = 1.0 / RATE_HZ
    start = time.monotonic() + 0.5
    t0_ns = time.time_ns()
    k = 0
    deadline = start + a.duration_s + a.warmup_s
    while time.monotonic() < deadline:
        await asyncio.sleep(max(start + k * period - time.monotonic(), 0.0))
        now = time.time_ns()
        samples = capture.drain()
        measuring = time.monotonic() > start + a.warmup_s
        if measuring:
            for s in samples:
                key = parse_key(s.key, fleet=FLEET)
                if key is not None and key.category is Category.STATE:
                    stamp = decode(s.payload, category=key.category, key_id=key.entity_id).stamp_ns
                    age_rx.append((s.recv_ns - stamp) / 1e6)
        t_s = (now - t0_ns) / 1e9
        own = {}
        for vid in ids:
            p0, v = kin[vid]
            p = p0 + v * t_s
            lat, lon, alt = ORIGIN.to_geodetic(p[None, :])
            own[vid] = OwnReport(
                lat_deg=float(lat[0]),
                lon_deg=float(lon[0]),
                alt_msl_m=float(alt[0]),
                vel_ned_mps=(float(v[1]), float(v[0]), 0.0),
                stamp_ns=now,
            )
        c0 = time.perf_counter()

        def publish(m: Outgoing) -> None:
            bus.publish(m.payload, category=CATEGORY[m.category], entity_id=m.entity_id)

        outs = group.tick(now, samples, own, on_state=publish)
        if measuring:
            tick_ms.append((time.perf_counter() - c0) * 1e3 / len(ids))
            conflicts += sum(o.decision.in_conflict for o in outs.values())
            for held in group.inbox.poll(now_ns=now).states.values():
                age_use.append((now - held.message.stamp_ns) / 1e6)
        for out in outs.values():
            for m in out.publish:
                bus.publish(m.payload, category=CATEGORY[m.category], entity_id=m.entity_id)
        k += 1
    stats = group.inbox.stats()
    await bus.close()
    return {
        "age_rx_ms": age_rx,
        "age_use_ms": age_use,
        "tick_ms": tick_ms,
        "conflicts": conflicts,
        "ticks": k,
        "late": 0,
        "rejected": stats.rejected_total,
    }


def _pct(v: list[float], q: float) -> float:
    return float(np.percentile(v, q)) if v else math.nan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--agents", type=int, default=100)
    ap.add_argument("--groups", type=int, default=4, help="processes the agents are spread over")
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--warmup-s", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument(
        "--switch-interval-s",
        type=float,
        default=0.0005,
        help="the interpreter's thread switch interval (Python's default: 0.005)",
    )
    ap.add_argument("--group", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--first-id", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--count", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--total", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--connect", default="", help=argparse.SUPPRESS)
    ap.add_argument("--out", default="", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.group:
        sys.setswitchinterval(a.switch_interval_s)
        res = asyncio.run(run_group(a))
        Path(a.out).write_text(json.dumps(res))
        return 0

    port = free_port(socket.SOCK_STREAM)
    endpoint = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen(
        [sys.executable, "-m", "swarm_ca.io.router", "--listen", endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert router.stdout is not None
    router.stdout.readline()
    per = math.ceil(a.agents / a.groups)
    procs: list[tuple[subprocess.Popen[bytes], Path]] = []
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"bench_agents_{os.getpid()}"
    tmp.mkdir(exist_ok=True)
    try:
        for g in range(a.groups):
            first = 1 + g * per
            count = min(per, a.agents - g * per)
            if count <= 0:
                break
            out = tmp / f"group{g}.json"
            procs.append(
                (
                    subprocess.Popen(
                        [
                            sys.executable,
                            __file__,
                            "--group",
                            "--first-id",
                            str(first),
                            "--count",
                            str(count),
                            "--total",
                            str(a.agents),
                            "--connect",
                            endpoint,
                            "--out",
                            str(out),
                            "--duration-s",
                            str(a.duration_s),
                            "--warmup-s",
                            str(a.warmup_s),
                            "--seed",
                            str(a.seed),
                            "--switch-interval-s",
                            str(a.switch_interval_s),
                        ]
                    ),
                    out,
                )
            )
        for proc, _ in procs:
            proc.wait(timeout=a.duration_s + a.warmup_s + 120)
    finally:
        for proc, _ in procs:
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGKILL)
        os.kill(router.pid, signal.SIGTERM)
        router.wait(10)
    results = [json.loads(out.read_text()) for _, out in procs if out.exists()]
    rx = [x for r in results for x in r["age_rx_ms"]]
    use = [x for r in results for x in r["age_use_ms"]]
    tick = [x for r in results for x in r["tick_ms"]]
    expected = a.agents * (a.agents - 1) * a.duration_s * RATE_HZ
    print(
        f"# {a.agents} agents in {len(procs)} processes at {RATE_HZ:.0f} Hz, "
        f"{a.duration_s:.0f} s measured; {os.cpu_count()} cores, load "
        f"{os.getloadavg()[0]:.2f}"
    )
    print(
        f"- states received: {len(rx) / len(procs) * len(procs):.0f} by the processes "
        f"(each process receives every state once; {expected / a.agents * len(procs):.0f} "
        "expected at full rate)"
    )
    print(
        f"- state age at receipt: p50 {_pct(rx, 50):.1f} ms, p99 {_pct(rx, 99):.1f} ms, "
        f"max {max(rx, default=math.nan):.1f} ms"
    )
    print(
        f"- state age at use (tick time - stamp): p50 {_pct(use, 50):.1f} ms, "
        f"p99 {_pct(use, 99):.1f} ms"
    )
    print(
        f"- agent tick (group tick / agents): p50 {_pct(tick, 50):.2f} ms, "
        f"p99 {_pct(tick, 99):.2f} ms; "
        f"{sum(r['conflicts'] for r in results)} agent-ticks in conflict"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
