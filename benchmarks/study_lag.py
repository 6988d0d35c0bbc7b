"""Separation through a multirotor's lags, gusts and noisy telemetry: the agents over many trials.

The agents' own logic (``AgentCore``) flying ``sim.vehicle.plant`` multirotors in virtual time,
about 1 s of wall time per 32 s trial, so that loss rates under a realistic plant can be counted
rather than guessed from a few real-time runs (``study_stack.py``). Each configuration flies the
same seeds. Prints figures; nothing here asserts anything.

    python benchmarks/study_lag.py                            # 100 seeds, realistic, three-ship
    python benchmarks/study_lag.py --seeds 40 --preset ideal --groups head-on,three-ship
    python benchmarks/study_lag.py --configs "default,clear_margin=0.5"
    python benchmarks/study_lag.py --preset gusts      # lags, gusts, noise: one at a time

Presets: ``ideal`` and ``realistic`` (``sim.vehicle.plant``), and the realistic one taken apart:
``lags`` (its dead time, lags and limits alone), ``gusts`` (the ideal plant in its wind),
``noise`` (the ideal plant behind its telemetry noise and link).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from sim.lagged import Trial, TrialResult, demo_legs, fly
from sim.vehicle.plant import Preset, ideal, realistic
from swarm_ca.core import AvoidanceParams


def _presets() -> dict[str, Preset]:
    """The plant presets, and the realistic one taken apart (which realism does what)."""
    real, perfect = realistic(), ideal()
    return {
        "ideal": perfect,
        "realistic": real,
        "lags": real.calm(),  # dead time, lags and limits; no wind, no noise, perfect link
        "gusts": replace(perfect, name="ideal+wind", wind=real.wind),
        "noise": replace(perfect, name="ideal+link", link=real.link),
    }


PRESETS = _presets()


def parse_config(text: str) -> AvoidanceParams:
    """``default`` or ``name=value;name=value`` over the default ``AvoidanceParams``.

    Values are numbers, ``true`` or ``false`` (``false`` or ``none`` also turns off an optional
    radius or margin), read by :meth:`AvoidanceParams.from_mapping` as a deployment's
    ``[avoidance]`` table is.
    """
    if text == "default":
        return AvoidanceParams()
    changes: dict[str, object] = {}
    for part in text.split(";"):
        name, _, raw = (s.strip() for s in part.partition("="))
        if raw in ("false", "none", "None"):
            changes[name] = False
        elif raw == "true":
            changes[name] = True
        else:
            try:
                changes[name] = float(raw)
            except ValueError:
                raise SystemExit(f"--configs: {name}={raw!r}: a number, true or false") from None
    try:
        return AvoidanceParams.from_mapping(changes)
    except (ValueError, TypeError) as exc:
        raise SystemExit(f"--configs: {text!r}: {exc}") from None


def _run(args: tuple[str, str, str, int, float]) -> tuple[str, TrialResult]:
    label, groups, preset, seed, duration = args
    trial = Trial(
        demo_legs(groups.split(",")),
        PRESETS[preset],
        params=parse_config(label),
        seed=seed,
        duration_s=duration,
    )
    return label, fly(trial)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--preset", choices=sorted(PRESETS), default="realistic")
    ap.add_argument("--groups", default="three-ship")
    ap.add_argument("--duration-s", type=float, default=32.0)
    ap.add_argument(
        "--configs",
        default="default",
        help="comma-separated: default, or name=value;... over AvoidanceParams()",
    )
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args(argv)
    labels = [c.strip() for c in a.configs.split(",") if c.strip()]
    for label in labels:
        parse_config(label)
    print(
        f"# Lagged plant: {a.seeds} seeds x {len(labels)} configurations, preset {a.preset}, "
        f"groups {a.groups}, {a.duration_s:.0f} s; {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.2f}\n"
    )
    jobs = [
        (label, a.groups, a.preset, s, a.duration_s) for label in labels for s in range(a.seeds)
    ]
    t0 = time.monotonic()
    results: dict[str, list[TrialResult]] = {label: [] for label in labels}
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        for label, res in pool.map(_run, jobs, chunksize=4):
            results[label].append(res)
    print(f"{len(jobs)} trials in {time.monotonic() - t0:.0f} s\n")
    print(
        "| configuration | trials with a loss | pairs lost | min lateral [m] p5 / median | "
        "min slant [m] min / p5 | pairs under 30 m laterally | route deviation [m] median / "
        "p95 / max | avoiding [s] median |"
    )
    print("|---|---:|---:|---|---|---:|---|---:|")
    for label in labels:
        rs = results[label]
        pairs = [p for r in rs for p in r.pairs.values()]
        lat = np.array([p.min_lateral_m for p in pairs])
        slant = np.array([p.min_slant_m for p in pairs])
        dev = np.array([d for r in rs for d in r.deviation_m.values()])
        avoid = [v for r in rs for v in r.avoiding_s.values()]
        lost_trials = sum(not all(p.kept for p in r.pairs.values()) for r in rs)
        lost_pairs = sum(not p.kept for p in pairs)
        print(
            f"| {label} | {lost_trials} of {len(rs)} | {lost_pairs} of {len(pairs)} | "
            f"{np.percentile(lat, 5):.1f} / {np.median(lat):.1f} | "
            f"{slant.min():.1f} / {np.percentile(slant, 5):.1f} | "
            f"{int((lat < 30.0).sum())} | "
            f"{np.median(dev):.1f} / {np.percentile(dev, 95):.1f} / {dev.max():.1f} | "
            f"{statistics.median(avoid):.1f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
