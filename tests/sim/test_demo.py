"""The demo's process management: a trial waits for its own processes' start-up lines."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from sim.demo import Demo


def _prints(line: str) -> list[str]:
    """A child that prints ``line`` after a pause, then stays up (the demo stops it)."""
    code = f"import time; time.sleep(0.5); print({line!r}, flush=True); time.sleep(60)"
    return [sys.executable, "-c", code]


def test_an_earlier_trials_log_is_replaced_and_not_taken_for_this_start_up(
    tmp_path: Path,
) -> None:
    # The same output folder as a previous trial, whose router log says "listening".
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "router.log").write_text("swarm-ca router old listening on tcp/x\n")
    demo = Demo(tmp_path, duration_s=1.0, preset="ideal", groups=("head-on",))
    try:
        proc = demo.spawn("router", _prints("swarm-ca router new listening"))
        demo.wait_for_line(proc, "listening", 20.0)
        assert "new listening" in proc.output()
        assert "old" not in proc.log_path.read_text()
    finally:
        demo.stop()


def test_a_restarted_process_appends_and_is_waited_for_anew(tmp_path: Path) -> None:
    demo = Demo(tmp_path, duration_s=1.0, preset="ideal", groups=("head-on",))
    try:
        first = demo.spawn("gcs", _prints("ground station first"))
        demo.wait_for_line(first, "ground station", 20.0)
        demo.stop()
        again = demo.spawn("gcs", _prints("ground station again"))
        demo.wait_for_line(again, "ground station", 20.0)
        assert "again" in again.output()
        assert "first" not in again.output()
        assert "first" in again.log_path.read_text()
    finally:
        demo.stop()


def test_a_process_that_exits_before_its_line_is_an_error_naming_its_log(
    tmp_path: Path,
) -> None:
    demo = Demo(tmp_path, duration_s=1.0, preset="ideal", groups=("head-on",))
    try:
        proc = demo.spawn("vehicle-1", [sys.executable, "-c", "raise SystemExit(3)"])
        with pytest.raises(RuntimeError, match=r"vehicle-1 exited \(3\).*vehicle-1\.log"):
            demo.wait_for_line(proc, "sim.vehicle:", 20.0)
    finally:
        demo.stop()
