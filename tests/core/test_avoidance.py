"""swarm_ca.core.avoidance internals: the result for no own-ship that the clear screen uses."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from swarm_ca.core import avoidance
from swarm_ca.core.corrections import CORRECTED
from swarm_ca.core.planes import PairKinematics

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


def _leaves(obj: DataclassInstance, prefix: str = "") -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out.update(_leaves(value, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


def test_the_empty_result_is_what_the_decision_returns_for_no_own_ship() -> None:
    # When every own-ship is clear the screen builds its result from this instead of running
    # the decision on zero pairs: the same fields, shapes and dtypes.
    none = np.zeros(0)
    kin = PairKinematics(*(none for _ in dataclasses.fields(PairKinematics)))
    flags = avoidance.OwnFlags.fresh(0)
    with np.errstate(all="ignore"):
        ran = avoidance._decide(
            kin, np.zeros(0, np.int64), 0, flags, CORRECTED, avoidance.GuidanceOptions()
        )
    got, want = _leaves(avoidance._empty(avoidance.Decisions)), _leaves(ran)
    assert got.keys() == want.keys()
    for name, value in want.items():
        assert isinstance(got[name], np.ndarray), name
        assert (got[name].shape, got[name].dtype) == (value.shape, value.dtype), name
