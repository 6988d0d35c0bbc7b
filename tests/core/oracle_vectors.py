"""The oracle's test vectors for the core's tests.

The vendored sample (``tests/oracle/vectors``, a copy of ``../shared/oracle/vectors``), or the
directory that ``SWARM_CA_ORACLE_VECTORS`` names: a larger held-out set in the same format, which
every test that reads vectors then runs on.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

VECTORS = Path(
    os.environ.get(
        "SWARM_CA_ORACLE_VECTORS", Path(__file__).resolve().parents[1] / "oracle" / "vectors"
    )
)


def load_cases(name: str) -> list[dict[str, Any]]:
    """The ``cases`` of one vector file (``cc_pn_aa.json``, ``errors.json``, ...)."""
    path = VECTORS / name
    if not path.is_file():
        raise FileNotFoundError(f"oracle vectors not found: {path} (SWARM_CA_ORACLE_VECTORS)")
    with path.open(encoding="utf-8") as fh:
        cases: list[dict[str, Any]] = json.load(fh)["cases"]
    return cases


MULT_SCALARS = ("Rl", "VO", "DMAX", "dt")
MULT_VECTORS = (
    "V_ALL",
    "x_ALL",
    "y_ALL",
    "z_ALL",
    "alpha_ALL",
    "gamma_ALL",
    "vdot_ALL",
    "alphadot_ALL",
    "gammadot_ALL",
)
NONCOOP_VECTORS = ("V", "x", "y", "z", "beta", "chi", "vdot", "betadot", "chidot")


def flat(value: Any) -> NDArray[np.float64]:
    """A vector input as the 1-D float array the thesis adapters are usually given."""
    return np.asarray(value, dtype=np.float64).ravel()


def mult_uas_aa_args(inputs: dict[str, Any], wrap: Callable[[Any], ArrayLike] = flat) -> list[Any]:
    """``mult_uas_aa``'s arguments from a case's ``inputs``, in the listing's order.

    Scalars as floats, each vector through ``wrap``; the nine non-cooperative vectors follow
    when the case has intruders (``noncoop``).
    """
    args: list[Any] = [float(inputs[k]) for k in MULT_SCALARS]
    args += [wrap(inputs[k]) for k in MULT_VECTORS]
    noncoop = inputs.get("noncoop")
    if noncoop:
        args += [wrap(noncoop[k]) for k in NONCOOP_VECTORS]
    return args
