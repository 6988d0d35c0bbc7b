"""Reference results the scenario report is compared with (s, m).

- ``THESIS``: what Smith (2009) reports for the ideal encounters (Ch. IV §2.1 and App. C).
- ``ORACLE``: the Octave transcription's own ideal simulation of the same geometry
  (``../shared/oracle/results/scenario_table.md`` and ``scenario_table_corrected.md``, runs with
  rot = 0 and zero rates fed), for the thesis-exact and corrected layers.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Reference:
    """Closest approach and commands of one encounter as a reference reports them."""

    t_cpa_s: float
    cmd_first_s: float | None = None
    cmd_last_s: float | None = None
    min_horizontal_m: float | None = None
    min_slant_m: float | None = None
    note: str = ""


THESIS: dict[str, Reference] = {
    "headon": Reference(19.5, 4.0, 6.5, note="lateral sep. kept; turn same sign; climb opposite"),
    "approaching": Reference(32.9),
    "abeam": Reference(23.4),
    "converging": Reference(55.0),
    "threeship": Reference(31.1, 13.0, 16.0, note="CPA equal for all pairs; lateral sep. kept"),
}

ORACLE: dict[str, dict[str, Reference]] = {
    "thesis": {
        "headon": Reference(19.7, 5.3, 7.6, 30.1, 31.1),
        "approaching": Reference(33.2, 17.5, 20.0, 30.3, 31.3),
        "abeam": Reference(26.8, 3.2, 14.8, 30.8, 30.8),
        "converging": Reference(55.6, 17.7, 23.8, 30.0, 31.5),
        "threeship": Reference(
            33.5, 14.7, 28.9, 22.4, 40.9, note="21 complex-p steps: Octave semantics, not MATLAB"
        ),
    },
    "corrected": {
        "headon": Reference(19.7, 5.3, 7.6, 30.1, 31.1),
        "approaching": Reference(33.2, 17.5, 20.0, 30.3, 31.3),
        "abeam": Reference(33.6, 3.2, 25.0, 28.2, 41.2),
        "converging": Reference(55.6, 17.7, 23.8, 30.0, 31.5),
        "threeship": Reference(32.4, 14.7, 19.1, 9.4, 19.1),
    },
}
