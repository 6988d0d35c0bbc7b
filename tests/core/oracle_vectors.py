"""The oracle's test vectors for the core's tests.

The vendored sample (``tests/oracle/vectors``, a copy of ``../shared/oracle/vectors``), or the
directory that ``SWARM_CA_ORACLE_VECTORS`` names: a larger held-out set in the same format, which
every test that reads vectors then runs on.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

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
