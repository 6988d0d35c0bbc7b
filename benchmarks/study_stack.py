"""The real stack over many trials: separation and route deviation as distributions, not one run.

Each trial is ``swarm-ca demo``'s (``sim.demo.Demo``): a Zenoh router, simulated ArduCopters
speaking MAVLink and one agent per aircraft (or the ground station), as separate processes on
loopback, every agent on its own clock. Who turns first, and so the geometry the others decide
on, differs from trial to trial; this prints what that spread is. Short legs (600 m) put the
encounters about 20 s into a 32 s trial, as in ``tests/agent/test_stack_integration.py``.

    python benchmarks/study_stack.py                          # 8 trials, decentralised, ideal
    python benchmarks/study_stack.py --runs 4 --preset realistic
    python benchmarks/study_stack.py --mode centralised --groups head-on,three-ship,intruder
    python benchmarks/study_stack.py --agent-config no_hand.toml  # [avoidance] hand_rel_tol = false

Prints a per-pair and a per-aircraft table; nothing here asserts anything. A trial takes about
40 s of wall time.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import io
import os
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from sim.demo import MODES, Demo, _deviation_m, _kept_always, _pair_metrics


def trial(
    out: Path, args: argparse.Namespace
) -> tuple[dict[str, tuple[float, float, bool]], dict[int, float]]:
    """One trial: per pair (min lateral, min slant, kept), per aircraft its max route deviation."""
    demo = Demo(
        out,
        duration_s=args.duration_s,
        preset=args.preset,
        groups=tuple(args.groups.split(",")),
        leg_m=args.leg_m,
        mode=args.mode,
        agent_args=["--config", str(args.agent_config)] if args.agent_config else (),
    )
    with contextlib.redirect_stdout(io.StringIO()):  # the trial's progress lines
        try:
            demo.start()
            asyncio.run(demo.watch())
        finally:
            demo.stop()
    pairs = {
        f"{a}–{b}": (rh, r, _kept_always(demo.rec, a, b))
        for (a, b), (rh, r, _, _) in _pair_metrics(demo.rec).items()
    }
    deviation = {leg.vehicle_id: _deviation_m(demo.rec, leg) for leg in demo.legs}
    return pairs, deviation


def _spread(values: list[float]) -> str:
    return f"{min(values):.1f} / {statistics.median(values):.1f} / {max(values):.1f}"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--mode", choices=MODES, default="decentralised")
    ap.add_argument("--preset", choices=("ideal", "realistic"), default="ideal")
    ap.add_argument("--groups", default="head-on,three-ship")
    ap.add_argument("--leg-m", type=float, default=600.0)
    ap.add_argument("--duration-s", type=float, default=32.0)
    ap.add_argument(
        "--agent-config",
        type=Path,
        help="agent configuration (TOML) for every agent, e.g. an [avoidance] table to compare",
    )
    a = ap.parse_args(argv)
    if a.runs < 1:
        ap.error("--runs: at least 1")
    load = os.getloadavg()[0]
    print(
        f"# Real-stack trials: {a.runs} x {a.mode}, preset {a.preset}, groups {a.groups}, "
        f"legs {a.leg_m:.0f} m, {a.duration_s:.0f} s each, agent configuration "
        f"{a.agent_config or 'default'}; {os.cpu_count()} cores, "
        f"load average {load:.2f}"
    )
    per_pair: dict[str, list[tuple[float, float, bool]]] = defaultdict(list)
    per_aircraft: dict[int, list[float]] = defaultdict(list)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.runs):
            pairs, deviation = trial(Path(tmp) / f"trial-{k}", a)
            for name, m in pairs.items():
                per_pair[name].append(m)
            for vid, dev in deviation.items():
                per_aircraft[vid].append(dev)
            closest = min(pairs.items(), key=lambda kv: kv[1][1])
            print(
                f"trial {k + 1}: closest pair {closest[0]} {closest[1][1]:.1f} m slant, "
                f"kept {'every pair' if all(m[2] for m in pairs.values()) else 'NOT every pair'}, "
                f"largest route deviation {max(deviation.values()):.0f} m",
                flush=True,
            )
    print(f"\n{a.runs} trials in {time.monotonic() - t0:.0f} s\n")
    print(
        "| pair | trials within 400 m | min lateral [m] (min / median / max) | "
        "min slant [m] (min / median / max) | separation kept |"
    )
    print("|---|---:|---|---|---:|")
    for name in sorted(per_pair):
        ms = per_pair[name]
        kept = sum(m[2] for m in ms)
        print(
            f"| {name} | {len(ms)} | {_spread([m[0] for m in ms])} | "
            f"{_spread([m[1] for m in ms])} | {kept} of {len(ms)} |"
        )
    print("\n| aircraft | max deviation from route [m] (min / median / max) | trials over 50 m |")
    print("|---|---|---:|")
    for vid in sorted(per_aircraft):
        devs = per_aircraft[vid]
        print(f"| {vid} | {_spread(devs)} | {sum(d > 50.0 for d in devs)} of {len(devs)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
