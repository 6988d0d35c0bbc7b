"""What should be reported to the core as the aircraft's rates? Evidence for the choice.

The core takes, besides positions and velocities, each aircraft's measured acceleration, course
rate and flight-path-angle rate; the cone-bound rates contain the intruder-rate terms mu_dot =
beta_dot - theta_dot and chi_dot - phi_dot. In the ideal simulation the aircraft track their
commands perfectly, so the "true" rates are the previous step's commands. This script flies the
thesis's encounters with zero rates reported ("none", the constant-velocity assumption) and with
the previous commands reported ("commands") and prints peak commands, the step-to-step growth of
the turn command at the start of the avoidance, and the closest approach.

    python benchmarks/study_rates.py
"""

from __future__ import annotations

import sys

import numpy as np

from sim.ideal import simulate
from sim.metrics import summarize
from sim.scenarios import THESIS_SCENARIOS, thesis_scenario


def main() -> int:
    print(
        "| scenario | layer | rates | peak turn [deg/s] | peak FPA rate [deg/s] | "
        "peak accel [m/s²] | turn-command growth, first 3 steps | commands [s] | "
        "min horiz. [m] | CPA [s] (thesis) |"
    )
    print("|---|---|---|---:|---:|---:|---|---|---:|---|")
    for name in THESIS_SCENARIOS:
        for layer in ("thesis", "production"):
            for rates in ("none", "commands"):
                res = simulate(thesis_scenario(name, layer=layer, rates=rates))
                s = summarize(res)
                turn = np.abs(res.cmd_course_rate_radps[: res.steps_flown, 0])
                nz = np.flatnonzero(turn > 0)
                growth = turn[nz[1:4]] / turn[nz[0:3]] if nz.size > 3 else np.array([])
                win = (
                    f"{s.cmd_first_s:.1f}–{s.cmd_last_s:.1f}"
                    if s.cmd_first_s is not None
                    else "none"
                )
                print(
                    f"| {name} | {layer} | {rates} | {np.degrees(s.peak_turn_rate_radps):.1f} | "
                    f"{np.degrees(s.peak_fpa_rate_radps):.1f} | {s.peak_accel_mps2:.2f} | "
                    f"{' '.join(f'{g:.2f}' for g in growth)} | {win} | "
                    f"{s.min_horizontal_m:.1f} | {s.t_cpa_s:.1f} ({s.thesis_cpa_s}) |"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
