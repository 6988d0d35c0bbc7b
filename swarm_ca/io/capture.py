"""The bus callback's side of a decision loop: latest bytes per key, drained once per tick.

The bus callback (a Zenoh thread) only stores ``(payload, receive time)`` under the sample's key
and counts the arrival; a newer sample on the same key replaces an older one and counts it as
superseded, and the last one replaced is kept beside it (the inbox's watch for two publishers on
one id needs to see both: with only the newest per tick, two publishers in a fixed order would
only ever show the later one). The tick drains everything at once and hands it to the
:class:`~swarm_ca.io.inbox.Inbox` on its own thread: the kept superseded samples first, then the
newest per key, each part in arrival order (per key, oldest first). The drained samples are
exactly the tick's bus inputs, which is what a replay log records: feeding them to a fresh inbox
reproduces the tick bit for bit.
"""

from __future__ import annotations

import threading

import msgspec


class Sample(msgspec.Struct, frozen=True, array_like=True):
    """One received sample: key, payload bytes and receive time (UTC ns)."""

    key: str
    payload: bytes
    recv_ns: int


class Outgoing(msgspec.Struct, frozen=True, array_like=True):
    """A message a tick wants published: its category, key id and payload."""

    category: str
    entity_id: int
    payload: bytes


class Capture:
    """Latest sample per key between ticks and the last one it replaced (a bus ``Sink``).

    Parameters
    ----------
    max_keys : int
        Most distinct keys held between two ticks; arrivals on further keys are counted as
        overflow and dropped, so a flood of made-up keys cannot grow memory without bound.
    """

    def __init__(self, *, max_keys: int = 8192) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, Sample] = {}
        self._replaced: dict[str, Sample] = {}
        self._max_keys = max_keys
        self.received = 0
        self.superseded = 0
        self.overflow = 0

    def put(self, key: str, payload: bytes, *, recv_ns: int) -> None:
        """Store one sample (bus thread; never blocks on the tick's work, never raises)."""
        with self._lock:
            self.received += 1
            before = self._latest.pop(key, None)
            if before is not None:
                self.superseded += 1
                # Re-inserted below, so that the drain order is the order of the latest arrivals.
                self._replaced.pop(key, None)
                self._replaced[key] = before
            elif len(self._latest) >= self._max_keys:
                self.overflow += 1
                return
            self._latest[key] = Sample(key, bytes(payload), recv_ns)

    def drain(self) -> list[Sample]:
        """The samples stored since the last drain: the kept superseded ones, then the newest."""
        with self._lock:
            taken, self._latest = self._latest, {}
            replaced, self._replaced = self._replaced, {}
        if not replaced:
            return list(taken.values())
        return [*replaced.values(), *taken.values()]
