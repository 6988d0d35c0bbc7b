"""Sensor scans: the latest track per track id, rejection counters, rate-limited rejection logs.

Times are UTC nanoseconds (``t_valid_ns``, ``now_ns``), always passed in; nothing here reads a
clock.

Rules
-----
1. Every input a bridge reads becomes a track, is superseded by a newer report of the same
   track before a scan published it, or is rejected with exactly one :class:`TrackReason`
   (:class:`InputRejected`). A rejection is counted and never stops a bridge.
2. A :class:`ScanTable` holds the latest track per track id; a report older than the one held
   (by ``t_valid_ns``) is rejected ``stale``. At each scan, tracks whose time of validity is
   older than ``max_age_ns`` or further ahead than ``max_future_ns`` are dropped and forgotten
   (counted ``expired``).
3. A scan returns at most :data:`~swarm_ca.io.messages.MAX_TRACKS` tracks: the freshest by
   ``t_valid_ns`` (ties: the lower track id); the rest are counted ``overflow``. The table itself
   holds at most ``capacity`` ids; a new id beyond that evicts the oldest track (``overflow``).
4. Tracks in a scan are ordered by track id, so one table gives one report.
5. :class:`RejectionLog` writes at most one line per interval, with the counts per reason since
   its last line and the last detail of each reason.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass
from enum import StrEnum
from typing import Final

from swarm_ca.io.messages import MAX_TRACKS, Track

_LOG: Final = logging.getLogger(__name__)


class TrackReason(StrEnum):
    """Why a sensor input did not become a track; the keys of a bridge's rejection counters."""

    MALFORMED = "malformed"
    """Bytes that are not the documented layout (length, pack header, MAVLink framing)."""
    UNKNOWN_TYPE = "unknown_type"
    """An Open Drone ID message type that the specification does not define."""
    MISSING_FLAGS = "missing_flags"
    """An ADS-B report without the validity flags a track needs."""
    NO_ADDRESS = "no_address"
    """ICAO address 0."""
    UNKNOWN_POSITION = "unknown_position"
    UNKNOWN_ALTITUDE = "unknown_altitude"
    UNKNOWN_VELOCITY = "unknown_velocity"
    UNKNOWN_TIME = "unknown_time"
    ALTITUDE_TYPE = "altitude_type"
    """An ADS-B altitude type that is neither pressure (QNH) nor geometric."""
    NON_FINITE = "non_finite"
    RANGE = "range"
    """A value outside its encoding's or the bus's physical limits."""
    STALE = "stale"
    FUTURE = "future"
    OVERFLOW = "overflow"
    """More tracks than a report or the table may hold."""


class InputRejected(Exception):  # noqa: N818 -- an outcome the bridge counts, not a failure
    """A sensor input that did not become a track: one :class:`TrackReason` and a detail."""

    def __init__(self, reason: TrackReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


def check_sigma(name: str, value: float, limit: float) -> None:
    """A configured 1-sigma uncertainty is finite and in [0, limit]; ValueError otherwise."""
    if not (math.isfinite(value) and 0.0 <= value <= limit):
        raise ValueError(f"{name} must be in [0, {limit}], got {value}")


class RejectionCounter:
    """Counts of rejected inputs per reason, with the last detail of each."""

    def __init__(self) -> None:
        self._counts: Counter[TrackReason] = Counter()
        self._last: dict[TrackReason, str] = {}

    def add(self, rejected: InputRejected, *, count: int = 1) -> None:
        """Count ``count`` inputs rejected for ``rejected.reason``."""
        self._counts[rejected.reason] += count
        self._last[rejected.reason] = rejected.detail

    def totals(self) -> dict[TrackReason, int]:
        """Rejections per reason since start."""
        return dict(self._counts)

    def last_detail(self, reason: TrackReason) -> str | None:
        """The detail of the latest rejection for ``reason``."""
        return self._last.get(reason)

    @property
    def total(self) -> int:
        """Every rejection since start."""
        return sum(self._counts.values())


class RejectionLog:
    """Logs at most one line per ``interval_ns`` with what a counter rejected since the last one.

    Parameters
    ----------
    interval_ns : int
        Least time between two lines, ns.
    prefix : str
        What the line is about (e.g. ``"bridge adsb sensor 7"``).
    logger : logging.Logger, optional
        Where the line goes (level WARNING); this module's logger by default.
    """

    def __init__(
        self, *, interval_ns: int, prefix: str, logger: logging.Logger | None = None
    ) -> None:
        if interval_ns < 0:
            raise ValueError(f"interval_ns must be >= 0, got {interval_ns}")
        self._interval_ns = interval_ns
        self._prefix = prefix
        self._logger = _LOG if logger is None else logger
        self._last_ns: int | None = None
        self._baseline: dict[TrackReason, int] = {}

    def report(self, counter: RejectionCounter, *, now_ns: int) -> str | None:
        """Log and return a line if one is due and anything new was rejected, else ``None``."""
        if self._last_ns is not None and now_ns - self._last_ns < self._interval_ns:
            return None
        totals = counter.totals()
        delta = {r: n - self._baseline.get(r, 0) for r, n in totals.items()}
        delta = {r: n for r, n in delta.items() if n > 0}
        if not delta:
            return None
        since = (
            "since start"
            if self._last_ns is None
            else f"in the last {(now_ns - self._last_ns) / 1e9:.1f} s"
        )
        parts = [
            f"{r.value} x{n} (last: {counter.last_detail(r)})" for r, n in sorted(delta.items())
        ]
        line = f"{self._prefix}: rejected {sum(delta.values())} inputs {since}: " + "; ".join(parts)
        self._logger.warning("%s", line)
        self._last_ns = now_ns
        self._baseline = totals
        return line


@dataclass(slots=True)
class ScanStats:
    """What a :class:`ScanTable` did with the tracks it was given (module rules 1-3)."""

    received: int = 0
    superseded: int = 0
    expired: int = 0
    published: int = 0


class ScanTable:
    """The latest track per track id of one sensor, and the scans made from them (rules 2-4).

    Parameters
    ----------
    max_age_ns : int
        Tracks whose ``t_valid_ns`` is older than this at scan time are dropped, ns.
    max_future_ns : int
        Tracks stamped further ahead of scan time than this are dropped, ns.
    rejections : RejectionCounter
        Where ``stale`` (out of order) and ``overflow`` are counted.
    max_tracks : int
        Most tracks in one scan.
    capacity : int
        Most track ids held between scans.
    """

    def __init__(
        self,
        *,
        max_age_ns: int,
        max_future_ns: int,
        rejections: RejectionCounter,
        max_tracks: int = MAX_TRACKS,
        capacity: int = 4 * MAX_TRACKS,
    ) -> None:
        if max_age_ns <= 0 or max_future_ns < 0:
            raise ValueError("max_age_ns must be > 0 and max_future_ns >= 0")
        if not 1 <= max_tracks <= MAX_TRACKS or capacity < max_tracks:
            raise ValueError(f"need 1 <= max_tracks <= {MAX_TRACKS} <= capacity")
        self._max_age_ns = max_age_ns
        self._max_future_ns = max_future_ns
        self._rejections = rejections
        self._max_tracks = max_tracks
        self._capacity = capacity
        self._tracks: dict[int, Track] = {}
        self._unpublished: set[int] = set()
        self.stats = ScanStats()

    def __len__(self) -> int:
        return len(self._tracks)

    def __contains__(self, track_id: object) -> bool:
        return track_id in self._tracks

    def get(self, track_id: int) -> Track | None:
        """The track held for ``track_id``."""
        return self._tracks.get(track_id)

    def put(self, track: Track) -> None:
        """Hold ``track`` as the latest of its id (rule 2).

        Raises
        ------
        InputRejected
            ``stale`` when the held track of that id is newer.
        """
        held = self._tracks.get(track.track_id)
        if held is not None and track.t_valid_ns < held.t_valid_ns:
            raise InputRejected(
                TrackReason.STALE,
                f"track {track.track_id}: older than the report already held "
                f"({(held.t_valid_ns - track.t_valid_ns) / 1e6:.0f} ms)",
            )
        self.stats.received += 1
        if held is None and len(self._tracks) >= self._capacity:
            oldest = min(self._tracks.values(), key=lambda t: (t.t_valid_ns, -t.track_id))
            self.pop(oldest.track_id)
            self._rejections.add(
                InputRejected(TrackReason.OVERFLOW, f"table full: track {oldest.track_id} evicted")
            )
        if track.track_id in self._unpublished:
            self.stats.superseded += 1
        self._tracks[track.track_id] = track
        self._unpublished.add(track.track_id)

    def pop(self, track_id: int) -> Track | None:
        """Forget ``track_id``; the track that was held."""
        self._unpublished.discard(track_id)
        return self._tracks.pop(track_id, None)

    def scan(self, *, now_ns: int) -> tuple[Track, ...]:
        """The fresh tracks at ``now_ns``, freshest ``max_tracks``, ordered by id (rules 2-4)."""
        for track_id, track in list(self._tracks.items()):
            age_ns = now_ns - track.t_valid_ns
            if age_ns > self._max_age_ns or -age_ns > self._max_future_ns:
                self.pop(track_id)
                self.stats.expired += 1
        fresh = sorted(self._tracks.values(), key=lambda t: (-t.t_valid_ns, t.track_id))
        if len(fresh) > self._max_tracks:
            dropped = len(fresh) - self._max_tracks
            self._rejections.add(
                InputRejected(
                    TrackReason.OVERFLOW,
                    f"{len(fresh)} fresh tracks, {self._max_tracks} per report",
                ),
                count=dropped,
            )
            fresh = fresh[: self._max_tracks]
        self._unpublished.clear()
        self.stats.published += len(fresh)
        return tuple(sorted(fresh, key=lambda t: t.track_id))
