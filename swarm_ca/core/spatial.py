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
        i, j = np.nonzero(np.einsum("ijk,ijk->ij", d, d) <= radius_m * radius_m)
        return i.astype(np.int64), j.astype(np.int64)
    cq = np.floor(query_pos_m[:, :2] / radius_m).astype(np.int64)
    ct = np.floor(target_pos_m[:, :2] / radius_m).astype(np.int64)
    lo = np.minimum(cq.min(axis=0), ct.min(axis=0)) - 1
    hi = np.maximum(cq.max(axis=0), ct.max(axis=0)) + 1
    width = hi[1] - lo[1] + 1
    key_t = (ct[:, 0] - lo[0]) * width + (ct[:, 1] - lo[1])
    order = np.argsort(key_t, kind="stable")
    sorted_keys = key_t[order]
    offsets = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], dtype=np.int64)
    cells = cq[:, None, :] + offsets[None, :, :]
    keys = ((cells[..., 0] - lo[0]) * width + (cells[..., 1] - lo[1])).reshape(-1)
    start = np.searchsorted(sorted_keys, keys, side="left")
    stop = np.searchsorted(sorted_keys, keys, side="right")
    counts = stop - start
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    query = np.repeat(np.arange(m * 9) // 9, counts)
    first = np.repeat(start - (np.cumsum(counts) - counts), counts)
    target = order[first + np.arange(total)]
    d2 = np.zeros(total)
    for axis in range(3):
        d = target_pos_m[:, axis][target] - query_pos_m[:, axis][query]
        d2 += d * d
    near = d2 <= radius_m * radius_m
    # Sort by (query, target) on one integer key: cheaper than a lexicographic sort.
    key = query[near].astype(np.int64) * n + target[near]
    key.sort()
    return key // n, key % n
