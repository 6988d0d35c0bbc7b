"""The switchable corrections of the thesis code, one flag per documented bug (no units).

All off is the thesis-exact behaviour of Smith (2009), App. H; all on is the oracle's
``ccaa_fixes('all')`` ("corrected"). The tags follow ``../shared/oracle/FIXES.md`` (section K)
and ``CORRECTIONS.md``; ``docs/corrections.md`` in this project says what each one changes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True, slots=True)
class Corrections:
    """Which thesis-code bugs are corrected (False: behave exactly as the listing)."""

    k2_los_elevation_rate: bool = False
    """K2: the vertical LOS rate uses the horizontal range rate, not the relative speed."""
    k3_conflict_bookkeeping: bool = False
    """K3: conflicting intruders are the ones whose own cone contains the heading."""
    k4_dmax_gate: bool = False
    """K4: the DMAX range check reads the right slots (non-cooperative intruders included)."""
    k5_coordinated_pitch: bool = False
    """K5: the Kestrel pitch command integrates the coordinated flight-path-angle rate."""
    k6_multi_growth: bool = False
    """K6: the persistent state may grow by more than one aircraft per call."""
    k7_full_circle_conflict: bool = False
    """K7: a full-circle cone is a conflict in that plane without a usable bound."""
    k10_exact_slow_cone: bool = False
    """K10: for nu < 1 the cone is the exact intersection of the two half-cones."""
    k11_sorted_rates: bool = False
    """K11: the bound rates are sorted together with the bounds."""
    k12_complete_inside_test: bool = False
    """K12: the heading-inside-cone test covers cones that straddle the wrap."""
    k13_backward_vertical: bool = False
    """K13: an intruder flying against the own heading is mirrored wherever it is."""
    k14_exact_union: bool = False
    """K14: overlapping cones are aggregated by their exact union on the circle."""
    k15_vertical_rectangle: bool = False
    """K15: own-ship inside the projected vertical rectangle: no usable vertical cone."""
    k16_latch_containing_cone: bool = False
    """K16: only the cone that contains the heading may latch the guidance bound."""
    o2_cylinder_violation: bool = False
    """O2: horizontal range inside R: cylinder violation test, no complex p."""

    @classmethod
    def thesis(cls) -> Corrections:
        """Every switch off: the thesis listing, bugs included."""
        return cls()

    @classmethod
    def all(cls) -> Corrections:
        """Every switch on: the oracle's corrected mode."""
        return cls(**{f.name: True for f in fields(cls)})

    @property
    def is_thesis(self) -> bool:
        """True when no correction is on."""
        return not any(getattr(self, f.name) for f in fields(self))


THESIS = Corrections.thesis()
CORRECTED = Corrections.all()
