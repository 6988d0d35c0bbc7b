"""What one collision cone costs at small sizes: numpy, plain Python floats, Octave (µs).

The evidence behind the two small-size speed targets of the core that are not met (README,
"Benchmarks"): a decision with 32 neighbours in 0.5 ms, and thesis ``cc_pn_aa`` with
8 intruders 50 times faster than Octave. It times one stage that every implementation needs,
the cone bounds of ``f_collisioncone4``, three ways on the same inputs (the shared vectors'
cones, or random ones):

- the project's numpy ``cone_bounds`` on 1, 16 and 64 rows at once (16 = 8 intruders in two
  planes, 64 = 32 neighbours);
- ``_scalar_cone`` below, a plain-float transcription of the thesis listing's branches (no K10),
  one call per cone. It exists only to measure what a per-intruder scalar path would cost; the
  project does not use it (the core is written once, on arrays);
- the oracle's ``f_collisioncone4.m`` in Octave, one call per cone.

Prints figures; nothing here asserts anything.

    python benchmarks/floor_small.py
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable

import numpy as np
from octave_oracle import ORACLE_DIR, octave_for, run_script

from swarm_ca.core.cones import collision_cone
from swarm_ca.core.thesis import ThesisCodeError, f_collisioncone4

KEYS = ("mu", "nu", "p", "mudot", "nudot", "pdot")

Piece = tuple[float, float, float, float]


def _scalar_cone(
    mu: float, nu: float, p: float, mudot: float, nudot: float, pdot: float
) -> list[Piece]:
    """The thesis's f_collisioncone4 on floats: its pieces (up, dn, up_dot, dn_dot)."""
    root = math.sqrt(p * p + 1.0)
    cm, sm = math.cos(mu), math.sin(mu)
    a_big, at_big = (p * cm + sm) / root, (p * cm - sm) / root
    zeta = math.asin(p / root)
    zt = math.pi - zeta
    cz, czt = math.cos(zeta), math.cos(zt)
    a_dot = pdot * (cz * cm - cz * cz * math.sin(zeta) * (p * cm + sm)) + mudot * cz * (cm - p * sm)
    z_dot = pdot * cz * cz
    at_dot = pdot * (-czt * cm - czt * czt * math.sin(zt) * (p * cm - sm)) + mudot * czt * (
        cm + p * sm
    )
    if cm / nu >= 1.0:
        return []
    a1, a2 = a_big / nu, at_big / nu

    def half(a: float, z: float, ad: float, zd: float) -> Piece:
        if a <= -1.0:
            return (2.0 * math.pi, 0.0, 0.0, 0.0)
        s = math.asin(a)
        side = math.pi if a >= 0.0 else -math.pi
        up, dn = side - s - z, s - z
        up_dot = math.tan(side - up - z) * nudot / nu - ad / (math.cos(side - up - z) * nu) - zd
        dn_dot = ad / (math.cos(dn + z) * nu) - math.tan(dn + z) * nudot / nu - zd
        return (up, dn, up_dot, dn_dot)

    if a1 > 1.0 or a2 > 1.0:
        return []
    n21, n22 = half(a1, zeta, a_dot, z_dot), half(a2, zt, at_dot, -z_dot)
    if -1.0 < a1 <= 1.0 and -1.0 < a2 <= 1.0:
        h = 0.5 * abs(math.asin(a1) + math.asin(a2))
        if nu >= 1.0 and round(zeta * 1e10) / 1e10 >= round(h * 1e10) / 1e10:
            return [(n22[0], n21[1], n22[2], n21[3])]
        if nu < 1.0 and 0.0 <= zeta <= h:
            return [(n22[0], n21[1], n22[2], n21[3]), (n21[0], n22[1], n21[2], n22[3])]
        return []
    if a1 <= -1.0 and a2 <= -1.0:
        return [(2.0 * math.pi, 0.0, 0.0, 0.0)]
    return [n22 if a1 <= -1.0 else n21]


def agreement(rows: list[dict[str, float]]) -> tuple[int, int]:
    """Cones on which the transcription gives the thesis adapter's pieces (1e-9 rel.), of all."""
    same = 0
    for r in rows:
        args = tuple(r[k] for k in KEYS)
        try:
            want = list(zip(*f_collisioncone4(*args), strict=True))
        except ThesisCodeError:
            continue
        got = _scalar_cone(*args)
        same += len(got) == len(want) and all(
            math.isclose(g, w, rel_tol=1e-9, abs_tol=1e-9)
            for gp, wp in zip(got, want, strict=True)
            for g, w in zip(gp, wp, strict=True)
        )
    return same, len(rows)


def best_of(fn: Callable[[], object], *, repeat: int = 7) -> float:
    """Fastest of ``repeat`` runs, seconds (after one warm-up)."""
    fn()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def inputs() -> list[dict[str, float]]:
    path = ORACLE_DIR / "vectors" / "f_collisioncone4.json"
    if path.exists():
        cases = json.loads(path.read_text())["cases"]
        rows = [c["inputs"] for c in cases]
        return [r for r in rows if all(isinstance(r[k], float) for k in KEYS)]
    rng = np.random.default_rng(1)
    return [
        {
            "mu": float(rng.uniform(-math.pi, math.pi)),
            "nu": float(math.exp(rng.uniform(-1.4, 1.4))),
            "p": float(math.exp(rng.uniform(math.log(0.003), math.log(3.2)))),
            "mudot": float(rng.normal(0, 0.05)),
            "nudot": float(rng.normal(0, 0.02)),
            "pdot": float(rng.normal(0, 0.01)),
        }
        for _ in range(1000)
    ]


_OCTAVE = r"""
addpath('{oracle}');
d = jsondecode(fileread('{inputs}'));
n = numel(d); mu = [d.mu]; nu = [d.nu]; p = [d.p]; md = [d.mudot]; nd = [d.nudot]; pd = [d.pdot];
for k = 1:n, f_collisioncone4(mu(k), nu(k), p(k), md(k), nd(k), pd(k), 0); end
best = 1e9;
for r = 1:5
  tic; for k = 1:n, f_collisioncone4(mu(k), nu(k), p(k), md(k), nd(k), pd(k), 0); end
  best = min(best, toc);
end
printf('%.9g\n', best / n);
"""


def octave_per_cone(rows: list[dict[str, float]]) -> float | None:
    octave = octave_for("f_collisioncone4.m")
    if octave is None:
        return None
    proc = run_script(octave, _OCTAVE, rows, timeout_s=600)
    try:
        return float(proc.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        print(f"(Octave run failed: {proc.stderr.strip()[:300]})")
        return None


def main() -> int:
    rows = inputs()
    cols = {k: np.array([r[k] for r in rows]) for k in KEYS}
    inv_nu = 1.0 / cols["nu"]

    def numpy_rows(n: int) -> Callable[[], object]:
        sl = slice(0, n)
        args = (
            cols["mu"][sl],
            inv_nu[sl],
            cols["p"][sl],
            cols["mudot"][sl],
            cols["nudot"][sl] * inv_nu[sl],
            cols["pdot"][sl],
        )
        return lambda: collision_cone(*args, exact_slow_ownship=False)

    def calls_200(call: Callable[[], object]) -> Callable[[], object]:
        return lambda: [call() for _ in range(200)]

    scalar_args = [tuple(r[k] for k in KEYS) for r in rows]
    scalar = best_of(lambda: [_scalar_cone(*a) for a in scalar_args]) / len(rows)
    print(
        f"# One collision cone at small sizes — {os.cpu_count()} cores, Python "
        f"{sys.version.split()[0]}, numpy {np.__version__}, load {os.getloadavg()[0]:.2f}, "
        f"{len(rows)} cones\n"
    )
    print("| implementation | rows per call | per call [µs] | per cone [µs] |")
    print("|---|---:|---:|---:|")
    for n in (1, 16, 64):
        call = numpy_rows(n)
        t = best_of(calls_200(call)) / 200
        print(f"| numpy `collision_cone` | {n} | {t * 1e6:.1f} | {t / n * 1e6:.2f} |")
    print(f"| plain floats, one call per cone | 1 | {scalar * 1e6:.2f} | {scalar * 1e6:.2f} |")
    octave = octave_per_cone(rows)
    if octave is None:
        print("| Octave `f_collisioncone4.m` | 1 | (octave-cli or the oracle not found) | |")
    else:
        print(f"| Octave `f_collisioncone4.m` | 1 | {octave * 1e6:.1f} | {octave * 1e6:.1f} |")
    same, total = agreement(rows)
    print(f"\nThe plain-float transcription gives the project's pieces on {same} of {total} cones.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
