"""Delivering link events to callbacks and async iterators, bounded (drop-oldest, counted)."""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import AsyncIterator, Callable

from swarm_ca.io.autopilot.types import LinkEvent

EVENT_BUFFER = 256


class EventFanout:
    """Subscribers of one vehicle's events; everything runs in the loop thread."""

    def __init__(self, *, buffer: int = EVENT_BUFFER) -> None:
        self._buffer = buffer
        self._callbacks: list[Callable[[LinkEvent], None]] = []
        self._queues: list[deque[LinkEvent]] = []
        self._changed: asyncio.Event | None = None
        self.dropped = 0

    def _event(self) -> asyncio.Event:
        if self._changed is None:
            self._changed = asyncio.Event()
        return self._changed

    def subscribe(self, callback: Callable[[LinkEvent], None]) -> Callable[[], None]:
        """Call ``callback`` for every event; returns the unsubscribe function."""
        self._callbacks.append(callback)

        def unsubscribe() -> None:
            if callback in self._callbacks:
                self._callbacks.remove(callback)

        return unsubscribe

    async def events(self) -> AsyncIterator[LinkEvent]:
        """Every event from now on; the oldest unread are dropped past the buffer."""
        q: deque[LinkEvent] = deque(maxlen=self._buffer)
        self._queues.append(q)
        try:
            while True:
                while q:
                    yield q.popleft()
                ev = self._event()
                ev.clear()
                await ev.wait()
        finally:
            self._queues.remove(q)

    def deliver(self, event: LinkEvent) -> None:
        """Hand ``event`` to every subscriber."""
        for cb in list(self._callbacks):
            cb(event)
        for q in self._queues:
            if len(q) == q.maxlen:
                self.dropped += 1
            q.append(event)
        self.poke()

    def poke(self) -> None:
        """Wake waiters (state may have changed)."""
        self._event().set()

    async def wait_change(self, timeout_s: float) -> None:
        """Wait until the next delivery or poke, at most ``timeout_s``."""
        ev = self._event()
        ev.clear()
        try:
            await asyncio.wait_for(ev.wait(), timeout_s)
        except TimeoutError:
            return
