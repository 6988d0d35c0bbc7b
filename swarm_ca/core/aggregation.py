"""Aggregation of overlapping collision cones on the circle, per own-ship (radians).

Cones are counter-clockwise arcs from ``dn`` to ``up`` in absolute angle (the line-of-sight
angle plus the cone's relative bound, Smith 2009, Eq. (1)). Overlapping cones are replaced by
their aggregate so that the velocity vector lies in at most one cone (Ch. III, Fig. 3-4). Two
aggregations are implemented: the exact union of arcs (CORRECTIONS K14), vectorised over any
number of own-ships, and the thesis's pairwise overlap merge, which is not a union (FIXES K14).

Cone lists are flat: cone i belongs to own-ship ``seg[i]``; ``seg`` is non-decreasing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core.angles import TWO_PI, mod_2pi, wrap_neg, wrap_pos

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class ConeList:
    """Flat list of cones of many own-ships, grouped by own-ship (``seg`` non-decreasing)."""

    seg: IntArray
    pair: IntArray
    up_rad: FloatArray
    dn_rad: FloatArray
    up_rate_radps: FloatArray
    dn_rate_radps: FloatArray

    def take(self, index: IntArray) -> ConeList:
        """The cones at ``index``, in that order."""
        return ConeList(
            self.seg[index],
            self.pair[index],
            self.up_rad[index],
            self.dn_rad[index],
            self.up_rate_radps[index],
            self.dn_rate_radps[index],
        )

    def __len__(self) -> int:
        return int(self.seg.shape[0])


def segment_order(seg: IntArray, key: FloatArray) -> IntArray:
    """Stable indirect sort by own-ship, then ``key``: exactly ``np.lexsort((key, seg))``.

    ``np.lexsort`` runs a merge sort per key, which costs 10x numpy's default sort on the
    cone counts of a fleet step (some thousands). For many non-negative finite keys the two
    keys are packed into one float, ``seg * s + key`` with ``s`` a power of two above every
    key (exact in ``seg * s``; the sum rounds monotonically, so the packed order never
    contradicts the lexicographic one), and sorted with the default sort. That order is the
    stable one exactly when the sorted packed keys are strictly increasing; otherwise (a
    tie, or keys that rounding made equal) the merge sort decides.
    """
    n = key.shape[0]
    if n >= _PACKED_SORT_MIN:
        lo, hi = float(key.min()), float(key.max())
        if lo >= 0.0 and math.isfinite(hi):
            packed = seg * 2.0 ** math.ceil(math.log2(hi + 1.0)) + key
            order = np.argsort(packed)
            sorted_packed = packed[order]
            if (sorted_packed[1:] > sorted_packed[:-1]).all():
                return order
    return np.lexsort((key, seg))


def rank_order_desc_ties(key: FloatArray) -> IntArray:
    """Indirect sort by ``key``, equal keys latest first: ``np.lexsort((-arange(n), key))``.

    The default sort where the keys are distinct (then every sort agrees), the merge sort
    otherwise; as :func:`segment_order`.
    """
    n = key.shape[0]
    if n >= _PACKED_SORT_MIN:
        order = np.argsort(key)
        sorted_key = key[order]
        if (sorted_key[1:] > sorted_key[:-1]).all():
            return order
    return np.lexsort((-np.arange(n), key))


_PACKED_SORT_MIN = 512
"""Below about this many cones ``np.lexsort`` is as fast (measured with ``timeit`` on random
keys, numpy 2.4: 6.7 against 8.8 us at 256 cones, 58 against 18 us at 1024)."""


def segment_counts(seg: IntArray, n_seg: int) -> IntArray:
    """Number of cones of each own-ship."""
    return np.bincount(seg, minlength=n_seg).astype(np.int64)


def sort_by_upper_bound(cones: ConeList, *, sort_rates: bool) -> ConeList:
    """Sort each own-ship's cones by their upper bound wrapped to [0, 2*pi), stably.

    With ``sort_rates`` False the bound rates keep their unsorted positions, as the thesis code
    leaves them (FIXES K11); the rates then belong to other cones.

    References
    ----------
    Smith 2009, App. H ``cc_pn_aa`` ("Check and correct for horizontal cone overlap").
    """
    n = len(cones)
    if n == 0:
        return cones
    order = segment_order(cones.seg, wrap_pos(cones.up_rad))
    out = cones.take(order)
    if not sort_rates:
        out = replace(out, up_rate_radps=cones.up_rate_radps, dn_rate_radps=cones.dn_rate_radps)
    return out


def arc_contains(dn_rad: FloatArray, up_rad: FloatArray, angle_rad: FloatArray) -> BoolArray:
    """True where the counter-clockwise arc dn -> up contains ``angle`` (mod 2*pi)."""
    return np.asarray(mod_2pi(angle_rad - dn_rad) <= mod_2pi(up_rad - dn_rad), dtype=np.bool_)


@dataclass(frozen=True, slots=True)
class Union:
    """Result of :func:`union_arcs`."""

    cones: ConeList
    """Every cone with the bounds and rates of the union component it belongs to."""
    full: BoolArray
    """Per own-ship: the union covers the whole circle (no heading escapes)."""


def union_arcs(cones: ConeList, n_seg: int) -> Union:
    """Exact union of each own-ship's cones on the circle (CORRECTIONS K14).

    The arcs are swept by start angle and merged where they overlap or touch (``<=``); the last
    component may wrap past 2*pi onto the first ones. Every cone of a component then carries the
    component's bounds: ``dn`` (and its rate) from the member where the component starts, ``up``
    from the member where it ends, ties going to the member first in the sweep. Own-ships with a
    single cone are left as they are.

    Parameters
    ----------
    cones : ConeList
        Cones grouped by own-ship.
    n_seg : int
        Number of own-ships.

    Returns
    -------
    Union
    """
    n = len(cones)
    full = np.zeros(n_seg, dtype=np.bool_)
    if n < 2:
        return Union(cones, full)
    start = mod_2pi(cones.dn_rad)
    end = start + mod_2pi(cones.up_rad - cones.dn_rad)
    idx = np.arange(n)
    order = segment_order(cones.seg, start)
    s_o, e_o, g_o = start[order], end[order], cones.seg[order]

    # Running maximum of the end angle within each own-ship, on integer keys so that no
    # precision is lost: rank the ends (ties: the earlier cone ranks higher, so that a later
    # equal end is not a new maximum), then offset each own-ship's keys above the previous ones.
    rank_order = rank_order_desc_ties(e_o)
    rank = np.empty(n, dtype=np.int64)
    rank[rank_order] = idx
    base = g_o * n
    key = base + rank
    run_max = np.maximum.accumulate(key)
    prev = np.concatenate(([-1], run_max[:-1]))
    has_prev = prev >= base
    prev_end = e_o[rank_order[np.where(has_prev, prev - base, 0)]]
    new_comp = ~has_prev | (s_o > prev_end)
    new_max = ~has_prev | (key > prev)
    end_member = np.maximum.accumulate(np.where(new_max, idx, -1))
    comp = np.cumsum(new_comp) - 1
    comp_start_pos = new_comp.nonzero()[0]
    n_comp = comp_start_pos.shape[0]
    comp_last_pos = np.concatenate((comp_start_pos[1:] - 1, [n - 1]))
    comp_seg = g_o[comp_start_pos]
    cs = s_o[comp_start_pos]
    ce = e_o[end_member[comp_last_pos]].copy()
    em = end_member[comp_last_pos].copy()

    # The last component of an own-ship absorbs the first ones it reaches across 2*pi.
    first_comp = np.searchsorted(comp_seg, np.arange(n_seg), side="left")
    last_comp = np.searchsorted(comp_seg, np.arange(n_seg), side="right") - 1
    target = np.arange(n_comp)
    ptr = first_comp.copy()
    active = last_comp - ptr >= 1
    while True:
        safe_ptr = np.where(active, ptr, 0)
        safe_last = np.where(active, last_comp, 0)
        reach = active & (ce[safe_last] >= cs[safe_ptr] + TWO_PI)
        if not reach.any():
            break
        grow = reach & (ce[safe_ptr] + TWO_PI > ce[safe_last])
        ce[last_comp[grow]] = ce[ptr[grow]] + TWO_PI
        em[last_comp[grow]] = em[ptr[grow]]
        target[ptr[reach]] = last_comp[reach]
        ptr = np.where(reach, ptr + 1, ptr)
        active = reach & (last_comp - ptr >= 1)

    kept = target == np.arange(n_comp)
    too_wide = kept & (ce - cs >= TWO_PI)
    full[comp_seg[too_wide]] = True

    owner = target[comp]
    dn_src = order[comp_start_pos[owner]]
    up_src = order[em[owner]]
    counts = np.bincount(cones.seg, minlength=n_seg)
    single = counts[g_o] < 2
    dn_src = np.where(single, order, dn_src)
    up_src = np.where(single, order, up_src)
    full &= counts >= 2

    up = cones.up_rad.copy()
    dn = cones.dn_rad.copy()
    up_dot = cones.up_rate_radps.copy()
    dn_dot = cones.dn_rate_radps.copy()
    up[order] = cones.up_rad[up_src]
    up_dot[order] = cones.up_rate_radps[up_src]
    dn[order] = cones.dn_rad[dn_src]
    dn_dot[order] = cones.dn_rate_radps[dn_src]
    return Union(ConeList(cones.seg, cones.pair, up, dn, up_dot, dn_dot), full)


def merge_overlaps_thesis(cones: ConeList, n_seg: int) -> ConeList:
    """The thesis's pairwise overlap merge, per own-ship (FIXES K14: not a union).

    Each pair of cones (nn, mm), nn < mm in sorted order, is tested on bounds wrapped to the
    negative and positive half-lines; where they overlap, both take the larger upper and the
    smaller lower bound of the two, with its rate.

    References
    ----------
    Smith 2009, App. H ``cc_pn_aa``, "Correct for Quadrant 1 and 4 overlap/non-overlap and zero
    boundary".
    """
    n = len(cones)
    if n < 2:
        return cones
    up = cones.up_rad.tolist()
    dn = cones.dn_rad.tolist()
    up_dot = cones.up_rate_radps.tolist()
    dn_dot = cones.dn_rate_radps.tolist()
    up_p = wrap_pos(cones.up_rad).tolist()
    dn_n = wrap_neg(cones.dn_rad).tolist()
    up_n = wrap_neg(cones.up_rad).tolist()
    dn_p = wrap_pos(cones.dn_rad).tolist()
    counts = np.bincount(cones.seg, minlength=n_seg)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    for s0, cnt in zip(starts.tolist(), counts.tolist(), strict=True):
        for a in range(s0, s0 + cnt - 1):
            for b in range(a + 1, s0 + cnt):
                if dn_n[a] > up_n[a] and dn_n[a] != up_n[b]:
                    dn_n[a] -= TWO_PI
                    dn_p[a] -= TWO_PI
                if dn_n[b] > up_n[b] and dn_n[b] != up_n[a]:
                    dn_n[b] -= TWO_PI
                    dn_p[b] -= TWO_PI
                if up_n[a] > dn_n[b] and dn_p[b] < up_p[a]:
                    # Larger upper bound (first on a tie, as MATLAB's max).
                    src, dst = (a, b) if up_p[a] >= up_p[b] else (b, a)
                    up[dst], up_dot[dst] = up[src], up_dot[src]
                    up_p[dst], up_n[dst] = up_p[src], up_n[src]
                    # Smaller lower bound (first on a tie, as MATLAB's min).
                    src, dst = (a, b) if dn_n[a] <= dn_n[b] else (b, a)
                    dn[dst], dn_dot[dst] = dn[src], dn_dot[src]
                    dn_n[dst], dn_p[dst] = dn_n[src], dn_p[src]
    return ConeList(
        cones.seg,
        cones.pair,
        np.array(up),
        np.array(dn),
        np.array(up_dot),
        np.array(dn_dot),
    )
