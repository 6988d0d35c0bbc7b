"""Array constructors for the core's hot paths, equal to numpy's general ones.

``np.stack`` and ``np.clip`` spend microseconds in Python before any arithmetic; a decision calls
them on arrays of a few dozen entries, where that overhead is most of their cost. These give the
same values (and dtypes) with one allocation and plain ufuncs.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

_T = TypeVar("_T", np.float64, np.int64, np.bool_)


def columns(*cols: NDArray[_T]) -> NDArray[_T]:
    """``np.stack(cols, axis=1)`` for 1-D arrays of one length and dtype (C-contiguous)."""
    out = np.empty((cols[0].shape[0], len(cols)), dtype=cols[0].dtype)
    for k, c in enumerate(cols):
        out[:, k] = c
    return out


def clip_abs(x: NDArray[np.float64], limit: float) -> NDArray[np.float64]:
    """``np.clip(x, -limit, limit)`` for a positive ``limit``; NaN stays NaN, as there.

    (At a zero limit the two may differ in the sign of a zero; the parameters that are limits
    are validated positive.)
    """
    return np.minimum(np.maximum(x, -limit), limit)
