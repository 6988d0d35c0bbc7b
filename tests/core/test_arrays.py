"""The hot-path constructors equal numpy's general ones, value for value and dtype for dtype."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from swarm_ca.core.arrays import clip_abs, columns

floats = hnp.arrays(np.float64, st.integers(0, 40), elements=st.floats(allow_subnormal=True))


@given(floats, st.integers(1, 6), st.sampled_from([np.float64, np.int64, np.bool_]))
def test_columns_is_stack(base: np.ndarray, k: int, dtype: type) -> None:
    with np.errstate(invalid="ignore"):
        cols = [np.nan_to_num(np.roll(base, j)).astype(dtype) for j in range(k)]
    got, want = columns(*cols), np.stack(cols, axis=1)
    assert got.dtype == want.dtype
    assert got.shape == want.shape
    assert got.flags.c_contiguous
    assert np.array_equal(got, want)


@given(floats, st.floats(5e-324, 1e308))
def test_clip_abs_is_np_clip(x: np.ndarray, limit: float) -> None:
    got, want = clip_abs(x, limit), np.clip(x, -limit, limit)
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(want))


def test_clip_abs_keeps_signed_zeros_and_nan() -> None:
    x = np.array([-0.0, 0.0, np.nan, -np.inf, np.inf, -2.0, 2.0])
    for limit in (5e-324, 2.0, np.inf):
        want = np.clip(x, -limit, limit)
        got = clip_abs(x, limit)
        assert np.array_equal(got, want, equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(want))
