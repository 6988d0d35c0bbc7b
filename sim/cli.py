"""``swarm-ca scenarios``: fly the thesis's ideal encounters (or files) and report on them."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from sim.ideal import SimResult, simulate
from sim.metrics import RunSummary, summarize
from sim.report import TABLE_HEADER, plot_run, record_runs, table_row
from sim.scenarios import (
    LAYERS,
    THESIS_SCENARIOS,
    Scenario,
    ScenarioError,
    load_scenario,
    thesis_scenario,
    with_layer,
)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swarm-ca scenarios",
        description="Fly ideal encounters through the core and report separations, closest "
        "approach and commands beside the thesis (Ch. IV) and the Octave oracle.",
    )
    p.add_argument(
        "--scenario",
        action="append",
        choices=THESIS_SCENARIOS,
        help="a thesis encounter (repeatable; default: all five)",
    )
    p.add_argument(
        "--file",
        action="append",
        type=Path,
        default=[],
        help="a scenario file (TOML, see README); repeatable",
    )
    p.add_argument(
        "--layer",
        action="append",
        choices=LAYERS,
        help="layer of the core (repeatable; default: all three for thesis "
        "encounters, the file's own layer for files)",
    )
    p.add_argument(
        "--rot-deg",
        type=float,
        default=0.0,
        help="rotate every thesis encounter as a whole by this angle",
    )
    p.add_argument(
        "--rates",
        choices=("none", "commands"),
        default="none",
        help="rates reported to the core: none (default) or the previous commands",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("out/scenarios"),
        help="output folder (default: out/scenarios)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-recording", action="store_true", help="skip the rerun recording")
    return p


def _runs(args: argparse.Namespace) -> list[Scenario]:
    runs: list[Scenario] = []
    names = args.scenario if args.scenario else ([] if args.file else list(THESIS_SCENARIOS))
    layers = args.layer or list(LAYERS)
    for name in names:
        for layer in layers:
            runs.append(
                thesis_scenario(
                    name, rot_rad=math.radians(args.rot_deg), layer=layer, rates=args.rates
                )
            )
    for path in args.file:
        sc = load_scenario(path)
        runs.extend([with_layer(sc, layer) for layer in args.layer] if args.layer else [sc])
    return runs


def main(argv: Sequence[str]) -> int:
    """Run the command; returns the exit status (1 if a production run lost separation)."""
    args = _parser().parse_args(list(argv))
    try:
        runs = _runs(args)
    except ScenarioError as exc:
        print(f"swarm-ca scenarios: {exc}", file=sys.stderr)
        return 2
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    results: list[SimResult] = []
    summaries: list[RunSummary] = []
    t0 = time.perf_counter()
    for k, sc in enumerate(runs, start=1):
        t_run = time.perf_counter()
        res = simulate(sc)
        summary = summarize(res)
        results.append(res)
        summaries.append(summary)
        status = "stopped" if res.stopped else "ok"
        print(
            f"[{k:2d}/{len(runs)}] {sc.name:<12s} {sc.layer:<10s} {sc.duration_s:5.0f} s "
            f"simulated in {time.perf_counter() - t_run:5.2f} s — CPA {summary.t_cpa_s:5.1f} s, "
            f"min horiz. {summary.min_horizontal_m:6.1f} m ({status})",
            flush=True,
        )
        if not args.no_plots:
            plot_run(res, summary, out)
    table = TABLE_HEADER + "".join(table_row(s) for s in summaries)
    (out / "table.md").write_text(table, encoding="utf-8")
    (out / "summary.json").write_text(
        json.dumps(
            [s.to_json() for s in summaries], indent=1, allow_nan=False, default=_json_default
        ),
        encoding="utf-8",
    )
    if not args.no_recording:
        record_runs(results, out / "scenarios.rrd")
    print()
    print(table)
    print(
        f"Wrote {out}/table.md, summary.json"
        + ("" if args.no_plots else ", PNG figures")
        + ("" if args.no_recording else ", scenarios.rrd (open with `rerun`)")
        + f" in {time.perf_counter() - t0:.1f} s."
    )
    lost = [s for s in summaries if s.layer == "production" and not s.separation_kept]
    for s in lost:
        print(f"SEPARATION LOST: {s.scenario} ({s.layer})", file=sys.stderr)
    return 1 if lost else 0


def _json_default(obj: object) -> object:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    raise TypeError(f"not JSON serialisable: {obj!r}")
