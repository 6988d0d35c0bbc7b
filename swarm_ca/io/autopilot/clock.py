"""Clocks: the host's monotonic clock, and a virtual one for tests (seconds)."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """A monotonic time source."""

    def now(self) -> float:
        """Seconds on a monotonic clock."""
        ...


class MonotonicClock:
    """``time.monotonic``."""

    def now(self) -> float:
        """Seconds since an arbitrary origin."""
        return time.monotonic()


class ManualClock:
    """A clock that moves only when told (virtual time, like trio's MockClock)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = start_s

    def now(self) -> float:
        """The virtual time."""
        return self._t

    def advance(self, dt_s: float) -> None:
        """Move time forward."""
        if dt_s < 0:
            raise ValueError("time does not run backwards")
        self._t += dt_s

    def set(self, t_s: float) -> None:
        """Jump to ``t_s`` (not earlier than now)."""
        self.advance(t_s - self._t)


class BootClock:
    """Maps an autopilot's boot time to the host's monotonic clock.

    offset = min over messages of (receive time - boot time): the lower envelope of the
    observed delays, the best estimate of the clock offset that latency jitter cannot push
    later. It relaxes by ``drift_per_s`` so crystal drift and a reboot are followed.
    A boot time that jumps back (reboot) resets it.
    """

    def __init__(self, *, drift_per_s: float = 1e-4) -> None:
        self.drift_per_s = drift_per_s
        self._offset_s: float | None = None
        self._last_rx_s = 0.0
        self._last_boot_s = 0.0

    def observe(self, *, boot_s: float, received_s: float) -> None:
        """A message stamped ``boot_s`` arrived at ``received_s``."""
        if self._offset_s is None or boot_s < self._last_boot_s - 1.0:
            self._offset_s = received_s - boot_s
        else:
            relaxed = self._offset_s + self.drift_per_s * max(received_s - self._last_rx_s, 0.0)
            self._offset_s = min(relaxed, received_s - boot_s)
        self._last_rx_s = received_s
        self._last_boot_s = boot_s

    def to_monotonic(self, boot_s: float) -> float | None:
        """Host monotonic time of an autopilot boot time (None before any observation)."""
        if self._offset_s is None:
            return None
        return boot_s + self._offset_s
