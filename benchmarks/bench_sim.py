"""Speed of the ideal simulation: simulated seconds per wall second, and a Monte-Carlo batch.

Prints its figures; nothing here asserts a time. The batch is flown three times on the same
seeds: without avoidance, with it (aircraft keep the velocity the avoidance left them), and with
it and the mission's return to the route after the encounter hold rule (``sim.batch``), which
also gives the route measures. Ratios carry 95 % bootstrap intervals, rates Wilson intervals
(``sim.stats``); "induced" counts the encounters with the event only when avoiding.

    python benchmarks/bench_sim.py                     # two-ship, three-ship, 10 000 encounters
    python benchmarks/bench_sim.py --encounters 1000   # a smaller batch
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

from sim.batch import BatchResult, fly_batch, random_two_ship
from sim.ideal import simulate
from sim.scenarios import thesis_scenario
from sim.stats import PairedCounts, risk_ratio, wilson
from swarm_ca.core import AvoidanceParams


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--encounters", type=int, default=10_000)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--chunk", type=int, default=5_000, help="encounters flown per batch call")
    a = ap.parse_args()
    print(
        f"# swarm_ca simulation benchmarks — {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    print("\n| run | layer | simulated [s] | wall [s] | simulated s per wall s |")
    print("|---|---|---:|---:|---:|")
    for name in ("headon", "threeship"):
        for layer in ("thesis", "corrected", "production"):
            sc = thesis_scenario(name, layer=layer, duration_s=60.0)
            t0 = time.perf_counter()
            res = simulate(sc)
            wall = time.perf_counter() - t0
            sim_s = res.t_s[res.steps_flown - 1]
            print(f"| {name} | {layer} | {sim_s:.1f} | {wall:.2f} | {sim_s / wall:.0f} |")

    params = AvoidanceParams()
    n = a.encounters
    print(
        f"\n## Monte-Carlo batch: {n} random two-ship encounters of {a.duration_s:.0f} s, "
        "production layer, flown with and without avoidance (same seeds)"
    )
    runs: dict[str, list[BatchResult]] = {"without": [], "with": [], "route return": []}
    walls = []
    for start in range(0, n, a.chunk):
        m = min(a.chunk, n - start)
        enc = random_two_ship(m, seed=1000 + start)
        t0 = time.perf_counter()
        runs["with"].append(fly_batch(enc, duration_s=a.duration_s, params=params))
        walls.append(time.perf_counter() - t0)
        runs["without"].append(
            fly_batch(enc, duration_s=a.duration_s, params=params, avoidance=False)
        )
        runs["route return"].append(
            fly_batch(enc, duration_s=a.duration_s, params=params, route_return=True)
        )
    wall = sum(walls)
    print(
        f"- wall time with avoidance: {wall:.1f} s ({n * a.duration_s / wall:.0f} simulated "
        f"encounter-seconds per wall second; target: {n} encounters in <= 300 s)"
    )

    def cat(name: str, field: str) -> np.ndarray:
        return np.concatenate([getattr(r, field) for r in runs[name]])

    print(
        "\n| run | losses of separation (R x VO) | LoS ratio [95 % CI] | induced LoS "
        "| near collisions (15 m x 5 m) | risk ratio [95 % CI] | induced NMAC |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    los0, nmac0 = cat("without", "separation_lost"), cat("without", "near_collision")
    print(f"| without avoidance | {los0.sum()}/{n} | – | – | {nmac0.sum()}/{n} | – | – |")
    for name in ("with", "route return"):
        los = PairedCounts.of(cat(name, "separation_lost"), los0)
        nmac = PairedCounts.of(cat(name, "near_collision"), nmac0)
        print(
            f"| with avoidance{', then back to the route' if name != 'with' else ''} "
            f"| {los.with_avoidance}/{n} | {risk_ratio(los)} | {los.induced} "
            f"({_rate(los.induced, n)}) | {nmac.with_avoidance}/{n} | {risk_ratio(nmac)} "
            f"| {nmac.induced} ({_rate(nmac.induced, n)}) |"
        )
    avoided = cat("route return", "avoid_steps") > 0
    dev = cat("route return", "max_deviation_m")[avoided]
    lost = cat("route return", "coverage_lost")
    print(
        f"\nRoute measures with the return ({avoided.sum()} encounters with avoidance commands; "
        "sim.batch: planned route = the starting line and speed, sensor half-swath 50 m):"
    )
    print(
        f"- largest deviation from the route per encounter: median {np.median(dev):.1f} m, "
        f"p95 {np.percentile(dev, 95):.1f} m, max {dev.max():.1f} m"
    )
    print(
        f"- route coverage lost: {100 * lost.mean():.2f} % of the planned coverage over every "
        f"encounter ({100 * lost[avoided].mean():.2f} % over those with avoidance; p95 "
        f"{100 * np.percentile(lost[avoided], 95):.1f} %)"
    )
    return 0


def _rate(k: int, n: int) -> str:
    """K of n as a percentage with its 95 % Wilson interval."""
    e = wilson(k, n)
    return f"{100 * e.value:.2f} % [{100 * e.low:.2f}, {100 * e.high:.2f}]"


if __name__ == "__main__":
    sys.exit(main())
