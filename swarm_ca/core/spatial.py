"""Neighbour search on a uniform horizontal grid (local ENU, m).

Cost grows with the number of pairs found, not with the square of the fleet size: points are
hashed into square cells as wide as the search radius, and each query scans the 3 x 3 cells
around it before the exact slant-range test.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


_BRUTE_FORCE_PAIRS = 4096
_DENSE_CELLS_PER_POINT = 16
"""Up to this many grid cells per point, cells are looked up in a table, else searched."""
# The 3 x 3 cells around a query cell, in the order the candidates are generated.
_DX = np.repeat(np.arange(-1, 2), 3)[None, :]
_DY = np.tile(np.arange(-1, 2), 3)[None, :]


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
    cq = np.floor(query_pos_m[:, :2] / radius_m).astype(np.int64)
    ct = np.floor(target_pos_m[:, :2] / radius_m).astype(np.int64)
    lo = np.minimum(cq.min(axis=0), ct.min(axis=0)) - 1
    hi = np.maximum(cq.max(axis=0), ct.max(axis=0)) + 1
    width = int(hi[1] - lo[1] + 1)
    n_cells = int(hi[0] - lo[0] + 1) * width
    key_t = (ct[:, 0] - lo[0]) * width + (ct[:, 1] - lo[1])
    order = np.argsort(key_t, kind="stable")
    keys = ((cq[:, 0:1] - lo[0] + _DX) * width + (cq[:, 1:2] - lo[1] + _DY)).reshape(-1)
    if n_cells <= _DENSE_CELLS_PER_POINT * (m + n):
        # A dense table of the cells: where each cell's targets start in ``order``, and how many.
        per_cell = np.bincount(key_t, minlength=n_cells)
        cell_start = np.cumsum(per_cell) - per_cell
        start = cell_start[keys]
        counts = per_cell[keys]
    else:  # widely spread points: binary search in the sorted cell keys
        sorted_keys = key_t[order]
        start = np.searchsorted(sorted_keys, keys, side="left")
        counts = np.searchsorted(sorted_keys, keys, side="right") - start
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    query = np.repeat(np.arange(m), counts.reshape(m, 9).sum(axis=1))
    first = np.repeat(start - (np.cumsum(counts) - counts), counts)
    target = np.take(order, first + np.arange(total))
    d = np.take(target_pos_m, target, axis=0) - np.take(query_pos_m, query, axis=0)
    near = _slant2(d) <= radius_m * radius_m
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
