"""The bus callback's side of a decision loop: latest bytes per key, drained once per tick.

The bus callback (a Zenoh thread) only stores ``(payload, receive time)`` under the sample's key
and counts the arrival; a newer sample on the same key replaces an older one and counts it as
superseded. The tick drains everything at once, in arrival order, and hands it to the
:class:`~swarm_ca.io.inbox.Inbox` on its own thread. The drained samples are exactly the tick's
bus inputs, which is what a replay log records: feeding them to a fresh inbox reproduces the
tick bit for bit.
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
    """Latest sample per key between ticks (a bus :class:`~swarm_ca.io.bus.Sink`).

    Parameters
    ----------
    max_keys : int
        Most distinct keys held between two ticks; arrivals on further keys are counted as
        overflow and dropped, so a flood of made-up keys cannot grow memory without bound.
    """

    def __init__(self, *, max_keys: int = 8192) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, Sample] = {}
        self._max_keys = max_keys
        self.received = 0
        self.superseded = 0
        self.overflow = 0

    def put(self, key: str, payload: bytes, *, recv_ns: int) -> None:
        """Store one sample (bus thread; never blocks on the tick's work, never raises)."""
        with self._lock:
            self.received += 1
            if key in self._latest:
                self.superseded += 1
                # Re-insert so that the drain order is the order of the latest arrivals.
                del self._latest[key]
            elif len(self._latest) >= self._max_keys:
                self.overflow += 1
                return
            self._latest[key] = Sample(key, bytes(payload), recv_ns)

    def drain(self) -> list[Sample]:
        """Every sample stored since the last drain, oldest arrival first."""
        with self._lock:
            taken, self._latest = self._latest, {}
        return list(taken.values())
