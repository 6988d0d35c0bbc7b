"""The production layer against noisy, late tracks: before and after its safeguards (m, s).

Prints figures; nothing here asserts anything.

1. The closed loop of ``sim.closed_loop`` (the tests' too): own-ship 1 and a non-cooperative
   intruder head-on at 14 m/s, a ground radar (``sim.sensor``) whose reports go through the world
   layer (``build_snapshot``, rule 3's widening by k sigma) into ``fleet_step`` at 10 Hz; the
   own-ship flies the velocity setpoint through a first-order lag equal to its lead. Perfect
   tracks (``IDEAL``), latency only (``REALISTIC`` without noise, misses or clutter) and the
   realistic sensor, over many seeds.
2. The thesis's five cooperative scenarios, production layer (``swarm-ca scenarios``).
3. The Monte-Carlo batch of ``benchmarks/bench_sim.py`` (random two-ship encounters).

Configurations: ``before`` is the production layer without the safeguards (escape rule, latch
hold, path speed rule: ``swarm_ca.core.fleet`` rules 8-10) and without the clear margin (rule
11); ``after`` is today's defaults; the others switch one of them on or off, or change the track
policy's k.

    python benchmarks/study_noisy_tracks.py                    # everything, 40 seeds, 10 000 MC
    python benchmarks/study_noisy_tracks.py --seeds 100 --encounters 2000 --no-scenarios
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from sim.batch import fly_batch, random_two_ship
from sim.closed_loop import LATE_ONLY, HeadOn, fly_head_on
from sim.ideal import simulate
from sim.metrics import summarize
from sim.scenarios import THESIS_SCENARIOS, thesis_scenario
from sim.sensor import IDEAL, REALISTIC
from swarm_ca.core import AvoidanceParams

SENSORS = {"perfect": IDEAL, "latency only": LATE_ONLY, "realistic": REALISTIC}

AFTER = AvoidanceParams()
BEFORE = replace(
    AFTER, escape_rule=False, latch_hold_margin=None, path_speed_rule=False, clear_margin=None
)
CONFIGS: dict[str, tuple[AvoidanceParams, float]] = {
    "before": (BEFORE, 2.0),
    "before + escape": (replace(BEFORE, escape_rule=True), 2.0),
    "before + hold": (replace(BEFORE, latch_hold_margin=AFTER.latch_hold_margin or 0.5), 2.0),
    "before + path speed": (replace(BEFORE, path_speed_rule=True), 2.0),
    "after - escape": (replace(AFTER, escape_rule=False), 2.0),
    "after - hold": (replace(AFTER, latch_hold_margin=None), 2.0),
    "after - path speed": (replace(AFTER, path_speed_rule=False), 2.0),
    "after - margin": (replace(AFTER, clear_margin=None), 2.0),
    "after": (AFTER, 2.0),
    "after k2.45": (AFTER, 2.45),
    "before k2.45": (BEFORE, 2.45),
}


def closed_loop_table(seeds: int, configs: list[str]) -> None:
    print(
        f"\n## Closed-loop head-on against a non-cooperative intruder, {seeds} seeds\n\n"
        "| tracks | configuration | lost | min horiz. [m] median / min | min slant [m] min "
        "| in conflict [s] median | cross-track [m] median / max | height change [m] median / max "
        "| min speed [m/s] median / min |"
    )
    print("|---|---|---:|---|---:|---:|---|---|---|")
    for sensor_name, sensor in SENSORS.items():
        n = 1 if sensor_name == "perfect" else seeds
        for name in configs:
            params, k_sigma = CONFIGS[name]
            runs = [fly_head_on(s, sensor, k_sigma=k_sigma, params=params) for s in range(n)]

            def col(f: Callable[[HeadOn], float], runs: list[HeadOn] = runs) -> np.ndarray:
                return np.array([f(r) for r in runs])

            h, slant = col(lambda r: r.min_horizontal_m), col(lambda r: r.min_slant_m)
            xt, vz = col(lambda r: r.cross_track_m), col(lambda r: r.height_change_m)
            sp = col(lambda r: r.min_speed_mps)
            print(
                f"| {sensor_name} | {name} | {sum(r.separation_lost for r in runs)}/{n} "
                f"| {np.median(h):.1f} / {h.min():.1f} | {slant.min():.1f} "
                f"| {np.median(col(lambda r: r.in_conflict_s)):.1f} "
                f"| {np.median(xt):.1f} / {xt.max():.1f} | {np.median(vz):.1f} / {vz.max():.1f} "
                f"| {np.median(sp):.1f} / {sp.min():.1f} |"
            )


# -------------------------------------------------------------------------------- scenarios
def scenario_table(configs: list[str]) -> None:
    print(
        "\n## Thesis scenarios, production layer (cooperative, ideal kinematics)\n\n"
        "| scenario | configuration | CPA [s] | cmds [s] | min horiz. [m] | min slant [m] "
        "| dz at CPA [m] | turn sign | climb sign | separation kept |"
    )
    print("|---|---|---:|---|---:|---:|---:|---|---|---|")
    for name in THESIS_SCENARIOS:
        for config in configs:
            params, _ = CONFIGS[config]
            s = summarize(simulate(thesis_scenario(name, layer="production", params=params)))
            cmds = "–" if s.cmd_first_s is None else f"{s.cmd_first_s:.1f}–{s.cmd_last_s:.1f}"
            print(
                f"| {name} | {config} | {s.t_cpa_s:.1f} | {cmds} | {s.min_horizontal_m:.1f} "
                f"| {s.min_slant_m:.1f} | {s.dz_at_cpa_m:.1f} | {' '.join(s.turn_sign)} "
                f"| {' '.join(s.climb_sign)} | {'yes' if s.separation_kept else 'NO'} |"
            )


# ------------------------------------------------------------------------------ Monte-Carlo
def monte_carlo_table(encounters: int, configs: list[str], chunk: int = 5_000) -> None:
    print(
        f"\n## Monte-Carlo: {encounters} random two-ship encounters of 60 s (bench_sim.py)\n\n"
        "| configuration | lost (R x VO) | near collisions (15 m x 5 m) | min horiz. [m] median "
        "| encounters with avoidance | wall [s] |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    runs: list[tuple[str, AvoidanceParams | None]] = [("no avoidance", None)]
    runs += [(c, CONFIGS[c][0]) for c in configs]
    for name, params in runs:
        lost = nmac = avoided = 0
        min_h: list[np.ndarray] = []
        t0 = time.perf_counter()
        for start in range(0, encounters, chunk):
            m = min(chunk, encounters - start)
            enc = random_two_ship(m, seed=1000 + start)
            r = fly_batch(
                enc,
                duration_s=60.0,
                params=AFTER if params is None else params,
                avoidance=params is not None,
            )
            lost += int(r.separation_lost.sum())
            nmac += int(r.near_collision.sum())
            avoided += int((r.avoid_steps > 0).sum())
            min_h.append(r.min_horizontal_m)
        wall = time.perf_counter() - t0
        print(
            f"| {name} | {lost}/{encounters} | {nmac}/{encounters} "
            f"| {np.median(np.concatenate(min_h)):.1f} | {avoided} | {wall:.0f} |"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, default=40, help="closed-loop seeds (0..N-1)")
    ap.add_argument("--encounters", type=int, default=10_000, help="Monte-Carlo encounters")
    ap.add_argument(
        "--configs", default="before,after", help=f"comma-separated: {', '.join(CONFIGS)}"
    )
    ap.add_argument("--no-closed-loop", action="store_true")
    ap.add_argument("--no-scenarios", action="store_true")
    ap.add_argument("--no-monte-carlo", action="store_true")
    a = ap.parse_args()
    configs = [c.strip() for c in a.configs.split(",") if c.strip()]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        ap.error(f"unknown configuration(s) {unknown}; known: {list(CONFIGS)}")
    print(
        "# Production layer against noisy, late tracks\n\n"
        f"after = AvoidanceParams(): escape_rule={AFTER.escape_rule}, "
        f"escape_fpa_rad={AFTER.escape_fpa_rad}, latch_hold_margin={AFTER.latch_hold_margin}, "
        f"path_speed_rule={AFTER.path_speed_rule}, clear_margin={AFTER.clear_margin}; "
        "before = the same without them"
    )
    if not a.no_closed_loop:
        closed_loop_table(a.seeds, configs)
    if not a.no_scenarios:
        scenario_table([c for c in configs if "k2.45" not in c])
    if not a.no_monte_carlo and a.encounters > 0:
        monte_carlo_table(a.encounters, [c for c in configs if "k2.45" not in c])
    return 0


if __name__ == "__main__":
    sys.exit(main())
