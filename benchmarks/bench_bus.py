"""Bus benchmark: N agents publishing VehicleState at 10 Hz through one local router.

The agents are grouped into a few processes (one Zenoh client session each, as a simulation or
a multi-vehicle ground link would be). Every process publishes its agents' states and, like a
decentralised agent, receives every other agent's state into an ``Inbox`` and polls it at the
publishing rate. Two ages are measured on one host clock:

- *at receipt*: receive time in the Zenoh callback minus ``stamp_ns`` -- the bus's own delay;
- *at the tick*: the tick time minus ``stamp_ns`` -- what the decision loop sees (includes the
  wait for the next tick, about half a period on average).

Usage::

    python benchmarks/bench_bus.py                 # 100 agents in 4 processes, 10 s measured
    python benchmarks/bench_bus.py --agents 500
    python benchmarks/bench_bus.py --agents 500 --groups 2 --duration-s 20

The router is ``python -m swarm_ca.io.router`` (a Python session in router mode).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sim.vehicle.spawn import free_port, read_line
from swarm_ca.io.bus import ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.inbox import Inbox, Snapshot
from swarm_ca.io.keys import Category, parse_key
from swarm_ca.io.messages import Encoder, TimeLimits, VehicleState

FLEET = "bench"
NS = 1_000_000_000
CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")


# ----------------------------------------------------------------------------- one group


async def run_group(args: argparse.Namespace) -> dict[str, Any]:
    own_ids = list(range(args.first_id, args.first_id + args.count))
    own = set(own_ids)
    config = BusConfig(mode="client", connect=(args.connect,))
    bus = await ZenohBus.open(fleet=FLEET, config=config)
    inbox = Inbox(
        fleet=FLEET,
        limits=TimeLimits(max_age_ns=10 * NS, max_future_ns=NS),
        max_keys=args.agents + 16,
    )
    bus.subscribe(inbox, category=Category.STATE)
    encoders = {vehicle_id: Encoder(sender_id=vehicle_id) for vehicle_id in own_ids}
    period_ns = NS // args.rate_hz
    window_start_ns = args.start_ns + int(args.warmup_s * NS)
    window_end_ns = window_start_ns + int(args.duration_s * NS)
    receipt_ages: list[int] = []
    tick_ages: list[int] = []
    publish_s: list[float] = []
    late_ticks = 0
    at_start: dict[int, tuple[int, int, int]] | None = None
    at_end: dict[int, tuple[int, int, int]] = {}

    def tally(snapshot: Snapshot) -> dict[int, tuple[int, int, int]]:
        """Per other agent: samples received, superseded, and the seq of the one held.

        The difference of two tallies gives what arrived against what was sent (seq counts
        every publication), so the delivered fraction needs no assumption about timing.
        """
        keys = inbox.stats().keys
        counts = {}
        for vehicle_id, received in snapshot.states.items():
            key_counts = keys.get(received.key)
            if vehicle_id not in own and key_counts is not None:
                counts[vehicle_id] = (
                    key_counts.received,
                    key_counts.superseded,
                    received.message.seq,
                )
        return counts

    tick = 0
    try:
        while True:
            tick_ns = args.start_ns + args.phase_ns + tick * period_ns
            tick += 1
            wait_ns = tick_ns - time.time_ns()
            if wait_ns > 0:
                await asyncio.sleep(wait_ns / NS)
            if tick_ns >= window_end_ns:
                break
            in_window = tick_ns >= window_start_ns
            woke_ns = time.time_ns()
            started = time.perf_counter()
            for vehicle_id in own_ids:
                message = VehicleState(
                    stamp_ns=time.time_ns(),
                    vehicle_id=vehicle_id,
                    lat_deg=39.78,
                    lon_deg=-84.05,
                    alt_msl_m=300.0,
                    vel_ned_mps=(20.0, 0.0, 0.0),
                    mode="AUTO",
                )
                payload = encoders[vehicle_id].encode(message)
                bus.publish(payload, category=Category.STATE, entity_id=vehicle_id)
            published_s = time.perf_counter() - started
            now_ns = time.time_ns()
            snapshot = inbox.poll(now_ns=now_ns)
            if not in_window:
                continue
            if at_start is None:
                at_start = tally(snapshot)
            if tick_ns + period_ns >= window_end_ns:
                at_end = tally(snapshot)
            publish_s.append(published_s)
            if woke_ns - tick_ns > period_ns // 2:
                late_ticks += 1
            for key in snapshot.fresh:
                parsed = parse_key(key, fleet=FLEET)
                if parsed is None or parsed.entity_id in own:
                    continue
                received = snapshot.states.get(parsed.entity_id)
                if received is not None and received.key == key:
                    receipt_ages.append(received.recv_ns - received.message.stamp_ns)
                    tick_ages.append(now_ns - received.message.stamp_ns)
    finally:
        await bus.close()
    start = at_start or {}
    both = start.keys() & at_end.keys()
    return {
        "count": len(own_ids),
        "others": len(both),
        "received": sum(at_end[v][0] - start[v][0] for v in both),
        "superseded": sum(at_end[v][1] - start[v][1] for v in both),
        "expected": sum(at_end[v][2] - start[v][2] for v in both),
        "receipt_ages_ns": receipt_ages,
        "tick_ages_ns": tick_ages,
        "publish_s": publish_s,
        "late_ticks": late_ticks,
        "ticks": len(publish_s),
    }


# ----------------------------------------------------------------------------- orchestration


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process, from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_PER_S


def host_cpu_s() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole host so far, all cores, from /proc/stat."""
    fields = [int(f) for f in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = fields[3] + fields[4]  # idle + iowait
    total = sum(fields[:8])
    return (total - idle) / CLOCK_TICKS_PER_S, total / CLOCK_TICKS_PER_S


def percentiles_ms(values_ns: Sequence[int]) -> str:
    if not values_ns:
        return "n/a"
    p50, p99, p100 = np.percentile(np.asarray(values_ns, dtype=float), [50, 99, 100]) / 1e6
    return f"p50 {p50:6.2f} ms   p99 {p99:6.2f} ms   max {p100:7.2f} ms"


def orchestrate(args: argparse.Namespace) -> int:
    load_before = os.getloadavg()[0]
    endpoint = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    processes: list[subprocess.Popen[bytes]] = []
    try:
        router = subprocess.Popen(
            [sys.executable, "-m", "swarm_ca.io.router", "--listen", endpoint],
            stdout=subprocess.PIPE,
        )
        processes.append(router)
        read_line(router, 30.0, "the router")
        start_ns = time.time_ns() + int(args.startup_s * NS)
        sizes = [
            args.agents // args.groups + (g < args.agents % args.groups) for g in range(args.groups)
        ]
        first = 1
        groups: list[subprocess.Popen[bytes]] = []
        for size in sizes:
            group = subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    "--role=group",
                    f"--connect={endpoint}",
                    f"--agents={args.agents}",
                    f"--first-id={first}",
                    f"--count={size}",
                    f"--rate-hz={args.rate_hz}",
                    f"--start-ns={start_ns}",
                    # Agents' ticks are not aligned in a real fleet; neither are the groups'.
                    f"--phase-ns={len(groups) * NS // (args.rate_hz * args.groups)}",
                    f"--warmup-s={args.warmup_s}",
                    f"--duration-s={args.duration_s}",
                ],
                stdout=subprocess.PIPE,
            )
            processes.append(group)
            groups.append(group)
            first += size
        window_start_ns = start_ns + int(args.warmup_s * NS)
        time.sleep(max(0.0, (window_start_ns - time.time_ns()) / NS))
        cpu_start = {p.pid: cpu_s(p.pid) for p in processes}
        host_start = host_cpu_s()
        time.sleep(args.duration_s * 0.98)
        cpu_end = {p.pid: cpu_s(p.pid) for p in processes}
        host_end = host_cpu_s()
        results = []
        for group in groups:
            out, _ = group.communicate(timeout=60.0)
            if group.returncode != 0:
                print(f"group {group.pid} failed with {group.returncode}", file=sys.stderr)
                return 1
            results.append(json.loads(out.decode().strip().splitlines()[-1]))
        router.send_signal(signal.SIGINT)
        router.wait(timeout=10.0)
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10.0)
    window_s = args.duration_s * 0.98
    cpu_pct = {pid: 100.0 * (cpu_end[pid] - cpu_start[pid]) / window_s for pid in cpu_start}
    cores = os.cpu_count() or 1
    host_busy_pct = (
        100.0 * cores * (host_end[0] - host_start[0]) / max(host_end[1] - host_start[1], 1e-9)
    )
    report(
        args,
        results,
        router_cpu=cpu_pct[router.pid],
        group_cpu=[cpu_pct[g.pid] for g in groups],
        load_before=load_before,
        host_busy_pct=host_busy_pct,
    )
    return 0


def report(
    args: argparse.Namespace,
    results: list[dict[str, Any]],
    *,
    router_cpu: float,
    group_cpu: list[float],
    load_before: float,
    host_busy_pct: float,
) -> None:
    receipt = [a for r in results for a in r["receipt_ages_ns"]]
    at_tick = [a for r in results for a in r["tick_ages_ns"]]
    received = sum(r["received"] for r in results)
    expected = sum(r["expected"] for r in results)
    superseded = sum(r["superseded"] for r in results)
    publish = np.asarray([s for r in results for s in r["publish_s"]])
    late = sum(r["late_ticks"] for r in results)
    ticks = sum(r["ticks"] for r in results)
    per_group_rx = args.rate_hz * (args.agents - args.agents / args.groups)
    cores = os.cpu_count() or 1
    print(
        f"bench_bus: {args.agents} agents in {args.groups} processes at {args.rate_hz} Hz through"
        f" one router (python -m swarm_ca.io.router), {args.duration_s:.0f} s measured,"
        f" {cores} cores, load average {load_before:.1f} before the run"
    )
    print(
        f"  offered        {args.agents * args.rate_hz:8.0f} states/s published;"
        f" each process receives ~{per_group_rx:.0f}/s (router fan-out"
        f" ~{per_group_rx * args.groups:.0f}/s)"
    )
    delivered_pct = 100.0 * received / expected if expected else float("nan")
    superseded_pct = 100.0 * superseded / received if received else float("nan")
    print(
        f"  delivered      {delivered_pct:8.2f} % of the others' states"
        f" (by sequence numbers; {superseded_pct:.2f} % superseded before a tick took them)"
    )
    print(f"  age at receipt {percentiles_ms(receipt)}   (recv - stamp, {len(receipt)} samples)")
    print(f"  age at tick    {percentiles_ms(at_tick)}   (tick - stamp)")
    if publish.size:
        p50, p99 = np.percentile(publish * 1e3, [50, 99])
        print(
            f"  publishing     p50 {p50:6.2f} ms   p99 {p99:6.2f} ms per tick of"
            f" ~{args.agents / args.groups:.0f} states; ticks started > half a period late:"
            f" {late}/{ticks}"
        )
    groups_text = " ".join(f"{c:.0f}" for c in group_cpu)
    total = router_cpu + sum(group_cpu)
    print(
        f"  cpu            router {router_cpu:.0f} %, agent processes [{groups_text}] %"
        f" of one core; total {total:.0f} %; whole host {host_busy_pct:.0f} % of {cores * 100} %"
    )
    verdict = limit(router_cpu, group_cpu, host_busy_pct, total, cores, delivered_pct, receipt)
    print(f"  limit          {verdict}")


def limit(
    router_cpu: float,
    group_cpu: list[float],
    host_busy_pct: float,
    ours_pct: float,
    cores: int,
    delivered_pct: float,
    receipt: list[int],
) -> str:
    busiest = max(group_cpu)
    if host_busy_pct > 90.0 * cores and ours_pct < 0.5 * host_busy_pct:
        return (
            f"the host is saturated by other processes ({host_busy_pct - ours_pct:.0f} % of"
            f" {cores * 100} % is not this benchmark): the figures are pessimistic; rerun on a"
            " quiet host"
        )
    if host_busy_pct > 90.0 * cores:
        return (
            "the host's cores are saturated (other processes included): every agent process"
            " receives every state, so the work grows with agents x processes, and a starved"
            " process falls behind; fewer, larger processes or more cores"
        )
    if busiest > 85.0:
        return (
            "an agent process is CPU-bound: its one Python thread encodes its agents' states and"
            " takes every other state through a callback (GIL); use more processes"
        )
    if router_cpu > 85.0:
        return "the router is CPU-bound: run zenohd, or split the fleet over routers"
    if delivered_pct < 99.0:
        return "states are dropped (congestion control DROP) although no process is CPU-bound"
    p99_ms = float(np.percentile(receipt, 99)) / 1e6 if receipt else 0.0
    return (
        f"not CPU-bound at this size (busiest process {busiest:.0f} % of a core, router"
        f" {router_cpu:.0f} %); the p99 age at receipt ({p99_ms:.1f} ms) is thread scheduling"
        f" and GIL hand-offs on {cores} cores, not queueing"
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, default=100, help="simulated agents (default 100)")
    parser.add_argument("--groups", type=int, default=4, help="agent processes (default 4)")
    parser.add_argument("--rate-hz", type=int, default=10, help="state rate per agent")
    parser.add_argument("--duration-s", type=float, default=10.0, help="measured seconds")
    parser.add_argument("--warmup-s", type=float, default=2.0, help="unmeasured seconds first")
    parser.add_argument("--startup-s", type=float, default=3.0, help="time to start processes")
    parser.add_argument("--role", choices=("orchestrator", "group"), default="orchestrator")
    parser.add_argument("--connect", help=argparse.SUPPRESS)
    parser.add_argument("--first-id", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("--count", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--start-ns", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--phase-ns", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == "group":
        print(json.dumps(asyncio.run(run_group(args))), flush=True)
        return 0
    if not 1 <= args.groups <= args.agents:
        parser.error("need 1 <= --groups <= --agents")
    return orchestrate(args)


if __name__ == "__main__":
    raise SystemExit(main())
