"""Fresh oracle vectors of the sample's kinds, and the thesis-shaped adapters against them.

The shared vectors are a sample; acceptance runs a larger held-out set of the same kinds. This
makes such a set here:

- random ``f_collisioncone4`` calls, as the sample's random cones;
- random ``cc_pn_aa`` calls: 1-8 intruders, most aimed at a common point, random flags, some
  intruders near or inside the volume, some equal speeds, some other R / VO;
- random ``mult_uas_aa`` calls from cleared state: 2-6 UAS, 0-3 non-cooperative intruders,
  some other R / VO / DMAX;
- call sequences of the oracle's ideal simulation on the thesis encounters (rotated, perturbed,
  off co-altitude, some with a non-cooperative intruder), replayed with the state carried.

GNU Octave runs the oracle on each call in both modes (``ccaa_fixes('none')`` and ``('all')``)
and again with every continuous input perturbed by 1e-12, the oracle's fragility rule (four
re-runs per call, three replays per sequence). Thesis-mode states that the oracle leaves out of
its vectors (``complex_risk``, FIXES O2) are left out, and where the thesis code stops (FIXES
K3) the adapter must raise ``ThesisCodeError``. Then ``../shared/oracle/compare.py``'s own
comparison runs in both modes. Needs ``octave-cli`` and the oracle; about eight minutes::

    python tests/oracle/stress/stress.py    # 2000 cones, 1500 + 1000 calls, 8 sequences
    python tests/oracle/stress/stress.py --fcc4 200 --ccpn 200 --mult 100 --sequences 2 --seed 3

Exit status 0 when every robust case and step matches in both modes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
ORACLE = Path(os.environ.get("SWARM_CA_ORACLE_DIR", REPO.parent / "shared" / "oracle"))


def fcc4_inputs(n_cases: int, rng: np.random.Generator) -> list[dict[str, float]]:
    """As the sample's random cones: mu over two turns, nu from 1/4 to 1e5, p 0.003-3."""
    nu = np.where(
        rng.random(n_cases) < 0.6,
        np.exp(rng.uniform(-1.4, 1.4, n_cases)),
        np.exp(rng.uniform(1.4, 11.5, n_cases)),
    )
    nu[rng.random(n_cases) < 0.05] = 1.0
    columns = {
        "mu": rng.uniform(-2 * math.pi, 2 * math.pi, n_cases),
        "nu": nu,
        "p": np.exp(rng.uniform(math.log(0.003), math.log(3.2), n_cases)),
        "mudot": rng.normal(0, 0.05, n_cases),
        "nudot": rng.normal(0, 0.02, n_cases),
        "pdot": rng.normal(0, 0.05, n_cases),
    }
    return [{k: float(v[i]) for k, v in columns.items()} for i in range(n_cases)]


def ccpn_inputs(n_cases: int, rng: np.random.Generator) -> list[dict[str, Any]]:
    cases = []
    for _ in range(n_cases):
        n = int(rng.integers(1, 9))
        aimed = rng.random() < 0.7
        meet = rng.uniform(-100, 100, 2)
        v_o, p_o, c_o, z_o = _place(rng, 1, aimed, meet)
        v_f, p_f, c_f, z_f = _place(rng, n, aimed, meet)
        zero = rng.random() < 0.3
        if rng.random() < 0.15:  # an intruder near or inside the volume
            j = int(rng.integers(0, n))
            p_f[j] = p_o[0] + rng.normal(0, 25, 2)
            z_f[j] = z_o[0] + rng.normal(0, 8)
        if rng.random() < 0.1:  # equal speeds: exact ties of the thesis's tables
            v_f[:] = v_o[0]
        inp: dict[str, Any] = {
            "x_O": float(p_o[0, 0]),
            "y_O": float(p_o[0, 1]),
            "z_O": float(z_o[0]),
            "V_O": float(v_o[0]),
            "vdot": float(_rates(rng, 1, 0.2, zero)[0]),
            "psi0": float(math.pi / 2 - c_o[0]),
            "gamma0": float(rng.uniform(-0.08, 0.08)),
            "x_F": p_f[:, 0].tolist(),
            "y_F": p_f[:, 1].tolist(),
            "z_F": z_f.tolist(),
            "V_F": v_f.tolist(),
            "vfdot": _rates(rng, n, 0.2, zero).tolist(),
            "psiF": (math.pi / 2 - c_f).tolist(),
            "gammaF": rng.uniform(-0.08, 0.08, n).tolist(),
            "psidF": _rates(rng, n, 0.05, zero).tolist(),
            "gammadF": _rates(rng, n, 0.03, zero).tolist(),
            "Rl": 30.0,
            "VO": 10.0,
            "Fv": float(rng.random() < 0.08),
            "Fe": float(rng.integers(0, 2)),
            "Fev": float(rng.integers(0, 2)),
            "Ff": float(rng.integers(0, 3)),
            "Ffv": float(rng.integers(0, 3)),
            "Fsv": [0.0] * n,
        }
        if rng.random() < 0.2:
            inp["Rl"], inp["VO"] = float(rng.uniform(15, 60)), float(rng.uniform(5, 25))
        cases.append(inp)
    return cases


def mult_inputs(n_cases: int, rng: np.random.Generator) -> list[dict[str, Any]]:
    cases = []
    for _ in range(n_cases):
        n, m = int(rng.integers(2, 7)), int(rng.integers(0, 4))
        aimed = rng.random() < 0.6
        meet = rng.uniform(-100, 100, 2)
        zero = rng.random() < 0.3
        v, p, c, z = _place(rng, n, aimed, meet)
        if rng.random() < 0.1:
            v[:] = v[0]
        r_lat, vo, dmax = 30.0, 10.0, 400.0
        if rng.random() < 0.2:
            r_lat, vo = float(rng.uniform(15, 60)), float(rng.uniform(5, 25))
            dmax = float(rng.uniform(200, 600))
        inp: dict[str, Any] = {
            "Rl": r_lat,
            "VO": vo,
            "DMAX": dmax,
            "dt": 0.1,
            "V_ALL": v.tolist(),
            "x_ALL": p[:, 0].tolist(),
            "y_ALL": p[:, 1].tolist(),
            "z_ALL": z.tolist(),
            "alpha_ALL": c.tolist(),
            "gamma_ALL": rng.uniform(-0.08, 0.08, n).tolist(),
            "vdot_ALL": _rates(rng, n, 0.2, zero).tolist(),
            "alphadot_ALL": _rates(rng, n, 0.05, zero).tolist(),
            "gammadot_ALL": _rates(rng, n, 0.03, zero).tolist(),
        }
        if m:
            vn, pn, cn, zn = _place(rng, m, aimed, meet)
            inp["noncoop"] = {
                "V": vn.tolist(),
                "x": pn[:, 0].tolist(),
                "y": pn[:, 1].tolist(),
                "z": zn.tolist(),
                "beta": cn.tolist(),
                "chi": rng.uniform(-0.08, 0.08, m).tolist(),
                "vdot": _rates(rng, m, 0.2, zero).tolist(),
                "betadot": _rates(rng, m, 0.05, zero).tolist(),
                "chidot": _rates(rng, m, 0.03, zero).tolist(),
            }
        cases.append({"nuas": n, "nnoncoop": m, "inputs": inp})
    return cases


def sequence_scenarios(n_seq: int, rng: np.random.Generator) -> list[dict[str, Any]]:
    """The thesis encounters (``make_scenario``), rotated.

    Most are slightly perturbed in heading, some off co-altitude, some with a non-cooperative
    intruder crossing; flown by the oracle's ideal simulation (zero reported rates).
    """
    out = []
    for k in range(n_seq):
        name = str(rng.choice(["headon", "approaching", "abeam", "converging", "threeship"]))
        n = 3 if name == "threeship" else 2
        exact = rng.random() < 0.3
        dhdg = np.zeros(n) if exact else rng.normal(0, 0.02, n)
        dz = np.zeros(n) if rng.random() < 0.7 else rng.uniform(-3, 3, n)
        sc: dict[str, Any] = {
            "label": f"stress{k}_{name}_{'exact' if exact else 'pert'}",
            "name": name,
            "rot": float(rng.uniform(0, 2 * math.pi)),
            "dhdg": dhdg.tolist(),
            "dz": dz.tolist(),
            "noncoop": bool(rng.random() < 0.25),
        }
        bearing = float(rng.uniform(-math.pi, math.pi))
        sc.update(
            nc_V=float(rng.uniform(10, 20)),
            nc_x=500 * math.cos(bearing),
            nc_y=500 * math.sin(bearing),
            nc_z=float(rng.uniform(-5, 5)),
            nc_beta=bearing + math.pi + float(rng.normal(0, 0.1)),
        )
        out.append(sc)
    return out


def _place(
    rng: np.random.Generator, n: int, aimed: bool, meet: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Speeds, horizontal positions, courses (CCW from east) and heights of n aircraft."""
    speed = rng.uniform(10, 20, n)
    if aimed:
        t = rng.uniform(5, 40, n)
        course = rng.uniform(-math.pi, math.pi, n)
        run = (speed * t)[:, None] * np.column_stack((np.cos(course), np.sin(course)))
        pos = meet - run + rng.normal(0, 15, (n, 2))
        course = course + rng.normal(0, 0.05, n)
    else:
        pos = rng.uniform(-480, 480, (n, 2))
        course = rng.uniform(-math.pi, math.pi, n)
    return speed, pos, course, rng.uniform(-20, 20, n)


def _rates(rng: np.random.Generator, n: int, sigma: float, zero: bool) -> np.ndarray:
    return np.zeros(n) if zero else rng.normal(0, sigma, n)


def run_octave(script: str, inputs: list[dict[str, Any]], work: Path) -> list[dict[str, Any]]:
    src, out = work / f"{script}.in.json", work / f"{script}.out.jsonl"
    src.write_text(json.dumps(inputs))
    env = {**os.environ, "ORACLE_DIR": str(ORACLE), "STRESS_INPUTS": str(src)}
    env["STRESS_OUTPUT"] = str(out)
    subprocess.run(
        ["octave-cli", "-q", "--no-gui", str(HERE / f"{script}.m")],
        env=env,
        check=True,
        cwd=work,
        stdout=subprocess.DEVNULL,
    )
    return [json.loads(line) for line in out.read_text().splitlines()]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--fcc4", type=int, default=2000, help="f_collisioncone4 calls")
    ap.add_argument("--ccpn", type=int, default=1500, help="cc_pn_aa calls")
    ap.add_argument("--mult", type=int, default=1000, help="mult_uas_aa calls")
    ap.add_argument("--sequences", type=int, default=8, help="mult_uas_aa call sequences")
    ap.add_argument("--seed", type=int, default=20261215)
    a = ap.parse_args()
    if shutil.which("octave-cli") is None or not (ORACLE / "compare.py").is_file():
        print(f"needs octave-cli and the oracle at {ORACLE} (SWARM_CA_ORACLE_DIR)")
        return 2
    sys.path[:0] = [str(ORACLE), str(REPO), str(HERE.parent)]
    import compare  # the oracle's harness

    from swarm_ca.core.thesis import MultUasAA, ThesisCodeError

    rng = np.random.default_rng(a.seed)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        fcc4_in = fcc4_inputs(a.fcc4, rng)
        ccpn_in = ccpn_inputs(a.ccpn, rng)
        mult_in = mult_inputs(a.mult, rng)
        fcc4_out = run_octave("fcc4_run", fcc4_in, work)
        ccpn_out = run_octave("ccpn_run", ccpn_in, work)
        mult_out = run_octave("mult_run", mult_in, work)
        seq_in = sequence_scenarios(a.sequences, rng)
        sequences = run_octave("seq_run", seq_in, work)
        fcc4_cases = [
            _case({"kind": "stress", "inputs": inp}, rec)
            for inp, rec in zip(fcc4_in, fcc4_out, strict=True)
        ]
        ccpn_cases, mult_cases, stops = [], [], []
        for inp, rec in zip(ccpn_in, ccpn_out, strict=True):
            ccpn_cases.append(_case({"kind": "stress", "inputs": inp}, rec))
        for inp, rec in zip(mult_in, mult_out, strict=True):
            if "err_none" in rec:
                stops.append(inp)
            mult_cases.append(_case({"kind": "stress", **inp}, rec))
        vectors = work / "vectors"
        vectors.mkdir()
        for name, cases in (
            ("f_collisioncone4.json", fcc4_cases),
            ("cc_pn_aa.json", ccpn_cases),
            ("mult_uas_aa_random.json", mult_cases),
            ("mult_uas_aa_sequences.json", sequences),
        ):
            (vectors / name).write_text(json.dumps({"meta": {"kind": "stress"}, "cases": cases}))
        import corrected_targets

        bad = 0
        from swarm_ca.core import thesis

        ct = corrected_targets
        for mode, fcc4, ccpn, mult in (
            ("thesis", thesis.f_collisioncone4, thesis.cc_pn_aa, thesis.MultUasAA),
            (
                "corrected",
                ct.f_collisioncone4_corrected,
                ct.cc_pn_aa_corrected,
                ct.MultUasAA_corrected,
            ),
        ):
            for st in (
                compare.compare_f_collisioncone4(fcc4, str(vectors), mode=mode),
                compare.compare_cc_pn_aa(ccpn, str(vectors), mode=mode),
                compare.compare_mult_uas_aa_single(
                    mult, "mult_uas_aa_random.json", str(vectors), mode=mode
                ),
            ):
                st.report()
                bad += st.robust_bad()
            st = compare.compare_mult_uas_aa_sequences(mult, str(vectors), mode=mode)
            compare.report_sequences(st)
            bad += st.robust_bad()
        raised = 0
        for inp in stops:
            try:
                MultUasAA()(*compare._mult_args(inp["inputs"]))
            except ThesisCodeError:
                raised += 1
        print(
            f"\nmult_uas_aa states where the thesis code stops in Octave: {len(stops)}; "
            f"ThesisCodeError here: {raised}"
        )
        ok = raised == len(stops) and bad == 0
    return 0 if ok else 1


def _case(case: dict[str, Any], rec: dict[str, Any]) -> dict[str, Any]:
    """A vector-file case: thesis and corrected outputs and fragility.

    Outputs are None where the oracle gave none (it stopped) or leaves the state out of its
    thesis vectors (``complex_risk``: Octave is not MATLAB there).
    """
    for mode, key in (("none", ""), ("all", "_corrected")):
        left_out = mode == "none" and bool(rec.get("risky"))
        case["outputs" + key] = None if left_out else rec.get(f"out_{mode}")
        case["fragile" + key] = bool(rec.get(f"frag_{mode}", True))
    return case


if __name__ == "__main__":
    sys.exit(main())
