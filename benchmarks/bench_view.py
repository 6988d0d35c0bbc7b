"""Operator-view benchmark: the cost of one ``OperatorView.log_frame`` at 10 Hz for N aircraft.

N aircraft fly straight lines through a shared area (about five neighbours within 400 m each,
so some are in conflict); every frame is what the ground station would log: one ``fleet_step``,
the active cone bounds of the aircraft in conflict, conflicts, commands for everyone and modes
(plotted for the aircraft in conflict or avoidance, ``command_scope="active"``, the default, or
for all, ``"all"``).
Only ``log_frame`` is timed (the decision and the cone evaluation are reported apart). The
recording goes to a temporary ``.rrd`` file; ``--web`` also serves it (gRPC server + web
viewer on 127.0.0.1), with no browser attached.

Figures: mean, median, 95th percentile and maximum of ``log_frame``; the frames that sample
trails or send a command batch cost more than the others, so the mean is the load on the tick.

    python benchmarks/bench_view.py                       # N = 100, 1000; both scopes; 10 s
    python benchmarks/bench_view.py --aircraft 1000 --command-scope active --decimate 2 --web
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from swarm_ca.core import AvoidanceParams, FleetMemory, Snapshot, Traffic, fleet_step
from swarm_ca.core.display import active_cone_bounds
from swarm_ca.gcs.view import CommandScope, OperatorView, ViewOptions, commands_of, conflicts_of

RATE_HZ = 10.0
T0_NS = 1_700_000_000_000_000_000
PARAMS = AvoidanceParams()


def fleet(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Start positions (n, 3) and ENU velocities (n, 3): about 5 neighbours within 400 m."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(n * math.pi * 400.0**2 / 5.0)
    pos = np.column_stack((rng.uniform(0, side, (n, 2)), 50.0 + rng.uniform(-10, 10, n)))
    course = rng.uniform(-math.pi, math.pi, n)
    speed = rng.uniform(12.0, 22.0, n)
    vel = np.column_stack((speed * np.cos(course), speed * np.sin(course), np.zeros(n)))
    return pos, vel


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def run(
    n: int, *, seconds: float, decimate: int, scope: CommandScope, web: bool, out: Path
) -> None:
    pos, vel = fleet(n, seed=n)
    ids = np.arange(1, n + 1)
    modes = {int(v): "AUTO" for v in ids}
    frames = int(seconds * RATE_HZ)
    dt_s = 1.0 / RATE_HZ
    view = OperatorView.open(
        web_port=0 if web else None,
        save_path=out / f"bench_{n}.rrd",
        options=ViewOptions(decimate=decimate, command_scope=scope),
    )
    memory = FleetMemory.empty()
    log_ms: list[float] = []
    decide_ms: list[float] = []
    cones_ms: list[float] = []
    conflicted = 0
    try:
        for k in range(frames):
            now_ns = T0_NS + int(k * dt_s * 1e9)
            speed = np.linalg.norm(vel[:, :2], axis=1)
            course = np.arctan2(vel[:, 1], vel[:, 0])
            snap = Snapshot.of(Traffic.create(ids, pos, speed, course))
            previous = memory
            t0 = time.perf_counter()
            memory, decision = fleet_step(memory, snap, PARAMS)
            t1 = time.perf_counter()
            in_conflict = [int(v) for v in decision.ids[decision.in_conflict]]
            cones = active_cone_bounds(
                snap,
                in_conflict,
                flags={v: previous.get(v).flags for v in in_conflict},
                params=PARAMS,
            )
            t2 = time.perf_counter()
            conflicts = conflicts_of(decision)
            commands = commands_of(decision)
            avoiding = decision.in_conflict
            t3 = time.perf_counter()
            view.log_frame(
                now_ns,
                snapshot=snap,
                in_avoidance=avoiding,
                conflicts=conflicts,
                cone_bounds=cones,
                commands=commands,
                modes=modes,
            )
            t4 = time.perf_counter()
            decide_ms.append(1e3 * (t1 - t0))
            cones_ms.append(1e3 * (t2 - t1))
            log_ms.append(1e3 * (t4 - t3))
            conflicted += len(in_conflict)
            # Fly the commanded turns.
            new_course = course + decision.course_rate_radps * dt_s
            vel = np.column_stack(
                (speed * np.cos(new_course), speed * np.sin(new_course), np.zeros(n))
            )
            pos = pos + vel * dt_s
        t5 = time.perf_counter()
    finally:
        view.close()
    close_ms = 1e3 * (time.perf_counter() - t5)
    size_mb = (out / f"bench_{n}.rrd").stat().st_size / 1e6
    print(
        f"N={n:5d} frames={frames} decimate={decimate} commands={scope} "
        f"web={'yes' if web else 'no'} "
        f"in conflict per frame={conflicted / frames:.1f}"
    )
    print(
        f"  log_frame ms: mean {statistics.fmean(log_ms):7.2f}  median "
        f"{statistics.median(log_ms):7.2f}  p95 {percentile(log_ms, 0.95):7.2f}  "
        f"max {max(log_ms):7.2f}   ({100 * statistics.fmean(log_ms) / (1e3 / RATE_HZ):.1f} % "
        f"of a {1e3 / RATE_HZ:.0f} ms tick)"
    )
    print(
        f"  for reference: fleet_step mean {statistics.fmean(decide_ms):.2f} ms, "
        f"active_cone_bounds mean {statistics.fmean(cones_ms):.2f} ms, close {close_ms:.0f} ms, "
        f"file {size_mb:.1f} MB ({size_mb / seconds:.2f} MB/s)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--aircraft", type=int, action="append", help="N (repeatable; 100 and 1000)")
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--decimate", type=int, default=1, help="log every k-th frame")
    ap.add_argument(
        "--command-scope",
        choices=("all", "active"),
        action="append",
        help="commands plotted (repeatable; both by default)",
    )
    ap.add_argument("--web", action="store_true", help="also serve the web viewer on loopback")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.aircraft or [100, 1000]:
            for scope in a.command_scope or ["active", "all"]:
                run(
                    n,
                    seconds=a.seconds,
                    decimate=a.decimate,
                    scope=scope,
                    web=a.web,
                    out=Path(tmp),
                )


if __name__ == "__main__":
    main()
