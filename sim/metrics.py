"""What a run is measured by: separations, closest approach, commands (m, s, rad).

DESIGN.md §7: minimum horizontal separation and minimum slant range per pair, time of closest
approach (CPA = time of minimum slant range over all pairs), loss of separation (inside the
R x VO cylinder), time spent avoiding, and the command window and sign pattern the thesis
reports.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.ideal import SimResult

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class PairSummary:
    """One pair of aircraft over a run."""

    ids: tuple[int, int]
    min_horizontal_m: float
    min_slant_m: float
    t_cpa_s: float
    horizontal_at_cpa_m: float
    dz_at_cpa_m: float
    """z of the first minus z of the second aircraft at the pair's CPA."""
    separation_lost_s: float
    """Time spent inside the R x VO cylinder."""


@dataclass(frozen=True, slots=True)
class RunSummary:
    """One run (scenario x layer)."""

    scenario: str
    layer: str
    rates: str
    duration_s: float
    stopped: str | None
    min_horizontal_m: float
    min_slant_m: float
    t_cpa_s: float
    """Time of the minimum slant range over all pairs."""
    dz_at_cpa_m: float
    separation_kept: bool
    """At every instant every pair has horizontal separation >= R or vertical >= VO."""
    cmd_first_s: float | None
    cmd_last_s: float | None
    avoid_time_s: float
    """Total time with a non-zero command, summed over aircraft."""
    turn_sign: tuple[str, ...]
    """Per cooperative aircraft: '+', '-', '+/-' or '0' (counter-clockwise positive)."""
    climb_sign: tuple[str, ...]
    peak_turn_rate_radps: float
    peak_fpa_rate_radps: float
    peak_accel_mps2: float
    thesis_cpa_s: float | None
    pairs: tuple[PairSummary, ...]

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        out = asdict(self)
        out["pairs"] = [asdict(p) for p in self.pairs]
        return out


def _sign(v: FloatArray) -> str:
    pos, neg = bool(np.any(v > 0)), bool(np.any(v < 0))
    return "+/-" if pos and neg else "+" if pos else "-" if neg else "0"


def summarize(res: SimResult) -> RunSummary:
    """Measure a run."""
    sc = res.scenario
    k = res.steps_flown
    t = res.t_s[:k]
    pos = res.pos_enu_m[:k]
    n = pos.shape[1]
    r_lat, vo = sc.params.r_lat_m, sc.params.vo_m
    pairs: list[PairSummary] = []
    kept = True
    for i in range(n):
        for j in range(i + 1, n):
            d = pos[:, i] - pos[:, j]
            rh = np.hypot(d[:, 0], d[:, 1])
            r = np.sqrt(rh**2 + d[:, 2] ** 2)
            lost = (rh < r_lat) & (np.abs(d[:, 2]) < vo)
            kept &= not bool(lost.any())
            c = int(np.argmin(r))
            pairs.append(
                PairSummary(
                    ids=(int(res.ids[i]), int(res.ids[j])),
                    min_horizontal_m=float(rh.min()),
                    min_slant_m=float(r.min()),
                    t_cpa_s=float(t[c]),
                    horizontal_at_cpa_m=float(rh[c]),
                    dz_at_cpa_m=float(d[c, 2]),
                    separation_lost_s=float(lost.sum() * sc.dt_s),
                )
            )
    coop = res.cooperative
    cmds = np.stack(
        (res.cmd_course_rate_radps[:k], res.cmd_fpa_rate_radps[:k], res.cmd_accel_mps2[:k]),
        axis=2,
    )[:, coop]
    active = np.any(cmds != 0.0, axis=2)
    any_active = np.flatnonzero(active.any(axis=1))
    best = min(pairs, key=lambda p: p.min_slant_m) if pairs else None
    return RunSummary(
        scenario=sc.name,
        layer=sc.layer,
        rates=sc.rates,
        duration_s=float(t[-1]) if k else 0.0,
        stopped=res.stopped,
        min_horizontal_m=min((p.min_horizontal_m for p in pairs), default=math.inf),
        min_slant_m=best.min_slant_m if best else math.inf,
        t_cpa_s=best.t_cpa_s if best else math.nan,
        dz_at_cpa_m=best.dz_at_cpa_m if best else math.nan,
        separation_kept=kept,
        cmd_first_s=float(t[any_active[0]]) if any_active.size else None,
        cmd_last_s=float(t[any_active[-1]]) if any_active.size else None,
        avoid_time_s=float(active.sum() * sc.dt_s),
        turn_sign=tuple(_sign(cmds[:, a, 0]) for a in range(cmds.shape[1])),
        climb_sign=tuple(_sign(cmds[:, a, 1]) for a in range(cmds.shape[1])),
        peak_turn_rate_radps=float(np.abs(cmds[:, :, 0]).max(initial=0.0)),
        peak_fpa_rate_radps=float(np.abs(cmds[:, :, 1]).max(initial=0.0)),
        peak_accel_mps2=float(np.abs(cmds[:, :, 2]).max(initial=0.0)),
        thesis_cpa_s=sc.thesis_cpa_s,
        pairs=tuple(pairs),
    )
