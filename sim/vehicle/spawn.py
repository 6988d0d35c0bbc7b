"""Start simulated vehicles as processes (tests, benchmarks, demos) and stop them by PID."""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A loopback port free right now (UDP by default)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stop_process(proc: subprocess.Popen[Any], *, timeout_s: float = 5.0) -> int | None:
    """SIGTERM a child we started (by its PID), then SIGKILL it if it lingers; its exit status."""
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout_s)
    return proc.returncode


def read_line(proc: subprocess.Popen[Any], timeout_s: float, what: str) -> str:
    """The next line a child prints on stdout (text or bytes), or ``TimeoutError``."""
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    if not ready:
        raise TimeoutError(f"no output from {what} within {timeout_s:.0f} s")
    line = proc.stdout.readline()
    return line.decode() if isinstance(line, bytes) else str(line)


class VehicleProcess:
    """``python -m sim.vehicle ARGS``; :meth:`start` returns once it says where it listens."""

    def __init__(self, args: Sequence[str]) -> None:
        self.args = list(args)
        self.proc: subprocess.Popen[str] | None = None
        self.banner = ""

    def start(self, *, timeout_s: float = 20.0) -> VehicleProcess:
        """Start and wait for the one-line banner; RuntimeError if it exits or stays silent."""
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sim.vehicle", *self.args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert self.proc.stdout is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.1)
            if ready:
                self.banner = self.proc.stdout.readline().strip()
                if self.banner:
                    return self
            if self.proc.poll() is not None:
                err = self.proc.stderr.read() if self.proc.stderr else ""
                raise RuntimeError(f"sim.vehicle exited {self.proc.returncode}: {err}")
        self.stop()
        raise RuntimeError("sim.vehicle did not start in time")

    @property
    def pid(self) -> int:
        """The process id."""
        assert self.proc is not None
        return self.proc.pid

    def stop(self, *, timeout_s: float = 5.0) -> int | None:
        """SIGTERM this process (by PID), then SIGKILL if it lingers; its exit status."""
        if self.proc is None:
            return None
        status = stop_process(self.proc, timeout_s=timeout_s)
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()
        return status

    def __enter__(self) -> VehicleProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
