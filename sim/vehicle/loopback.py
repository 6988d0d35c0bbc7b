"""An in-process transport to a :class:`VehicleCore` on the real clock (no sockets).

It has the shape of ``swarm_ca.io.autopilot.pymavlink_link.Transport`` (duck-typed: the vehicle
does not depend on the link), so a link can fly a simulated vehicle inside one process. Writes
can be made slow (``write_delay_s``, the call blocks like a saturated serial port) or lossy
(``write_loss``), and every write is recorded for the tests' latest-only checks.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.vehicle.core import VehicleCore


class CoreTransport:
    """Bytes to and from a vehicle core, advanced on ``time.monotonic``."""

    def __init__(
        self,
        core: VehicleCore,
        *,
        write_delay_s: float = 0.0,
        write_loss: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.core = core
        self.write_delay_s = write_delay_s
        self.write_loss = write_loss
        self.rng = rng or np.random.default_rng(0)
        self.blocking_writes = write_delay_s > 0.0
        self._lock = threading.Lock()
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.writes: list[tuple[float, float, Any]] = []
        """(write start, write end, decoded message) of every write, in order."""
        self.closed = False

    def fileno(self) -> int | None:
        """None: the link polls :meth:`read`."""
        return None

    def read(self) -> bytes:
        """The vehicle's output due now."""
        with self._lock:
            now = time.monotonic()
            self.core.advance(now)
            return b"".join(self.core.data_to_send(now))

    def write(self, data: bytes) -> None:
        """Deliver (or lose) one message, after ``write_delay_s``."""
        start = time.monotonic()
        if self.write_delay_s > 0.0:
            time.sleep(self.write_delay_s)
        with self._lock:
            msgs = self._parser.parse_buffer(data) or []
            end = time.monotonic()
            for m in msgs:
                self.writes.append((start, end, m))
            if self.write_loss > 0.0 and self.rng.random() < self.write_loss:
                return
            self.core.receive_data(data, end)

    def close(self) -> None:
        """Nothing to release."""
        self.closed = True
