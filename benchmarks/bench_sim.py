"""Speed of the ideal simulation: simulated seconds per wall second, and a Monte-Carlo batch.

Prints its figures; nothing here asserts a time.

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

from sim.batch import fly_batch, random_two_ship
from sim.ideal import simulate
from sim.scenarios import thesis_scenario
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
    walls = []
    lost = lost0 = nmac = nmac0 = 0
    for start in range(0, n, a.chunk):
        m = min(a.chunk, n - start)
        enc = random_two_ship(m, seed=1000 + start)
        t0 = time.perf_counter()
        r = fly_batch(enc, duration_s=a.duration_s, params=params)
        walls.append(time.perf_counter() - t0)
        r0 = fly_batch(enc, duration_s=a.duration_s, params=params, avoidance=False)
        lost += int(r.separation_lost.sum())
        lost0 += int(r0.separation_lost.sum())
        nmac += int(r.near_collision.sum())
        nmac0 += int(r0.near_collision.sum())
    wall = sum(walls)
    print(
        f"- wall time with avoidance: {wall:.1f} s ({n * a.duration_s / wall:.0f} simulated "
        f"encounter-seconds per wall second; target: {n} encounters in <= 300 s)"
    )
    print(
        f"- loss of separation (R x VO): {lost}/{n} with avoidance, {lost0}/{n} without "
        f"(ratio {lost / max(lost0, 1):.4f})"
    )
    print(
        f"- near collisions (15 m x 5 m): {nmac}/{n} with, {nmac0}/{n} without "
        f"(risk ratio {nmac / max(nmac0, 1):.4f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
