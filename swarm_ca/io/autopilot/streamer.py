"""Setpoint streaming: fixed rate, latest value only, nothing ever queued (sans I/O + asyncio).

The thesis's flight tests were cut short by a command buffer that kept delivering stale
avoidance commands (Smith 2009, Ch. IV §3, Ch. V §4). Here there is no buffer to build up:

1. There is one slot. :meth:`StreamSchedule.offer` replaces whatever it held.
2. A newly offered setpoint is due at once; the latest is due again every ``period_s``
   (keep-alive for GUID_TIMEOUT / PX4 offboard). A setpoint older than ``hold_s`` is never
   written (first time or repeat) and leaves the slot, so a stalled caller cannot keep a stale
   command alive; the autopilot's own timeout then takes over.
3. Whether a setpoint may still be written is decided at the moment of writing
   (:meth:`StreamSchedule.is_current`): one superseded while the transport was busy is skipped,
   never sent late. Nothing is due while the schedule is stopped, and :meth:`stop` takes effect
   before the next write.
4. Decision-to-first-bytes latency is measured per setpoint: from :meth:`offer` to the end of the
   first transport write carrying it (:meth:`sent`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Due(Generic[T]):
    """A setpoint to write now."""

    seq: int
    setpoint: T
    offered_s: float
    first: bool
    """True the first time this setpoint is due (a new decision), False for a repeat."""


class LatencyStats:
    """Decision-to-first-bytes latencies (seconds), bounded memory, sorted percentiles."""

    def __init__(self, *, keep: int = 100_000) -> None:
        self._samples: deque[float] = deque(maxlen=keep)
        self.count = 0
        self.superseded = 0
        """Setpoints replaced before they were ever written."""
        self.expired = 0
        """Times the latest setpoint was too old to repeat (rule 2)."""

    def add(self, latency_s: float) -> None:
        """Record one latency."""
        self.count += 1
        self._samples.append(latency_s)  # the oldest drops out once ``keep`` are held

    def samples(self) -> list[float]:
        """The recorded latencies, oldest first."""
        return list(self._samples)

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100), NaN with no samples."""
        if not self._samples:
            return math.nan
        s = sorted(self._samples)
        k = min(len(s) - 1, max(0, math.ceil(q / 100.0 * len(s)) - 1))
        return s[k]

    def summary(self) -> dict[str, float]:
        """count, p50, p99 and max (seconds)."""
        return {
            "count": float(self.count),
            "p50_s": self.percentile(50),
            "p99_s": self.percentile(99),
            "max_s": max(self._samples) if self._samples else math.nan,
        }


class StreamSchedule(Generic[T]):
    """The latest-only slot and its timing; see the module rules."""

    def __init__(self, *, period_s: float = 0.1, hold_s: float = 1.0) -> None:
        if not (period_s > 0.0 and hold_s >= 0.0):
            raise ValueError("period_s must be > 0 and hold_s >= 0")
        self.period_s = period_s
        self.hold_s = hold_s
        self.active = False
        self._seq = 0
        self._latest: T | None = None
        self._offered_s = -math.inf
        self._first_sent = True
        self._last_sent_s = -math.inf
        self._unsent: dict[int, float] = {}
        self.latency = LatencyStats()
        self.writes = 0

    def start(self) -> None:
        """Allow writes (avoidance entered)."""
        self.active = True

    def stop(self) -> None:
        """Rule 3: nothing is due from now on, and nothing already due may be written."""
        self.active = False

    def clear(self) -> None:
        """Forget the slot (the next encounter starts empty)."""
        self._latest = None

    def offer(self, setpoint: T, now_s: float) -> int:
        """Rule 1: the new latest setpoint; its sequence number."""
        if self._latest is not None and not self._first_sent:
            self.latency.superseded += 1
        self._seq += 1
        self._latest = setpoint
        self._offered_s = now_s
        self._first_sent = False
        self._unsent[self._seq] = now_s
        for old in [k for k in self._unsent if k < self._seq - 4]:
            del self._unsent[old]
        return self._seq

    @property
    def latest(self) -> T | None:
        """The setpoint in the slot."""
        return self._latest

    def due(self, now_s: float) -> Due[T] | None:
        """Rule 2: what to write now, if anything."""
        if not self.active or self._latest is None:
            return None
        if now_s - self._offered_s > self.hold_s:
            self.latency.expired += 1
            self._latest = None
            return None
        if not self._first_sent:
            return Due(self._seq, self._latest, self._offered_s, True)
        if now_s - self._last_sent_s >= self.period_s - 1e-9:
            return Due(self._seq, self._latest, self._offered_s, False)
        return None

    def is_current(self, seq: int, now_s: float | None = None) -> bool:
        """Rule 3: whether the setpoint ``seq`` may still be written (at ``now_s``)."""
        if not (self.active and seq == self._seq and self._latest is not None):
            return False
        return now_s is None or now_s - self._offered_s <= self.hold_s

    def sent(self, seq: int, now_s: float) -> None:
        """Rule 4: the first bytes carrying ``seq`` were written at ``now_s``."""
        offered = self._unsent.pop(seq, None)
        if offered is not None:
            self.latency.add(now_s - offered)
        self.writes += 1
        if seq != self._seq:
            return  # superseded while it was being written: the newer one is due at once
        self._last_sent_s = now_s
        self._first_sent = True

    def next_deadline_s(self) -> float:
        """When :meth:`due` may next return something (inf: only after an offer)."""
        if not self.active or self._latest is None:
            return math.inf
        if not self._first_sent:
            return -math.inf
        return self._last_sent_s + self.period_s


__all__ = ["Due", "LatencyStats", "StreamSchedule"]
