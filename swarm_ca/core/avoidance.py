"""One avoidance decision per own-ship from its own-ship/intruder pairs (SI units, rad).

This is the body of the thesis's ``cc_pn_aa`` for any number of own-ships at once: cones in both
planes for every pair, aggregation per own-ship, the heading-inside test, the latched guidance
bound, proportional navigation, and the choice and composition of the commands (Smith 2009,
Ch. III and App. H). Every layer of swarm_ca runs through it; the thesis-exact, corrected and
production behaviours differ only by the :class:`~swarm_ca.core.corrections.Corrections`
switches and the :class:`GuidanceOptions` passed in.

Rules of the decision (per own-ship, in this order; they restate the listing):

1. The intruders are scanned in order; the first one inside the protected volume, or a latched
   violation from the previous call, empties every cone ("violation", FIXES K8).
2. Each intruder gives 0, 1 or 2 cones per plane; cones narrower than 1e-4 rad or wider than
   2*pi - 1e-4 are dropped. An intruder that puts a plane in conflict without a usable cone
   (O2, K7, K15) marks that plane as in conflict.
3. Cones are sorted by upper bound and aggregated (exact union, or the thesis merge).
4. While no bound is latched, one cone's bound rates pick the bound (Tables 3-1/3-2): the first
   cone in the sorted order (thesis) or the cone that contains the heading (K16). In the
   production layer an exact tie of the two rates turns right (and climbs), and so, in the
   horizontal plane, does a near tie within ``hand_rel_tol`` (the common hand).
5. Each cone that contains the heading gets the PN command on the latched bound; the plane is
   then "evading". The aircraft is in conflict when both planes evade and some command is
   non-zero.
6. Among the cones' commands the smallest positive (or the largest negative, by the sign of
   their sum) is taken; a plane whose commands sum to zero is released (bound and evasion
   cleared). The vertical rate is corrected by the horizontal acceleration's component.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core.aggregation import (
    ConeList,
    arc_contains,
    merge_overlaps_thesis,
    sort_by_upper_bound,
    union_arcs,
)
from swarm_ca.core.angles import TWO_PI, wrap_mpi2pi
from swarm_ca.core.cones import Cones, cone_bounds, heading_may_collide
from swarm_ca.core.corrections import Corrections
from swarm_ca.core.guidance import heading_inside, pn_command, select_bound, tie_break
from swarm_ca.core.planes import (
    CommonTerms,
    HorizontalGeometry,
    PairKinematics,
    VerticalGeometry,
    common_terms,
    horizontal_geometry,
    horizontal_range,
    slant_range,
    vertical_geometry,
    violation_of,
)

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

_MIN_WIDTH_RAD = 1e-4


@dataclass(frozen=True, slots=True)
class GuidanceOptions:
    """Options of the guidance stage.

    Attributes
    ----------
    nav_gain : float
        Proportional-navigation constant N (thesis: 2).
    tie_rel_tol : float or None
        Relative tolerance of the production tie rule (:func:`~swarm_ca.core.guidance.tie_break`);
        None keeps the table's floating-point choice, as the thesis does.
    hand_rel_tol : float or None
        The common hand (production): in the horizontal plane, a fresh choice whose two bound
        rates differ by less than this fraction is made as an exact tie's is (the bound that
        turns right); None leaves near ties to the table.
    """

    nav_gain: float = 2.0
    tie_rel_tol: float | None = None
    hand_rel_tol: float | None = None
    skip_clear: bool = False
    """Skip the aggregation and guidance of own-ships that cannot be in conflict this call
    (no cone contains the heading in a plane that is not already evading). Exact for the
    corrected aggregation (a union contains the heading iff a member does); the thesis's merge
    is not a union, so the thesis layers leave this off."""
    screen_range_m: float | None = None
    """With ``skip_clear``: also skip own-ships whose cones that contain the heading all belong
    to intruders at least this far (the DMAX gate, CORRECTIONS K4, would cancel their command).
    Their decision before the gate then reads "clear"; after the gate it is unchanged."""
    gate_screen: bool = False
    """With ``screen_range_m``, for a caller that applies the DMAX gate with this range (a
    command is kept only if one intruder that close is listed in both planes): skip every
    own-ship that no single intruder within the range threatens in both planes (its cone
    contains the heading, or the own-ship is inside its circle or rectangle), latched evasion
    or not. Their decision before the gate then reads "clear"; after the gate it is
    unchanged."""


@dataclass(frozen=True, slots=True)
class OwnFlags:
    """Between-call flags of each own-ship (the thesis's ``persistent`` flags), shape (S,)."""

    violation: IntArray
    evasion_h: IntArray
    evasion_v: IntArray
    bound_h: IntArray
    bound_v: IntArray

    @staticmethod
    def fresh(n_seg: int) -> OwnFlags:
        """All flags clear (a new encounter)."""
        z = np.zeros(n_seg, dtype=np.int64)
        return OwnFlags(z, z, z, z, z)


@dataclass(frozen=True, slots=True)
class PlaneTrace:
    """One plane's cones after aggregation and their per-cone commands, for the adapters."""

    cones: ConeList
    rate_radps: FloatArray
    """Per cone: the turn (or flight-path-angle) rate command, 0 outside the cone."""
    accel_mps2: FloatArray
    own_cone_has_heading: BoolArray
    """Per cone: its own (pre-aggregation) arc contains the heading."""
    cones_per_pair: IntArray
    """Per pair: how many cones it kept after the width filter (the thesis's ``acount``)."""
    plane_conflict: BoolArray
    """Per pair: the pair puts this plane in conflict without a usable cone (O2, K7, K14, K15)."""


@dataclass(frozen=True, slots=True)
class Decisions:
    """Decisions of S own-ships (arrays of shape (S,) unless stated)."""

    course_rate_radps: FloatArray
    """Turn-rate command alpha_dot_c, counter-clockwise positive (Eq. (5))."""
    fpa_rate_radps: FloatArray
    """Flight-path-angle rate command gamma_dot_c (Eq. (7)), before coordination."""
    accel_mps2: FloatArray
    """Along-track acceleration command v_dot_c (Eq. (6))."""
    conflict: BoolArray
    violation: IntArray
    evasion_h: IntArray
    evasion_v: IntArray
    bound_h: IntArray
    bound_v: IntArray
    listed_h: BoolArray
    """Per pair: the intruder is responsible for the horizontal conflict (corrected K3 rule)."""
    listed_v: BoolArray
    geometry: HorizontalGeometry
    inside_rectangle: BoolArray
    """Per pair: own-ship inside the projected vertical rectangle (K15)."""
    horizontal: PlaneTrace
    vertical: PlaneTrace
    processed: BoolArray
    """Per pair: the thesis's intruder loop reached this pair (it stops at a violation)."""
    cone_defined_h: BoolArray
    """Per pair: some branch of the cone function applied (False: the thesis code stops)."""
    cone_defined_v: BoolArray


def decide(
    kin: PairKinematics,
    seg: IntArray,
    n_seg: int,
    flags: OwnFlags,
    corr: Corrections,
    opts: GuidanceOptions,
) -> Decisions:
    """Avoidance decisions of ``n_seg`` own-ships from their pairs.

    Parameters
    ----------
    kin : PairKinematics
        One row per own-ship/intruder pair.
    seg : ndarray of int, shape (P,)
        Own-ship index of each pair, non-decreasing; each own-ship's intruders in their order.
    n_seg : int
        Number of own-ships.
    flags : OwnFlags
        Each own-ship's flags from its previous decision.
    corr : Corrections
        Which thesis-code bugs are corrected.
    opts : GuidanceOptions
        PN gain and tie rule.

    Returns
    -------
    Decisions

    References
    ----------
    Smith 2009, Ch. III, Tables 3-1/3-2, Eqs. (1)-(7); App. H ``cc_pn_aa``.
    """
    with np.errstate(all="ignore"):
        kin = kin.wrapped()
        if not opts.skip_clear or not seg.shape[0]:
            return _decide(kin, seg, n_seg, flags, corr, opts)
        return _decide_screened(kin, seg, n_seg, flags, corr, opts)


def _decide_screened(
    kin: PairKinematics,
    seg: IntArray,
    n_seg: int,
    flags: OwnFlags,
    corr: Corrections,
    opts: GuidanceOptions,
) -> Decisions:
    """:func:`_decide` on the own-ships that may be in conflict; the others are clear.

    An own-ship whose heading lies in no intruder's horizontal cone, that is not horizontally
    inside an intruder's circle and was not evading horizontally cannot be in conflict this
    call (rule 5: conflict needs both planes evading). Whether the heading lies in the cone is
    decided without the cone: by definition of the collision cone it does iff the relative
    velocity closes on the intruder (Vr < 0) within the protection circle (|Vtheta| <= -p Vr),
    which the exact cone (K10) reproduces in every branch (CORRECTIONS K10 evidence). The test
    is widened by a small margin, so it can only let through own-ships that then decide "clear".
    """
    if not (corr.k10_exact_slow_cone and corr.k14_exact_union):
        # The cone-free tests are exact for the exact cone and the union only.
        return _decide(kin, seg, n_seg, flags, corr, opts)
    n_pairs = seg.shape[0]
    beta, chi = kin.course_rad, kin.fpa_rad
    # Own-ship terms once per own-ship (they repeat on its pairs), the same values per pair.
    own_row = np.minimum(np.searchsorted(seg, np.arange(n_seg)), n_pairs - 1)
    alpha, gamma = kin.own_course_rad[own_row], kin.own_fpa_rad[own_row]
    h_o_seg = kin.own_speed_mps[own_row] * np.cos(gamma)
    h_o = h_o_seg[seg]
    h_f = kin.speed_mps * np.cos(chi)
    dvx = h_f * np.cos(beta) - (h_o_seg * np.cos(alpha))[seg]
    dvy = h_f * np.sin(beta) - (h_o_seg * np.sin(alpha))[seg]
    dx = kin.x_m - kin.own_x_m
    dy = kin.y_m - kin.own_y_m
    dz = kin.z_m - kin.own_z_m
    # Ranges, the circle and the violation exactly as _decide computes them (planes).
    rh, r = horizontal_range(dx, dy), slant_range(dx, dy, dz)
    rh2 = dx * dx + dy * dy
    r_lat2 = kin.r_lat_m * kin.r_lat_m
    closing = dx * dvx + dy * dvy  # rh * Vr
    crossing = dx * dvy - dy * dvx  # rh * Vtheta
    tol = _SCREEN_TOL * (rh * (h_o + h_f) + 1.0)
    hit = (closing <= tol) & (
        crossing * crossing * (rh2 - r_lat2) <= r_lat2 * closing * closing * (1.0 + 1e-6) + tol**2
    )
    inside_circle = rh <= kin.r_lat_m
    hit |= inside_circle
    if opts.screen_range_m is not None:
        hit &= r < opts.screen_range_m
    if not opts.gate_screen or opts.screen_range_m is None:
        candidate = (flags.evasion_h == 1) | (np.bincount(seg[hit], minlength=n_seg) > 0)
    else:
        # The gate needs one intruder within the range listed in both planes; being listed in
        # a plane needs its cone to contain the heading or the own-ship inside its circle
        # (rectangle). A latched evasion alone lists nobody, so it does not make a candidate.
        rows_h = hit.nonzero()[0]
        if not rows_h.shape[0]:
            candidate = np.zeros(n_seg, dtype=np.bool_)  # nothing to list in either plane
        elif n_pairs <= _FUSE_MAX_PAIRS or 2 * rows_h.shape[0] >= n_pairs:
            # Few pairs, or most pass: the vertical test on all of them (the same values per
            # pair), with geometry that _decide reuses if every own-ship is a candidate.
            common = common_terms(kin)
            vgeo = vertical_geometry(kin, corr, common)
            joint = hit & _vertical_hit(vgeo, gamma[seg])
            candidate = np.bincount(seg[joint], minlength=n_seg) > 0
            if candidate.all():
                return _decide(kin, seg, n_seg, flags, corr, opts, (common, vgeo))
        else:
            vgeo_h = vertical_geometry(kin.take(rows_h), corr)
            joint = np.zeros(n_pairs, dtype=np.bool_)
            joint[rows_h] = _vertical_hit(vgeo_h, gamma[seg[rows_h]])
            candidate = np.bincount(seg[joint], minlength=n_seg) > 0
    if candidate.all():
        return _decide(kin, seg, n_seg, flags, corr, opts)

    # Violation (rule 1) for every own-ship, as _decide computes it.
    viol = violation_of(kin, corr, rh, r)
    pair_idx = np.arange(n_pairs)
    first_viol = np.full(n_seg, n_pairs, dtype=np.int64)
    np.minimum.at(first_viol, seg[viol], pair_idx[viol])
    latched = flags.violation == 1
    has_pairs = np.bincount(seg, minlength=n_seg) > 0
    violation_out = np.where(latched, has_pairs & viol[own_row], first_viol < n_pairs).astype(
        np.int64
    )

    segs = candidate.nonzero()[0]
    rows = candidate[seg].nonzero()[0]
    renum = np.cumsum(candidate) - 1
    if segs.shape[0]:
        sub = _decide(
            kin.take(rows),
            renum[seg[rows]],
            segs.shape[0],
            OwnFlags(*(getattr(flags, f)[segs] for f in OwnFlags.__dataclass_fields__)),
            corr,
            opts,
        )
    else:  # every own-ship clear: what _decide returns for no own-ship, without running it
        sub = _NO_DECISIONS

    def per_seg(values: _A, fill: float) -> _A:
        out = np.full(n_seg, fill, dtype=values.dtype)
        out[segs] = values
        return out

    def per_pair(values: BoolArray, fill: bool) -> BoolArray:
        out = np.full(n_pairs, fill, dtype=np.bool_)
        out[rows] = values
        return out

    violation = violation_out.copy()
    violation[segs] = sub.violation
    geometry = replace_geometry(sub.geometry, rows, n_pairs, r, rh, viol, inside_circle)
    return Decisions(
        course_rate_radps=per_seg(sub.course_rate_radps, 0.0),
        fpa_rate_radps=per_seg(sub.fpa_rate_radps, 0.0),
        accel_mps2=per_seg(sub.accel_mps2, 0.0),
        conflict=per_seg(sub.conflict, False),
        violation=violation,
        evasion_h=per_seg(sub.evasion_h, 0),
        evasion_v=per_seg(sub.evasion_v, 0),
        bound_h=per_seg(sub.bound_h, 0),
        bound_v=per_seg(sub.bound_v, 0),
        listed_h=per_pair(sub.listed_h, False),
        listed_v=per_pair(sub.listed_v, False),
        geometry=geometry,
        inside_rectangle=per_pair(sub.inside_rectangle, False),
        horizontal=_renumber(sub.horizontal, segs, rows, n_pairs),
        vertical=_renumber(sub.vertical, segs, rows, n_pairs),
        processed=per_pair(sub.processed, False)
        | (~candidate[seg] & ~latched[seg] & (pair_idx < first_viol[seg])),
        cone_defined_h=per_pair(sub.cone_defined_h, True),
        cone_defined_v=per_pair(sub.cone_defined_v, True),
    )


_SCREEN_TOL = 1e-9
_A = TypeVar("_A", FloatArray, IntArray, BoolArray)
_D = TypeVar("_D", bound="DataclassInstance")
_EMPTY_ARRAY = {"FloatArray": np.float64, "IntArray": np.int64, "BoolArray": np.bool_}


def _empty(cls: type[_D]) -> _D:
    """An instance of a result dataclass of this module for no own-ship and no pair.

    Every array field empty with the dtype its annotation names; nested results likewise.
    """
    nested = {"HorizontalGeometry": HorizontalGeometry, "PlaneTrace": PlaneTrace}
    nested["ConeList"] = ConeList
    kw: dict[str, object] = {}
    for f in fields(cls):
        name = str(f.type)
        kw[f.name] = _empty(nested[name]) if name in nested else np.zeros(0, _EMPTY_ARRAY[name])
    return cls(**kw)


_NO_DECISIONS = _empty(Decisions)
"""The decisions of no own-ship: a constant (its arrays have no element to change)."""


def _vertical_hit(vgeo: VerticalGeometry, fpa_rad: FloatArray) -> BoolArray:
    """Per pair: the vertical cone may contain the flight-path angle, or no cone is usable.

    Decided without the cone (:func:`~swarm_ca.core.cones.heading_may_collide` with the
    plane's inputs and eta = gamma - phi), as the horizontal screen; the own-ship inside the
    rectangle counts as a hit.
    """
    hit = heading_may_collide(
        vgeo.mu_v_rad, vgeo.inv_nu_v, vgeo.p_v, fpa_rad - vgeo.phi_rad, rel_tol=_SCREEN_TOL
    )
    return np.asarray(hit | vgeo.inside_rectangle, dtype=np.bool_)


def _renumber(trace: PlaneTrace, segs: IntArray, rows: IntArray, n_pairs: int) -> PlaneTrace:
    """A sub-problem's plane trace in the numbering of the whole problem."""
    c = trace.cones
    per_pair = np.zeros(n_pairs, dtype=np.int64)
    per_pair[rows] = trace.cones_per_pair
    conflict = np.zeros(n_pairs, dtype=np.bool_)
    conflict[rows] = trace.plane_conflict
    return PlaneTrace(
        ConeList(segs[c.seg], rows[c.pair], c.up_rad, c.dn_rad, c.up_rate_radps, c.dn_rate_radps),
        trace.rate_radps,
        trace.accel_mps2,
        trace.own_cone_has_heading,
        per_pair,
        conflict,
    )


def replace_geometry(
    sub: HorizontalGeometry,
    rows: IntArray,
    n_pairs: int,
    range_m: FloatArray,
    range_h_m: FloatArray,
    violation: BoolArray,
    inside_circle: BoolArray,
) -> HorizontalGeometry:
    """Horizontal geometry of every pair: the sub-problem's rows, ranges elsewhere."""
    given = {
        "range_m": range_m,
        "range_h_m": range_h_m,
        "violation": violation,
        "inside_circle": inside_circle,
    }

    def spread(name: str) -> FloatArray | BoolArray:
        part = getattr(sub, name)
        full = np.full(n_pairs, np.nan) if part.dtype != np.bool_ else np.zeros(n_pairs, bool)
        if rows.shape[0]:
            full[rows] = part
        return full

    values: dict[str, Any] = {
        name: given[name] if name in given else spread(name) for name in _GEOMETRY_FIELDS
    }
    return HorizontalGeometry(**values)


_GEOMETRY_FIELDS = tuple(HorizontalGeometry.__dataclass_fields__)


def _decide(
    kin: PairKinematics,
    seg: IntArray,
    n_seg: int,
    flags: OwnFlags,
    corr: Corrections,
    opts: GuidanceOptions,
    known: tuple[CommonTerms, VerticalGeometry] | None = None,
) -> Decisions:
    """:func:`decide` on every own-ship, unscreened.

    ``known`` may pass the pairs' common terms and vertical geometry computed already.
    """
    common = common_terms(kin) if known is None else known[0]
    geo = horizontal_geometry(kin, corr, common)
    n_pairs = seg.shape[0]
    pair_idx = np.arange(n_pairs)
    first_pair = np.searchsorted(seg, np.arange(n_seg), side="left")
    has_pairs = first_pair < np.searchsorted(seg, np.arange(n_seg), side="right")

    # Rule 1: the intruder loop stops at the first violation, or at once on a latched one.
    viol = geo.violation
    first_viol = np.full(n_seg, n_pairs, dtype=np.int64)
    np.minimum.at(first_viol, seg[viol], pair_idx[viol])
    latched = flags.violation == 1
    broken = latched | (first_viol < n_pairs)
    own_row = np.minimum(first_pair, max(n_pairs - 1, 0))
    if n_pairs:
        first_is_viol = has_pairs & viol[own_row]
        alpha = kin.own_course_rad[own_row]
        gamma = kin.own_fpa_rad[own_row]
        speed = kin.own_speed_mps[own_row]
    else:
        first_is_viol = np.zeros(n_seg, dtype=np.bool_)
        alpha, gamma, speed = np.zeros(n_seg), np.zeros(n_seg), np.ones(n_seg)
    violation_out = np.where(latched, first_is_viol, first_viol < n_pairs).astype(np.int64)
    processed = ~latched[seg] & (pair_idx < first_viol[seg])
    active = ~broken[seg]

    # Rule 2: cones of every pair in the horizontal plane, and in the vertical plane for the
    # own-ships that may still be in conflict. Few pairs: both planes in one call (cheaper than
    # filtering first; the result is the same). Rows 0..P-1 of ``cones`` are the horizontal
    # pairs, rows P.. the vertical plane of the pairs ``v_rows``.
    h_in = (geo.mu_rad, geo.inv_nu, geo.p, geo.mu_rate_radps, geo.nudot_over_nu_ps, geo.p_rate_ps)
    no_h = geo.inside_circle if corr.o2_cylinder_violation else np.zeros(n_pairs, np.bool_)
    candidate = ~broken & has_pairs
    if n_pairs <= _FUSE_MAX_PAIRS or not opts.skip_clear:
        v_rows = pair_idx
        vgeo = vertical_geometry(kin, corr, common) if known is None else known[1]
        cones = cone_bounds(
            *(np.concatenate((a, b)) for a, b in zip(h_in, _cone_inputs(vgeo), strict=True)),
            exact_slow_ownship=corr.k10_exact_slow_cone,
        )
        no = np.concatenate((no_h, vgeo.inside_rectangle))
        keep, seen_rows = _usable(cones, np.concatenate((active, active)), no, corr)
        if opts.skip_clear:
            headings = np.concatenate((alpha[seg], gamma[seg]))
            los = np.concatenate((geo.th_rad, vgeo.phi_rad))
            hit = _contains_heading(cones, keep, los, headings) | seen_rows
            candidate &= (flags.evasion_h == 1) | _any(seg, hit[:n_pairs], n_seg)
            candidate &= (flags.evasion_v == 1) | _any(seg, hit[n_pairs:], n_seg)
    else:
        # Many pairs: the vertical plane only for the own-ships the horizontal one leaves.
        cones_h = cone_bounds(*h_in, exact_slow_ownship=corr.k10_exact_slow_cone)
        keep_h, seen_h = _usable(cones_h, active, no_h, corr)
        hit_h = _contains_heading(cones_h, keep_h, geo.th_rad, alpha[seg]) | seen_h
        candidate &= (flags.evasion_h == 1) | _any(seg, hit_h, n_seg)
        v_rows = candidate[seg].nonzero()[0]
        vgeo = vertical_geometry(kin.take(v_rows), corr, common.take(v_rows))
        cones_v = cone_bounds(*_cone_inputs(vgeo), exact_slow_ownship=corr.k10_exact_slow_cone)
        keep_v, seen_v = _usable(cones_v, active[v_rows], vgeo.inside_rectangle, corr)
        hit_v = _contains_heading(cones_v, keep_v, vgeo.phi_rad, gamma[seg[v_rows]]) | seen_v
        candidate &= (flags.evasion_v == 1) | _any(seg[v_rows], hit_v, n_seg)
        cones = _stack(cones_h, cones_v)
        keep = np.concatenate((keep_h, keep_v))
        seen_rows = np.concatenate((seen_h, seen_v))
    v_seg = seg[v_rows]
    row_seg = np.concatenate((seg, v_seg))
    if opts.skip_clear:
        keep &= candidate[row_seg][:, None]

    # Both planes in one cone list: pairs 0..P-1 are the horizontal pairs and P..2P-1 the
    # vertical ones; the vertical plane's own-ships are numbered n_seg..2*n_seg-1.
    seen = np.zeros(2 * n_pairs, np.bool_)
    seen[:n_pairs] = seen_rows[:n_pairs]
    seen[n_pairs + v_rows] = seen_rows[n_pairs:]
    seg2 = np.concatenate((seg, seg + n_seg))
    cone_list, per_row = _flatten(
        cones,
        keep,
        np.concatenate((pair_idx, n_pairs + v_rows)),
        np.concatenate((seg, v_seg + n_seg)),
        np.concatenate((geo.th_rad, vgeo.phi_rad)),
        np.concatenate((geo.th_rate_radps, vgeo.phi_rate_radps)),
    )
    per_pair_h = per_row[:n_pairs]
    per_pair_v = np.zeros(n_pairs, dtype=np.int64)
    per_pair_v[v_rows] = per_row[n_pairs:]

    # Rules 3-5 in both planes.
    plane = _plane(
        cone_list,
        seen,
        seg2,
        n_seg,
        np.concatenate((alpha, gamma)),
        np.concatenate((speed, speed)),
        np.concatenate((flags.bound_h, flags.bound_v)),
        corr,
        opts,
    )
    evasion = np.concatenate((flags.evasion_h, flags.evasion_v)) == 1
    evasion |= plane.inside_any | plane.seen_any
    nonzero = plane.nonzero_any[:n_seg] | plane.nonzero_any[n_seg:]
    conflict = evasion[:n_seg] & evasion[n_seg:] & nonzero

    # Rule 6: choose among the cones' commands.
    rate, along, keep = _choose(plane.rate_radps, plane.accel_mps2, plane.cones.seg, 2 * n_seg)
    rate_h, rate_v = rate[:n_seg], rate[n_seg:]
    accel_h, accel_v = along[:n_seg], along[n_seg:]
    keep_plane_h, keep_plane_v = keep[:n_seg] & conflict, keep[n_seg:] & conflict
    sin_g = np.sin(gamma)
    fpa_rate = np.where(keep[n_seg:], rate_v - accel_h / speed * sin_g, -accel_h / speed * sin_g)
    accel = accel_h * np.cos(gamma) + np.where(keep[n_seg:], accel_v, 0.0)

    listed = np.zeros(2 * n_pairs, dtype=np.bool_)
    hit_c = (plane.rate_radps != 0.0) & plane.own_cone_has_heading
    listed[plane.cones.pair[hit_c]] = True
    listed |= plane.seen
    listed &= np.concatenate((conflict, conflict))[seg2]

    inside_rectangle = np.zeros(n_pairs, dtype=np.bool_)
    inside_rectangle[v_rows] = vgeo.inside_rectangle
    defined_v = np.ones(n_pairs, dtype=np.bool_)
    defined_v[v_rows] = cones.defined[n_pairs:]
    # The cone list is grouped by own-ship: the horizontal plane's cones come first.
    n_h = int(np.searchsorted(plane.cones.seg, n_seg))
    return Decisions(
        course_rate_radps=np.where(conflict, rate_h, 0.0),
        fpa_rate_radps=np.where(conflict, fpa_rate, 0.0),
        accel_mps2=np.where(conflict, accel, 0.0),
        conflict=conflict,
        violation=violation_out,
        evasion_h=keep_plane_h.astype(np.int64),
        evasion_v=keep_plane_v.astype(np.int64),
        bound_h=np.where(keep_plane_h, plane.bound[:n_seg], 0).astype(np.int64),
        bound_v=np.where(keep_plane_v, plane.bound[n_seg:], 0).astype(np.int64),
        listed_h=listed[:n_pairs],
        listed_v=listed[n_pairs:],
        geometry=geo,
        inside_rectangle=inside_rectangle,
        horizontal=plane.trace(slice(0, n_h), per_pair_h, 0, 0),
        vertical=plane.trace(slice(n_h, None), per_pair_v, n_seg, n_pairs),
        processed=processed,
        cone_defined_h=cones.defined[:n_pairs],
        cone_defined_v=defined_v,
    )


_FUSE_MAX_PAIRS = 256


def _cone_inputs(vgeo: VerticalGeometry) -> tuple[FloatArray, ...]:
    """The vertical plane's inputs of :func:`cone_bounds`, in its argument order."""
    return (
        vgeo.mu_v_rad,
        vgeo.inv_nu_v,
        vgeo.p_v,
        vgeo.mu_v_rate_radps,
        vgeo.nudot_over_nu_ps,
        vgeo.p_v_rate_ps,
    )


def _stack(a: Cones, b: Cones) -> Cones:
    """The rows of two cone computations, ``a``'s first."""
    return Cones(*(np.concatenate((getattr(a, f), getattr(b, f))) for f in _CONES_FIELDS))


_CONES_FIELDS = tuple(Cones.__dataclass_fields__)


def _usable(
    cones: Cones, active: BoolArray, no_cone: BoolArray, corr: Corrections
) -> tuple[BoolArray, BoolArray]:
    """Per row: the cone slots kept (rule 2's width filter) and whether the pair is seen.

    A pair is seen (in conflict without a cone) where the own-ship is inside its circle or
    rectangle, or (K7) where its cone is the full circle.
    """
    seen = active & no_cone
    if corr.k7_full_circle_conflict:
        seen |= active & ~no_cone & cones.full_circle
    return _width_filter(cones) & (active & ~no_cone)[:, None], seen


def _any(seg: IntArray, mask: BoolArray, n_seg: int) -> BoolArray:
    """Per own-ship: some of its pairs have ``mask`` set."""
    return np.bincount(seg[mask], minlength=n_seg) > 0


def _width_filter(cones: Cones) -> BoolArray:
    """Valid cone slots, dropping cones narrower than 1e-4 rad or wider than 2*pi - 1e-4."""
    width = np.abs(cones.up_rad - cones.dn_rad)
    return (
        (np.arange(2)[None, :] < cones.count[:, None])
        & (width > _MIN_WIDTH_RAD)
        & (width < TWO_PI - _MIN_WIDTH_RAD)
    )


_SKIP_MARGIN_RAD = 1e-9


def _contains_heading(
    cones: Cones, keep: BoolArray, los_rad: FloatArray, heading_rad: FloatArray
) -> BoolArray:
    """Per pair: one of its kept cones, widened by 1e-9 rad, contains the heading.

    Widening makes the test conservative against the rounding of the aggregation's own test.
    """
    los = los_rad[:, None]
    inside = arc_contains(
        cones.dn_rad + (los - _SKIP_MARGIN_RAD),
        cones.up_rad + (los + _SKIP_MARGIN_RAD),
        heading_rad[:, None],
    )
    return np.asarray((inside & keep).any(axis=1), dtype=np.bool_)


def _flatten(
    cones: Cones,
    keep: BoolArray,
    pair_ids: IntArray,
    seg: IntArray,
    los_rad: FloatArray,
    los_rate_radps: FloatArray,
) -> tuple[ConeList, IntArray]:
    """Absolute cones (Eqs. (1)-(2)) of the kept slots, in pair order."""
    pair, slot = np.nonzero(keep)
    los = los_rad[pair]
    los_rate = los_rate_radps[pair]
    cone_list = ConeList(
        seg=seg[pair],
        pair=pair_ids[pair],
        up_rad=cones.up_rad[pair, slot] + los,
        dn_rad=cones.dn_rad[pair, slot] + los,
        up_rate_radps=cones.up_rate_radps[pair, slot] + los_rate,
        dn_rate_radps=cones.dn_rate_radps[pair, slot] + los_rate,
    )
    return cone_list, keep.sum(axis=1)


def _concat(a: ConeList, b: ConeList) -> ConeList:
    return ConeList(
        np.concatenate((a.seg, b.seg)),
        np.concatenate((a.pair, b.pair)),
        np.concatenate((a.up_rad, b.up_rad)),
        np.concatenate((a.dn_rad, b.dn_rad)),
        np.concatenate((a.up_rate_radps, b.up_rate_radps)),
        np.concatenate((a.dn_rate_radps, b.dn_rate_radps)),
    )


@dataclass(frozen=True, slots=True)
class _PlaneResult:
    """Both planes' cones after rules 3-5 (own-ships 0..S-1 horizontal, S..2S-1 vertical)."""

    cones: ConeList
    rate_radps: FloatArray
    accel_mps2: FloatArray
    own_cone_has_heading: BoolArray
    seen: BoolArray
    inside_any: BoolArray
    seen_any: BoolArray
    nonzero_any: BoolArray
    bound: IntArray

    def trace(self, rows: slice, per_pair: IntArray, seg0: int, pair0: int) -> PlaneTrace:
        """One plane's part: the cones at ``rows`` of the list, numbered from own-ship 0, pair 0."""
        c = self.cones
        n = per_pair.shape[0]
        return PlaneTrace(
            ConeList(
                c.seg[rows] - seg0,
                c.pair[rows] - pair0,
                c.up_rad[rows],
                c.dn_rad[rows],
                c.up_rate_radps[rows],
                c.dn_rate_radps[rows],
            ),
            self.rate_radps[rows],
            self.accel_mps2[rows],
            self.own_cone_has_heading[rows],
            per_pair,
            self.seen[pair0 : pair0 + n],
        )


def _tie_tolerance(opts: GuidanceOptions, vertical: BoolArray) -> float | FloatArray | None:
    """The tie rule's relative tolerance per choosing cone, or None where no rule acts.

    The tie rule (``tie_rel_tol``) acts in both planes, the common hand (``hand_rel_tol``) in
    the horizontal one only; both make the same choice, so a horizontal cone takes the wider of
    the two tolerances. A cone that neither rule covers gets -1 (never a tie).
    """
    tie, hand = opts.tie_rel_tol, opts.hand_rel_tol
    if hand is None:
        return tie
    wide = hand if tie is None else max(tie, hand)
    if tie == wide:
        return tie
    return np.where(vertical, -1.0 if tie is None else tie, wide)


def _plane(
    cones: ConeList,
    seen: BoolArray,
    pair_seg: IntArray,
    n_seg: int,
    heading_rad: FloatArray,
    speed_mps: FloatArray,
    bound_in: IntArray,
    corr: Corrections,
    opts: GuidanceOptions,
) -> _PlaneResult:
    """Rules 3-5 in both planes: sort, aggregate, latch the bound, command each cone."""
    n_all = 2 * n_seg
    cones = sort_by_upper_bound(cones, sort_rates=corr.k11_sorted_rates)
    own_has = arc_contains(cones.dn_rad, cones.up_rad, heading_rad[cones.seg])
    if corr.k14_exact_union:
        union = union_arcs(cones, n_all)
        cones = union.cones
        if union.full.any():
            # No heading escapes: the plane is in conflict without a usable bound.
            drop = union.full[cones.seg]
            seen = seen.copy()
            seen[cones.pair[drop & own_has]] = True
            keep = (~drop).nonzero()[0]
            cones = cones.take(keep)
            own_has = own_has[keep]
    else:
        cones = merge_overlaps_thesis(cones, n_all)

    cseg = cones.seg
    vertical = cseg >= n_seg
    heading = heading_rad[cseg]
    if corr.k12_complete_inside_test:
        inside = heading_inside(cones.up_rad, cones.dn_rad, heading, test="complete")
    else:
        inside = np.where(
            vertical,
            heading_inside(cones.up_rad, cones.dn_rad, heading, test="thesis_v"),
            heading_inside(cones.up_rad, cones.dn_rad, heading, test="thesis_h"),
        )

    # Rule 4: the bound, latched or chosen now by one cone's rates.
    candidates = inside.nonzero()[0] if corr.k16_latch_containing_cone else None
    chooser = _first_per_segment(cseg, n_all, candidates)
    has = chooser >= 0
    ci = chooser[has]
    up_r, dn_r = cones.up_rate_radps[ci], cones.dn_rate_radps[ci]
    v_ci = vertical[ci]
    table = select_bound(up_r, dn_r, vertical=v_ci)
    rel_tol = _tie_tolerance(opts, v_ci) if ci.size else None
    if rel_tol is not None:
        table = tie_break(
            table,
            cones.up_rad[ci],
            cones.dn_rad[ci],
            up_r,
            dn_r,
            heading_rad[has],
            vertical=v_ci,
            rel_tol=rel_tol,
        )
    fresh = np.zeros(n_all, dtype=np.int64)
    fresh[has] = table
    bound = np.where(bound_in != 0, bound_in, fresh)

    # Rule 5: PN on the latched bound of every cone that contains the heading.
    use_up = bound[cseg] == 1
    angle = np.where(use_up, cones.up_rad, cones.dn_rad)
    angle_rate = np.where(use_up, cones.up_rate_radps, cones.dn_rate_radps)
    angle = np.where(vertical, wrap_mpi2pi(angle), angle)
    rate, along = pn_command(angle, angle_rate, heading, speed_mps[cseg], nav_gain=opts.nav_gain)
    rate = np.where(inside, rate, 0.0)
    along = np.where(inside, along, 0.0)

    inside_any = np.bincount(cseg[inside], minlength=n_all) > 0
    nonzero = (rate != 0.0) | (along != 0.0)
    nonzero_any = np.bincount(cseg[nonzero], minlength=n_all) > 0
    seen_any = np.bincount(pair_seg[seen], minlength=n_all) > 0
    return _PlaneResult(cones, rate, along, own_has, seen, inside_any, seen_any, nonzero_any, bound)


def _first_per_segment(seg: IntArray, n_seg: int, candidates: IntArray | None) -> IntArray:
    """Index of the first cone (or first candidate cone) of each own-ship, -1 if none."""
    out = np.full(n_seg, -1, dtype=np.int64)
    idx = np.arange(seg.shape[0]) if candidates is None else candidates
    if idx.size:
        s = seg[idx]
        first = np.concatenate(([True], s[1:] != s[:-1]))
        out[s[first]] = idx[first]
    return out


def _choose(
    rate: FloatArray, along: FloatArray, seg: IntArray, n_seg: int
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Rule 6: per own-ship, the smallest positive or largest negative cone command.

    Returns the chosen rate and acceleration per own-ship and whether the plane keeps evading
    (its commands do not sum to zero).
    """
    total = np.bincount(seg, weights=rate, minlength=n_seg)
    sign = np.sign(total)
    out_rate = np.zeros(n_seg)
    out_along = np.zeros(n_seg)
    n = rate.shape[0]
    if n:
        s = sign[seg]
        # Magnitude among the commands of the sum's sign; the first cone wins a tie (MATLAB).
        key = np.where(s * rate > 0.0, np.abs(rate), np.inf)
        best = np.full(n_seg, np.inf)
        np.minimum.at(best, seg, key)
        at_best = (key == best[seg]).nonzero()[0]
        pick = np.full(n_seg, n, dtype=np.int64)
        np.minimum.at(pick, seg[at_best], at_best)
        ok = (best < np.inf).nonzero()[0]
        out_rate[ok] = rate[pick[ok]]
        out_along[ok] = along[pick[ok]]
    return out_rate, out_along, sign != 0
