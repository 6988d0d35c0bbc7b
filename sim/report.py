"""Figures, tables and recordings of ideal-simulation runs (PNG, Markdown, JSON, rerun .rrd).

The figures are the kinds the thesis shows for its ideal encounters (Ch. IV, Figs. 4-2 to 4-11):
top view with the positions at closest approach, slant range against time with DMAX and R,
altitude with the vertical offset VO, and the avoidance commands against time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import matplotlib.figure
import matplotlib.patches

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import rerun as rr

from sim.ideal import SimResult
from sim.metrics import RunSummary
from sim.reference import ORACLE, THESIS

_COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown")


def run_label(res: SimResult) -> str:
    """File-name label of a run: scenario and layer."""
    return f"{res.scenario.name}_{res.scenario.layer}"


def plot_run(res: SimResult, summary: RunSummary, out_dir: Path) -> list[Path]:
    """Write the four figures of one run; returns their paths."""
    sc = res.scenario
    k = res.steps_flown
    t = res.t_s[:k]
    pos = res.pos_enu_m[:k]
    n = pos.shape[1]
    label = run_label(res)
    paths: list[Path] = []
    title = f"{sc.name} — {sc.layer} layer"
    i_cpa = int(np.argmin(np.abs(t - summary.t_cpa_s))) if math.isfinite(summary.t_cpa_s) else 0

    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    for a in range(n):
        c = _COLORS[a % len(_COLORS)]
        kind = "" if res.cooperative[a] else " (non-coop.)"
        ax.plot(pos[:, a, 0], pos[:, a, 1], color=c, label=f"UAS {res.ids[a]}{kind}")
        ax.plot(*pos[i_cpa, a, :2], marker="*", color=c, markersize=12)
        ax.add_patch(
            matplotlib.patches.Circle(
                tuple(pos[i_cpa, a, :2]),
                sc.params.r_lat_m / 2.0,
                color=c,
                fill=False,
                linestyle="--",
            )
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(
        f"{title}: top view\nstars: positions at CPA ({summary.t_cpa_s:.1f} s); circles: R/2",
        fontsize=10,
    )
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / f"{label}_top.png"))

    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for p in summary.pairs:
        i, j = (int(np.flatnonzero(res.ids == v)[0]) for v in p.ids)
        r = np.linalg.norm(pos[:, i] - pos[:, j], axis=1)
        ax.plot(t, r, label=f"R {p.ids[0]}-{p.ids[1]}")
    ax.axhline(sc.params.dmax_m, color="k", linestyle=":", label="DMAX")
    ax.axhline(sc.params.r_lat_m, color="k", linestyle="--", label="R")
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("slant range [m]")
    ax.set_title(f"{title}: range")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    paths.append(_save(fig, out_dir / f"{label}_range.png"))

    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for a in range(n):
        ax.plot(t, pos[:, a, 2], color=_COLORS[a % len(_COLORS)], label=f"UAS {res.ids[a]}")
    z0 = float(np.mean(pos[0, :, 2]))
    for s in (-1, 1):
        ax.axhline(z0 + s * sc.params.vo_m / 2.0, color="k", linestyle="--", linewidth=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("altitude [m]")
    ax.set_title(f"{title}: altitude (dashed: ±VO/2 about the start)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / f"{label}_altitude.png"))

    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.5), sharex=True)
    series = (
        (res.cmd_course_rate_radps, "turn rate α̇c [deg/s]", math.degrees(1.0)),
        (res.cmd_fpa_rate_radps, "FPA rate γ̇c [deg/s]", math.degrees(1.0)),
        (res.cmd_accel_mps2, "acceleration v̇c [m/s²]", 1.0),
    )
    for ax, (data, name, scale) in zip(axes, series, strict=True):
        for a in np.flatnonzero(res.cooperative).tolist():
            ax.plot(
                t, data[:k, a] * scale, color=_COLORS[a % len(_COLORS)], label=f"UAS {res.ids[a]}"
            )
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{title}: avoidance commands")
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    paths.append(_save(fig, out_dir / f"{label}_commands.png"))
    return paths


def _save(fig: matplotlib.figure.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def record_runs(results: Sequence[SimResult], path: Path) -> Path:
    """A rerun recording (.rrd) of the runs: positions, trails, ranges and commands over time."""
    rec = rr.RecordingStream("swarm_ca_scenarios")
    rec.save(path)
    for res in results:
        root = run_label(res)
        k = res.steps_flown
        times = rr.TimeColumn("sim_time", duration=res.t_s[:k])
        rec.log(
            f"{root}", rr.TextDocument(res.scenario.description or res.scenario.name), static=True
        )
        for a in range(res.ids.shape[0]):
            vid = int(res.ids[a])
            base = f"{root}/aircraft/{vid}"
            color = matplotlib.colors.to_rgba(_COLORS[a % len(_COLORS)])
            rgba = [int(255 * v) for v in color]
            rec.log(
                f"{base}/trail", rr.LineStrips3D([res.pos_enu_m[:k, a]], colors=[rgba]), static=True
            )
            rec.send_columns(
                f"{base}/position",
                indexes=[times],
                columns=rr.Points3D.columns(positions=res.pos_enu_m[:k, a]),
            )
            if res.cooperative[a]:
                for name, data in (
                    ("turn_rate_radps", res.cmd_course_rate_radps),
                    ("fpa_rate_radps", res.cmd_fpa_rate_radps),
                    ("accel_mps2", res.cmd_accel_mps2),
                ):
                    rec.send_columns(
                        f"{root}/commands/{name}/{vid}",
                        indexes=[times],
                        columns=rr.Scalars.columns(scalars=data[:k, a]),
                    )
        n = res.ids.shape[0]
        for i in range(n):
            for j in range(i + 1, n):
                r = np.linalg.norm(res.pos_enu_m[:k, i] - res.pos_enu_m[:k, j], axis=1)
                rec.send_columns(
                    f"{root}/range_m/{res.ids[i]}-{res.ids[j]}",
                    indexes=[times],
                    columns=rr.Scalars.columns(scalars=r),
                )
        if res.stopped:
            rec.log(f"{root}/events", rr.TextLog(res.stopped, level="WARN"), static=True)
    rec.flush()
    rec.disconnect()
    return path


def _fmt(v: float | None, spec: str = ".1f") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


TABLE_HEADER = (
    "| scenario | layer | CPA [s] ours / thesis / oracle | cmds [s] | min horiz. [m] "
    "| min slant [m] | dz at CPA [m] | turn sign | climb sign | separation kept | note |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|\n"
)


def table_row(s: RunSummary) -> str:
    """One Markdown row of the scenario table."""
    thesis = THESIS.get(s.scenario)
    oracle = ORACLE.get(s.layer, {}).get(s.scenario)
    cpa = f"{_fmt(s.t_cpa_s)} / {_fmt(thesis.t_cpa_s if thesis else None)} / " + _fmt(
        oracle.t_cpa_s if oracle else None
    )
    cmds = f"{_fmt(s.cmd_first_s)}–{_fmt(s.cmd_last_s)}" if s.cmd_first_s is not None else "none"
    note = "stopped: " + s.stopped.split(": ", 2)[-1][:70] if s.stopped else ""
    return (
        f"| {s.scenario} | {s.layer} | {cpa} | {cmds} | {_fmt(s.min_horizontal_m)} | "
        f"{_fmt(s.min_slant_m)} | {_fmt(s.dz_at_cpa_m)} | {' '.join(s.turn_sign)} | "
        f"{' '.join(s.climb_sign)} | {'yes' if s.separation_kept else 'NO'} | {note} |\n"
    )
