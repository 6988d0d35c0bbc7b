"""The Octave oracle for the benchmarks: where it is, and one script run on one input file."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

ORACLE_DIR = Path(
    os.environ.get("SWARM_CA_ORACLE_DIR", Path(__file__).parents[2] / "shared/oracle")
)


def octave_for(needed: str) -> str | None:
    """The Octave executable, or None when it or the oracle file ``needed`` is missing."""
    octave = shutil.which("octave-cli") or shutil.which("octave")
    return octave if octave and (ORACLE_DIR / needed).exists() else None


def run_script(
    octave: str, template: str, data: object, *, timeout_s: float, **fields: object
) -> subprocess.CompletedProcess[str]:
    """Run ``template`` in Octave with ``data`` written to a JSON file.

    The script is ``template`` formatted with ``oracle`` (the oracle's folder, to ``addpath``),
    ``inputs`` (the JSON file) and ``fields``; its output is the caller's to parse.
    """
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "inputs.json"
        inputs.write_text(json.dumps(data))
        script = Path(tmp) / "bench.m"
        script.write_text(template.format(oracle=ORACLE_DIR, inputs=inputs, **fields))
        return subprocess.run(
            [octave, "-q", "--no-gui", str(script)],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
