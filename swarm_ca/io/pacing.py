"""The shells' fixed-rate loop: one step per period, overruns counted, a status line now and then.

Both shells run their decision tick this way (DESIGN.md §5): a tick that ends late is counted
and the next one starts at once (no catching up with a burst of ticks); ``stop`` ends the loop
between ticks, and SIGINT/SIGTERM set it.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import time
from collections.abc import Callable
from typing import Protocol


class Overruns(Protocol):
    """Where the loop counts ticks that ended after their period."""

    overruns: int


def stop_on_signals(stop: asyncio.Event) -> None:
    """SIGINT and SIGTERM set ``stop`` (where the event loop can take signal handlers)."""
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)


async def run_paced(
    step: Callable[[], object],
    *,
    rate_hz: float,
    stop: asyncio.Event,
    counters: Overruns,
    status: Callable[[], None],
    status_every_s: float,
) -> None:
    """Call ``step`` at ``rate_hz`` until ``stop`` is set; ``status`` every ``status_every_s``."""
    period_s = 1.0 / rate_hz
    next_s = time.monotonic()
    last_status = next_s
    while not stop.is_set():
        step()
        next_s += period_s
        now = time.monotonic()
        if now > next_s:
            counters.overruns += 1
            next_s = now
        if now - last_status >= status_every_s:
            last_status = now
            status()
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), timeout=max(next_s - now, 0.0))
