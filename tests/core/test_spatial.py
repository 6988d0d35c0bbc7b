"""pairs_within (local ENU, m) against a brute-force search."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_ca.core import spatial
from swarm_ca.core.spatial import pairs_within

PROPERTY = settings(max_examples=80, deadline=None)


def brute_force(
    query: np.ndarray, target: np.ndarray, radius_m: float | None
) -> tuple[list[int], list[int]]:
    """Every pair, tested one by one (dx^2 + dy^2 + dz^2 <= r^2), in (query, target) order."""
    m, n = query.shape[0], target.shape[0]
    if radius_m is None:
        keep = np.ones((m, n), dtype=bool)
    else:
        d = target[None, :, :] - query[:, None, :]
        r2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2]
        keep = r2 <= radius_m * radius_m
    i, j = np.nonzero(keep)
    return i.tolist(), j.tolist()


def check(query: np.ndarray, target: np.ndarray, radius_m: float | None) -> int:
    i, j = pairs_within(query, target, radius_m)
    assert i.dtype == np.int64
    assert j.dtype == np.int64
    want_i, want_j = brute_force(query, target, radius_m)
    assert i.tolist() == want_i
    assert j.tolist() == want_j
    return len(want_i)


# Integer coordinates: every squared distance is exact, so points exactly at the radius are
# tested for "<=" without rounding in either implementation.
GridPoint = tuple[int, int, int]
grid_points = st.lists(
    st.tuples(st.integers(-40, 40), st.integers(-40, 40), st.integers(-5, 5)), max_size=25
)


@PROPERTY
@given(grid_points, grid_points, st.integers(1, 30) | st.none())
def test_small_integer_sets(q: list[GridPoint], t: list[GridPoint], radius: int | None) -> None:
    query = np.array(q, dtype=np.float64).reshape(-1, 3)
    target = np.array(t, dtype=np.float64).reshape(-1, 3)
    check(query, target, None if radius is None else float(radius))


@PROPERTY
@given(grid_points, st.integers(1, 30))
def test_a_set_against_itself_with_duplicates(q: list[GridPoint], radius: int) -> None:
    # Duplicated points (the own-ships are among the targets): every point finds itself.
    pts = np.array(q + q[: len(q) // 2], dtype=np.float64).reshape(-1, 3)
    check(pts, pts, float(radius))
    i, j = pairs_within(pts, pts, float(radius))
    assert set(range(pts.shape[0])) <= {a for a, b in zip(i, j, strict=True) if a == b}


@PROPERTY
@given(
    st.integers(0, 2**32 - 1),
    st.integers(60, 120),
    st.integers(60, 120),
    st.sampled_from([0.5, 7.0, 30.0, 150.0, 600.0, 5000.0]),
    st.sampled_from([1.0, 100.0, 1000.0, 1e5]),
)
def test_large_random_sets(seed: int, m: int, n: int, radius: float, spread: float) -> None:
    # Enough pairs (m * n > 4096) for the grid search rather than the direct one.
    rng = np.random.default_rng(seed)
    query = rng.uniform(-spread, spread, (m, 3)) * np.array([1.0, 1.0, 0.05])
    target = np.concatenate(
        (
            query[: m // 3] + rng.normal(0.0, radius, (m // 3, 3)),
            rng.uniform(-spread, spread, (n - m // 3, 3)),
            query[:5],
        )
    )
    check(query, target, radius)


@pytest.mark.parametrize("cells_per_point", [0, 16])
def test_the_cell_table_and_the_binary_search_find_the_same_pairs(
    monkeypatch: pytest.MonkeyPatch, cells_per_point: int
) -> None:
    # 0: every grid is searched; 16 (the default): the compact grids use the table.
    monkeypatch.setattr(spatial, "_DENSE_CELLS_PER_POINT", cells_per_point)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        for spread, radius in ((100.0, 7.0), (3000.0, 600.0), (1e4, 7.0)):
            query = rng.uniform(-spread, spread, (90, 3)) * np.array([1.0, 1.0, 0.05])
            target = np.concatenate((query[:30] + rng.normal(0.0, radius, (30, 3)), query[:60]))
            check(query, target, radius)


def test_the_direct_and_the_grid_search_agree_exactly_at_the_radius(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Radii taken from the pairs' own squared distances: a pair sits exactly on the boundary,
    # and both searches must sum its distance the same way to keep or drop it alike.
    rng = np.random.default_rng(5)
    query = rng.uniform(-50.0, 50.0, (40, 3))
    target = rng.uniform(-50.0, 50.0, (60, 3))
    d = target[None, :, :] - query[:, None, :]
    r2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2]
    radii = [float(np.sqrt(v)) for v in r2.ravel()[::37]]
    direct = [pairs_within(query, target, r) for r in radii]  # m * n = 2400: direct search
    monkeypatch.setattr(spatial, "_BRUTE_FORCE_PAIRS", 0)
    for r, (i, j) in zip(radii, direct, strict=True):
        gi, gj = pairs_within(query, target, r)
        assert (gi.tolist(), gj.tolist()) == (i.tolist(), j.tolist()), r


@pytest.mark.parametrize("radius", [1.0, 9.5, 10.0, 25.0])
def test_large_integer_grid_with_points_at_the_radius(radius: float) -> None:
    # A 20 x 20 lattice, spacing 10 m, against itself: 400 x 400 pairs, many exactly at the
    # radius (10 m neighbours), in both the grid cells' corners and edges.
    g = np.arange(-100.0, 100.0, 10.0)
    pts = np.array([(x, y, 0.0) for x in g for y in g])
    found = check(pts, pts, radius)
    assert found >= pts.shape[0]


def test_negative_and_large_coordinates() -> None:
    rng = np.random.default_rng(7)
    base = np.array([-2.5e6, 3.7e6, 100.0])
    pts = base + rng.uniform(-2000.0, 2000.0, (90, 3))
    check(pts, pts[::-1].copy(), 300.0)


def test_none_radius_returns_every_pair_in_order() -> None:
    q = np.zeros((2, 3))
    t = np.ones((3, 3))
    i, j = pairs_within(q, t, None)
    assert i.tolist() == [0, 0, 0, 1, 1, 1]
    assert j.tolist() == [0, 1, 2, 0, 1, 2]


@pytest.mark.parametrize("radius", [None, 10.0])
@pytest.mark.parametrize(("m", "n"), [(0, 0), (0, 3), (3, 0)])
def test_empty_inputs(m: int, n: int, radius: float | None) -> None:
    i, j = pairs_within(np.zeros((m, 3)), np.zeros((n, 3)), radius)
    assert i.shape == (0,)
    assert j.shape == (0,)
    assert i.dtype == np.int64
    assert j.dtype == np.int64


def test_slant_range_not_horizontal_range() -> None:
    # 8 m apart horizontally, 8 m vertically: 11.3 m slant.
    q = np.array([[0.0, 0.0, 0.0]])
    t = np.array([[8.0, 0.0, 8.0]])
    assert pairs_within(q, t, 11.0)[0].tolist() == []
    assert pairs_within(q, t, 11.4)[0].tolist() == [0]
