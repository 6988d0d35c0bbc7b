"""Benchmarks of the core: own-ship decision, centralised step, thesis-exact Python vs Octave.

Prints its figures; nothing here asserts a time. Every comparison is measured in the same run
(the machine is shared and noisy): the centralised step against the same step without the
spatial index, the thesis-exact adapters against the Octave transcription on the same calls.

    python benchmarks/bench_core.py                 # everything (Octave part if octave-cli exists)
    python benchmarks/bench_core.py --quick         # fewer sizes and repeats
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable

import numpy as np
from octave_oracle import ORACLE_DIR, octave_for, run_script
from traffic import traffic

from swarm_ca.core import (
    AircraftMemory,
    AvoidanceParams,
    FleetMemory,
    Snapshot,
    Traffic,
    decide_own,
    evaluate,
    fleet_step,
)
from swarm_ca.core.thesis import MultUasAA, cc_pn_aa


def timed(fn: Callable[[], object], *, repeat: int, warmup: int = 2) -> float:
    """Median wall time of ``fn`` in seconds."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return float(np.median(samples))


def around_ownship(
    k: int, *, seed: int = 1, radius_m: float = 380.0, aimed: bool = True
) -> Snapshot:
    """An own-ship (id 1) at the origin with k intruders within ``radius_m``.

    Aimed near it (every intruder a threat, the worst case), or on random courses.
    """
    rng = np.random.default_rng(seed)
    r = rng.uniform(60, radius_m, k)
    b = rng.uniform(-math.pi, math.pi, k)
    pos = np.vstack(
        ([0.0, 0.0, 0.0], np.column_stack((r * np.cos(b), r * np.sin(b), rng.uniform(-15, 15, k))))
    )
    aim = np.arctan2(-pos[1:, 1], -pos[1:, 0]) + rng.normal(0, 0.15, k)
    if not aimed:
        aim = rng.uniform(-math.pi, math.pi, k)
    course = np.concatenate(([0.3], aim))
    return Snapshot.of(Traffic.create(np.arange(1, k + 2), pos, rng.uniform(10, 20, k + 1), course))


OWN = np.array([0])
FRESH = np.zeros((1, 6), dtype=np.int64)


def evaluate_call(snap: Snapshot, params: AvoidanceParams) -> Callable[[], object]:
    """``evaluate`` of the own-ship ``OWN`` in ``snap``, as a call for :func:`timed`."""
    return lambda: evaluate(snap, OWN, FRESH, params)


def decide_own_call(snap: Snapshot, params: AvoidanceParams) -> Callable[[], object]:
    """``decide_own`` of aircraft 1 in ``snap`` with a fresh memory, as a call for :func:`timed`."""
    return lambda: decide_own(AircraftMemory(), snap, 1, neighbours={}, params=params)


def fleet_step_call(snap: Snapshot, params: AvoidanceParams) -> Callable[[], object]:
    """``fleet_step`` of ``snap`` with a fresh memory, as a call for :func:`timed`."""
    return lambda: fleet_step(FleetMemory.empty(), snap, params)


def bench_ownship(quick: bool) -> None:
    print("\n## One own-ship decision against k intruders (production layer)")
    print(
        "| k | evaluate (own decision), intruders aimed at it [ms] | the same, random courses "
        "[ms] | decide_own, fresh, with cluster coordination [ms] |"
    )
    print("|---:|---:|---:|---:|")
    params = AvoidanceParams()
    for k in (1, 2, 4, 8, 16, 32, 64, 128, 200) if not quick else (1, 8, 32, 200):
        snap = around_ownship(k)
        loose = around_ownship(k, aimed=False)
        t_eval = timed(evaluate_call(snap, params), repeat=30 if quick else 100)
        t_loose = timed(evaluate_call(loose, params), repeat=30 if quick else 100)
        t_own = timed(decide_own_call(snap, params), repeat=20 if quick else 60)
        print(f"| {k} | {t_eval * 1e3:.3f} | {t_loose * 1e3:.3f} | {t_own * 1e3:.3f} |")


def bench_fleet(quick: bool) -> None:
    print("\n## Centralised step, ~5 neighbours within DMAX per aircraft (production layer)")
    print(
        "| N | pairs in prune radius | fleet_step [ms] | per aircraft [us] | "
        "same without the gate screen [ms] | baseline without spatial index [ms] |"
    )
    print("|---:|---:|---:|---:|---:|---:|")
    params = AvoidanceParams()
    unscreened = AvoidanceParams(gate_screen=False)
    brute = AvoidanceParams(prune_radius_m=None)
    for n in (10, 100, 500, 1000, 2000) if not quick else (10, 1000, 2000):
        snap = Snapshot.of(traffic(n))
        reps = 5 if n >= 1000 else 15
        t = timed(fleet_step_call(snap, params), repeat=reps)
        t_u = timed(fleet_step_call(snap, unscreened), repeat=reps)
        ev = evaluate(snap, np.arange(n), np.zeros((n, 6), np.int64), params)
        t_brute = "(not run: O(N^2))"
        if n <= 500:
            t_b = timed(fleet_step_call(snap, brute), repeat=3, warmup=1)
            t_brute = f"{t_b * 1e3:.1f}"
        print(
            f"| {n} | {ev.pair_seg.shape[0]} | {t * 1e3:.2f} | {t / n * 1e6:.1f} | "
            f"{t_u * 1e3:.2f} | {t_brute} |"
        )

    print("\n## Centralised step in a dense swarm, ~32 neighbours within DMAX per aircraft")
    print("| N | pairs in prune radius | fleet_step [ms] | per aircraft [us] | in conflict |")
    print("|---:|---:|---:|---:|---:|")
    for n in (100, 1000) if not quick else (1000,):
        snap = Snapshot.of(traffic(n, neighbours=32.0))
        t = timed(fleet_step_call(snap, params), repeat=5)
        ev = evaluate(snap, np.arange(n), np.zeros((n, 6), np.int64), params)
        _, fd = fleet_step(FleetMemory.empty(), snap, params)
        print(
            f"| {n} | {ev.pair_seg.shape[0]} | {t * 1e3:.2f} | {t / n * 1e6:.1f} | "
            f"{int(fd.in_conflict.sum())} |"
        )


_OCTAVE_SCRIPT = r"""
addpath('{oracle}');
d = jsondecode(fileread('{inputs}'));
out = struct();
for c = 1:numel(d.ccpn)
  a = d.ccpn(c);
  f = @() cc_pn_aa(a.x_O,a.y_O,a.z_O,a.V_O,a.vdot,a.psi0,a.gamma0,a.x_F(:),a.y_F(:),a.z_F(:),...
      a.V_F(:),a.vfdot(:),a.psiF(:),a.gammaF(:),a.psidF(:),a.gammadF(:),a.Rl,a.VO,0,0,0,0,0,...
      zeros(1,numel(a.x_F)));
  f(); f();
  t = zeros(1, {repeat});
  for k = 1:{repeat}, tic; f(); t(k) = toc; end
  out.(sprintf('ccpn%d', numel(a.x_F))) = median(t);
end
m = d.mult;
t = zeros(1, {repeat});
for k = 1:{repeat}
  clear mult_uas_aa
  tic;
  mult_uas_aa(30,10,400,0.1,m.V(:),m.x(:),m.y(:),m.z(:),m.alpha(:),m.gamma(:),...
      zeros(numel(m.V),1),zeros(numel(m.V),1),zeros(numel(m.V),1));
  t(k) = toc;
end
out.mult = median(t);
printf('%s\n', jsonencode(out));
"""


def _ccpn_case(k: int, seed: int) -> dict[str, float | list[float]]:
    rng = np.random.default_rng(seed)
    r = rng.uniform(60, 380, k)
    b = rng.uniform(-math.pi, math.pi, k)
    x, y = r * np.cos(b), r * np.sin(b)
    course = np.arctan2(-y, -x) + rng.normal(0, 0.15, k)
    return {
        "x_O": 0.0,
        "y_O": 0.0,
        "z_O": 0.0,
        "V_O": 14.0,
        "vdot": 0.0,
        "psi0": 0.3,
        "gamma0": 0.0,
        "x_F": x.tolist(),
        "y_F": y.tolist(),
        "z_F": rng.uniform(-15, 15, k).tolist(),
        "V_F": rng.uniform(10, 20, k).tolist(),
        "vfdot": [0.0] * k,
        "psiF": (math.pi / 2 - course).tolist(),
        "gammaF": [0.0] * k,
        "psidF": [0.0] * k,
        "gammadF": [0.0] * k,
        "Rl": 30.0,
        "VO": 10.0,
    }


def _mult_case(n: int, seed: int) -> dict[str, list[float]]:
    t = traffic(n, neighbours=6.0, seed=seed)
    return {
        "V": t.speed_mps.tolist(),
        "x": t.pos_enu_m[:, 0].tolist(),
        "y": t.pos_enu_m[:, 1].tolist(),
        "z": t.pos_enu_m[:, 2].tolist(),
        "alpha": t.course_rad.tolist(),
        "gamma": t.fpa_rad.tolist(),
    }


def bench_thesis_vs_octave(quick: bool) -> None:
    print("\n## Thesis-exact Python against the Octave transcription, same calls")
    cases = [_ccpn_case(8, 11), _ccpn_case(32, 12)]
    mult = _mult_case(10, 13)
    repeat = 20 if quick else 50

    def py_ccpn(c: dict[str, float | list[float]]) -> Callable[[], object]:
        scalar = {k: v for k, v in c.items() if isinstance(v, float)}
        arr = {k: np.asarray(v, dtype=float) for k, v in c.items() if isinstance(v, list)}
        n = len(arr["x_F"])
        args = (
            scalar["x_O"],
            scalar["y_O"],
            scalar["z_O"],
            scalar["V_O"],
            scalar["vdot"],
            scalar["psi0"],
            scalar["gamma0"],
            arr["x_F"],
            arr["y_F"],
            arr["z_F"],
            arr["V_F"],
            arr["vfdot"],
            arr["psiF"],
            arr["gammaF"],
            arr["psidF"],
            arr["gammadF"],
            scalar["Rl"],
            scalar["VO"],
        )
        return lambda: cc_pn_aa(*args, 0.0, 0.0, 0.0, 0.0, 0.0, np.zeros(n))

    zeros = np.zeros(10)
    m = {k: np.asarray(v) for k, v in mult.items()}
    py = {
        "ccpn8": timed(py_ccpn(cases[0]), repeat=repeat * 4),
        "ccpn32": timed(py_ccpn(cases[1]), repeat=repeat * 4),
        "mult": timed(
            lambda: MultUasAA()(
                30.0,
                10.0,
                400.0,
                0.1,
                m["V"],
                m["x"],
                m["y"],
                m["z"],
                m["alpha"],
                m["gamma"],
                zeros,
                zeros,
                zeros,
            ),
            repeat=repeat * 4,
        ),
    }
    octave = octave_for("cc_pn_aa.m")
    oct_t: dict[str, float] = {}
    if octave:
        proc = run_script(
            octave, _OCTAVE_SCRIPT, {"ccpn": cases, "mult": mult}, timeout_s=900, repeat=repeat
        )
        line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("{")), None)
        if line is None:
            print(f"(Octave run failed: {proc.stderr.strip()[:300]})")
        else:
            oct_t = json.loads(line)
    else:
        print(
            f"(octave-cli or the oracle at {ORACLE_DIR} not found: Octave column left empty;"
            " `apt-get install octave-cli`)"
        )
    print("| call | Python [ms] | Octave 7.3 [ms] | speed-up |")
    print("|---|---:|---:|---:|")
    for key, label in (
        ("ccpn8", "cc_pn_aa, 8 intruders"),
        ("ccpn32", "cc_pn_aa, 32 intruders"),
        ("mult", "mult_uas_aa, 10 UAS, cleared state"),
    ):
        o = oct_t.get(key)
        ratio = f"{o / py[key]:.0f}x" if o else "–"
        print(f"| {label} | {py[key] * 1e3:.3f} | {o * 1e3 if o else float('nan'):.2f} | {ratio} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=("ownship", "fleet", "octave"))
    a = ap.parse_args()
    load = os.getloadavg()
    print(
        f"# swarm_ca core benchmarks — {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"load average {load[0]:.2f}"
    )
    if a.only in (None, "ownship"):
        bench_ownship(a.quick)
    if a.only in (None, "fleet"):
        bench_fleet(a.quick)
    if a.only in (None, "octave"):
        bench_thesis_vs_octave(a.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
