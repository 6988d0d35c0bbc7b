"""The thesis-shaped adapters against the Octave oracle's vectors, through ``compare.py``.

``SWARM_CA_ORACLE_VECTORS`` may name another directory of vectors in the same format (a larger
held-out set); it defaults to the vendored ``tests/oracle/vectors`` (``oracle_vectors.py``; every
test that reads vectors follows it).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from oracle_vectors import VECTORS, load_cases, mult_uas_aa_args

from swarm_ca.core.thesis import MultUasAA, ThesisCodeError

REPO = Path(__file__).resolve().parents[2]
ORACLE = REPO / "tests" / "oracle"
COMPARE = ORACLE / "compare.py"
CORRECTED_TARGETS = ORACLE / "corrected_targets.py"

THESIS_TARGETS = (
    "--fcc4",
    "swarm_ca.core.thesis:f_collisioncone4",
    "--ccpn",
    "swarm_ca.core.thesis:cc_pn_aa",
    "--mult",
    "swarm_ca.core.thesis:MultUasAA",
)
CORRECTED_ARGS = (
    "--corrected",
    "--fcc4",
    f"{CORRECTED_TARGETS}:f_collisioncone4_corrected",
    "--ccpn",
    f"{CORRECTED_TARGETS}:cc_pn_aa_corrected",
    "--mult",
    f"{CORRECTED_TARGETS}:MultUasAA_corrected",
)
THESIS_SECTIONS = (
    "f_collisioncone4",
    "cc_pn_aa",
    "mult_uas_aa (mult_uas_aa_random.json",
    "mult_uas_aa (mult_uas_aa_trajpoints.json",
    "mult_uas_aa sequences",
)
CORRECTED_SECTIONS = (*THESIS_SECTIONS, "mult_uas_aa (errors.json")
_SECTION = re.compile(r"^(\S[^\n]*)\n\s+robust\s+cases:\s+(\d+)", re.MULTILINE)


def _run_compare(*args: str) -> subprocess.CompletedProcess[str]:
    assert VECTORS.is_dir(), f"oracle vectors not found: {VECTORS} (SWARM_CA_ORACLE_VECTORS)"
    # -W error: a numpy warning inside the core would go unnoticed in a subprocess otherwise;
    # compare.py counts the resulting exception as a mismatching case.
    return subprocess.run(
        [sys.executable, "-W", "error", str(COMPARE), "--vectors", str(VECTORS), *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )


def _robust_counts(stdout: str) -> dict[str, int]:
    return {title: int(n) for title, n in _SECTION.findall(stdout)}


def _assert_clean(proc: subprocess.CompletedProcess[str], sections: tuple[str, ...]) -> None:
    report = proc.stdout[-6000:] + proc.stderr[-3000:]
    assert proc.returncode == 0, report
    assert "robust mismatching cases/steps: 0" in proc.stdout, report
    counts = _robust_counts(proc.stdout)
    for prefix in sections:
        ran = [n for title, n in counts.items() if title.startswith(prefix)]
        assert ran, f"compare.py did not report the section {prefix!r}:\n{report}"
        assert ran[0] > 0, f"no robust case compared in {prefix!r}:\n{report}"


def test_thesis_exact_mode_matches_the_oracle() -> None:
    _assert_clean(_run_compare(*THESIS_TARGETS), THESIS_SECTIONS)


def test_corrected_mode_matches_the_oracle() -> None:
    _assert_clean(_run_compare(*CORRECTED_ARGS), CORRECTED_SECTIONS)


def test_thesis_exact_mode_matches_the_oracle_with_list_inputs() -> None:
    _assert_clean(_run_compare("--as-lists", *THESIS_TARGETS), THESIS_SECTIONS)


def test_thesis_mode_raises_on_every_error_vector() -> None:
    """States on which the thesis's mult_uas_aa stops ("nonconformant arguments", FIXES K3)."""
    cases = load_cases("errors.json")
    assert cases, f"no cases in {VECTORS / 'errors.json'}"
    assert issubclass(ThesisCodeError, ValueError)
    returned: list[int] = []
    messages: dict[int, str] = {}
    for i, case in enumerate(cases):
        try:
            MultUasAA()(*mult_uas_aa_args(case["inputs"]))
        except ThesisCodeError as exc:
            messages[i] = str(exc)
        else:
            returned.append(i)
    assert not returned, f"these errors.json cases returned in thesis mode: {returned}"
    unnamed = {
        i: m
        for i, m in messages.items()
        if "nonconformant" in cases[i]["error"] and not re.search(r"nonconformant|K3", m)
    }
    assert not unnamed, unnamed
