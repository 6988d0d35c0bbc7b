"""Neighbour search on a uniform horizontal grid (local ENU, m).

Cost grows with the number of pairs found, not with the square of the fleet size: points are
hashed into square cells just over half the search radius wide, and each query scans the
5 x 5 cells around it (five runs of consecutive cells) before the exact slant-range test.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


_BRUTE_FORCE_PAIRS = 4096
_DENSE_CELLS_PER_POINT = 16
"""Up to this many grid cells per point, cells are looked up in a table, else searched."""
_REACH = 2
"""Cells searched on each side of a query's cell (cells just over half the radius wide)."""
_COLUMNS = np.arange(-_REACH, _REACH + 1)[None, :]


def pairs_within(
    query_pos_m: FloatArray, target_pos_m: FloatArray, radius_m: float | None
) -> tuple[IntArray, IntArray]:
    """All (query, target) index pairs whose slant range is at most ``radius_m``.

    Parameters
    ----------
    query_pos_m : ndarray of shape (m, 3)
    target_pos_m : ndarray of shape (n, 3)
    radius_m : float or None
        Search radius; None returns every pair.

    Returns
    -------
    (i, j) : ndarrays of int
        Query and target indices, sorted by i, then j.
    """
    m = query_pos_m.shape[0]
    n = target_pos_m.shape[0]
    if m == 0 or n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    if radius_m is None:
        return np.repeat(np.arange(m), n), np.tile(np.arange(n), m)
    if m * n <= _BRUTE_FORCE_PAIRS:
        # Few candidates: every distance directly (the same pairs, in the same order).
        d = target_pos_m[None, :, :] - query_pos_m[:, None, :]
        i, j = np.nonzero(_slant2(d) <= radius_m * radius_m)
        return i.astype(np.int64), j.astype(np.int64)
    # Cells a little wider than half the radius: every target within the radius lies in the
    # 5 x 5 cells around its query's cell (6.25 R^2 searched instead of 9 R^2 with cells of R),
    # and in each of the 5 columns the 5 cells are consecutive keys, so one run of targets.
    width_m = radius_m * (0.5 + 2.0**-21)
    cq = np.floor(query_pos_m[:, :2] / width_m).astype(np.int64)
    ct = np.floor(target_pos_m[:, :2] / width_m).astype(np.int64)
    lo = np.minimum(cq.min(axis=0), ct.min(axis=0)) - _REACH
    hi = np.maximum(cq.max(axis=0), ct.max(axis=0)) + _REACH
    height = int(hi[1] - lo[1] + 1)
    n_cells = int(hi[0] - lo[0] + 1) * height
    key_t = (ct[:, 0] - lo[0]) * height + (ct[:, 1] - lo[1])
    order = np.argsort(key_t, kind="stable")
    column = (cq[:, 0:1] - lo[0] + _COLUMNS) * height + (cq[:, 1:2] - lo[1])
    first_key = (column - _REACH).reshape(-1)
    last_key = (column + _REACH).reshape(-1)
    if n_cells <= _DENSE_CELLS_PER_POINT * (m + n):
        # A dense table of the cells: where each cell's targets start in ``order``.
        cell_start = np.zeros(n_cells + 1, dtype=np.int64)
        np.cumsum(np.bincount(key_t, minlength=n_cells), out=cell_start[1:])
        start = cell_start[first_key]
        counts = cell_start[last_key + 1] - start
    else:  # widely spread points: binary search in the sorted cell keys
        sorted_keys = key_t[order]
        start = np.searchsorted(sorted_keys, first_key, side="left")
        counts = np.searchsorted(sorted_keys, last_key, side="right") - start
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    query = np.repeat(np.arange(m), counts.reshape(m, _COLUMNS.shape[1]).sum(axis=1))
    first = np.repeat(start - (np.cumsum(counts) - counts), counts)
    target = order[first + np.arange(total)]
    # Per axis on contiguous columns: the same differences as row gathers, cheaper.
    d2 = np.zeros(total)
    for axis in range(3):
        t_axis = np.ascontiguousarray(target_pos_m[:, axis])
        q_axis = np.ascontiguousarray(query_pos_m[:, axis])
        d = t_axis[target] - q_axis[query]
        d2 += d * d
    near = d2 <= radius_m * radius_m
    # Sort by (query, target) on one integer key: cheaper than a lexicographic sort.
    key = (query * n + target)[near]
    key.sort()
    return key // n, key % n


def _slant2(d: FloatArray) -> FloatArray:
    """Squared slant ranges of offsets ``d`` (..., 3), summed in axis order.

    Both searches use it, so that they find the same pairs, also exactly at the radius.
    """
    return np.asarray(
        d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2], dtype=np.float64
    )
