"""The latest-value-per-key store between bus callbacks and the decision tick; times in UTC ns.

Rules
-----
1. ``put`` runs on a bus callback thread. It stores the payload bytes in a dict keyed by the
   sample's key and counts the arrival; it never decodes, never blocks on a tick's work, and
   never raises.
2. A sample replaced by a newer one on the same key before a tick took it is *superseded*.
   The last one superseded before a tick is kept beside the newest, for rule 5 only.
3. ``poll`` (the decision tick) takes every pending sample, and each becomes exactly one of
   *used* or *rejected* with a :class:`~swarm_ca.io.messages.Reason`. Hence, per key and in
   total, ``received == used + rejected + superseded + pending`` whenever :meth:`Inbox.stats`
   looks (it never sees a poll half done).
4. A sample is used when its key is in the scheme, it decodes and validates, its stamp is
   fresh at the tick (``check_time``) and it is not older than the message already held for
   that key. The newest used message per key is held and appears in every snapshot until it
   goes stale (counted *expired*, not rejected: it was used) or a newer one replaces it.
5. Two publishers on one key: a key's session nonce switching back to a nonce seen within
   ``duplicate_window_ns`` (A, B, A). A restarted publisher switches once (A, B) and is not
   reported. The second publisher's messages are still validated and used; the report is
   what tells an operator which ids are claimed twice. The session watch sees the superseded
   sample kept by rule 2 before the newest (decoded and validated, else ignored; it stays
   superseded): two publishers whose samples always reach a tick in the same order would
   otherwise only ever show the later one.
6. At most ``max_keys`` keys are tracked; arrivals on further keys are only counted as
   ``overflow``, so a flood of made-up ids cannot grow memory without bound.
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Final, Generic, cast

import msgspec

from swarm_ca.io.keys import BusKey, Category, parse_key, validate_name
from swarm_ca.io.messages import (
    AnyMessage,
    Command,
    Intent,
    M,
    Reason,
    Rejected,
    TimeLimits,
    TrackReport,
    VehicleState,
    check_time,
    decode,
    session_of,
)

_LOG: Final = logging.getLogger(__name__)
_SESSIONS_REMEMBERED: Final = 8


class Received(msgspec.Struct, Generic[M], frozen=True, kw_only=True):
    """A used message, with the key it came on and when this host received it (UTC ns)."""

    key: str
    message: M
    recv_ns: int


class Snapshot(msgspec.Struct, frozen=True, kw_only=True):
    """Every input a tick may use: the newest fresh message per key, by category and id.

    Attributes
    ----------
    now_ns : int
        The tick time the snapshot was taken at.
    states, tracks, intents, commands : dict of int to Received
        Keyed by vehicle id (sensor id for tracks).
    fresh : frozenset of str
        Keys whose message was newly used by this poll (the rest are held from before).
    """

    now_ns: int
    states: dict[int, Received[VehicleState]]
    tracks: dict[int, Received[TrackReport]]
    intents: dict[int, Received[Intent]]
    commands: dict[int, Received[Command]]
    fresh: frozenset[str]


class KeyStats(msgspec.Struct, frozen=True, kw_only=True):
    """Counters of one key (rule 3), plus the last rejection's reason and detail."""

    received: int
    used: int
    superseded: int
    pending: int
    expired: int
    rejected: dict[Reason, int]
    last_rejection: tuple[Reason, str] | None

    @property
    def rejected_total(self) -> int:
        """Samples of this key rejected, for any reason."""
        return sum(self.rejected.values())


class DuplicatePublisher(msgspec.Struct, frozen=True, kw_only=True):
    """A key on which more than one live session was seen (rule 5)."""

    key: str
    category: Category
    entity_id: int
    sender_ids: tuple[int, ...]
    sessions: tuple[int, ...]
    detections: int


class InboxStats(msgspec.Struct, frozen=True, kw_only=True):
    """A consistent copy of every counter (rule 3)."""

    keys: dict[str, KeyStats]
    duplicates: dict[str, DuplicatePublisher]
    overflow: int

    @property
    def received(self) -> int:
        """Samples received on tracked keys."""
        return sum(k.received for k in self.keys.values())

    @property
    def used(self) -> int:
        """Samples used."""
        return sum(k.used for k in self.keys.values())

    @property
    def superseded(self) -> int:
        """Samples replaced before a tick took them."""
        return sum(k.superseded for k in self.keys.values())

    @property
    def pending(self) -> int:
        """Samples waiting for the next tick (at most one per key)."""
        return sum(k.pending for k in self.keys.values())

    @property
    def rejected(self) -> dict[Reason, int]:
        """Samples rejected, by reason."""
        total: Counter[Reason] = Counter()
        for k in self.keys.values():
            total.update(k.rejected)
        return dict(total)

    @property
    def rejected_total(self) -> int:
        """Samples rejected, for any reason."""
        return sum(k.rejected_total for k in self.keys.values())


@dataclass(slots=True)
class _Pending:
    payload: bytes
    recv_ns: int
    displaced: tuple[bytes, int] | None = None
    """The sample this one superseded (payload, receive time), for the session watch."""


@dataclass(slots=True)
class _Counts:
    received: int = 0
    used: int = 0
    superseded: int = 0
    expired: int = 0
    rejected: Counter[Reason] = field(default_factory=Counter)
    last_rejection: tuple[Reason, str] | None = None


@dataclass(slots=True)
class _Sessions:
    current: int
    last_seen_ns: dict[int, int]
    sender_ids: set[int]
    detections: int = 0


class Inbox:
    """The latest-value-per-key store of one fleet (module rules 1-6).

    Parameters
    ----------
    fleet : str
        Keys of other fleets are rejected as ``bad_key``.
    limits : TimeLimits
        Freshness limits applied at every poll.
    duplicate_window_ns : int
        How long a session nonce is remembered for duplicate detection (rule 5).
    max_keys : int
        Most keys tracked (rule 6).
    """

    def __init__(
        self,
        *,
        fleet: str,
        limits: TimeLimits | None = None,
        duplicate_window_ns: int = 5_000_000_000,
        max_keys: int = 4_096,
    ) -> None:
        self._fleet = validate_name(fleet)
        self._limits = TimeLimits() if limits is None else limits
        self._duplicate_window_ns = duplicate_window_ns
        self._max_keys = max_keys
        # _lock guards what put() touches; _tick_lock makes a poll atomic for stats().
        self._lock = threading.Lock()
        self._tick_lock = threading.Lock()
        self._pending: dict[str, _Pending] = {}
        self._counts: dict[str, _Counts] = {}
        self._overflow = 0
        # Tick side only (under _tick_lock).
        self._parsed: dict[str, BusKey | None] = {}
        self._held: dict[str, Received[AnyMessage]] = {}
        self._sessions: dict[str, _Sessions] = {}

    @property
    def fleet(self) -> str:
        """The fleet whose keys this inbox accepts."""
        return self._fleet

    def put(self, key: str, payload: bytes, *, recv_ns: int) -> None:
        """Store one sample's bytes (rule 1); called from a bus callback thread."""
        with self._lock:
            counts = self._counts.get(key)
            if counts is None:
                if len(self._counts) >= self._max_keys:
                    self._overflow += 1
                    return
                counts = self._counts[key] = _Counts()
            counts.received += 1
            before = self._pending.get(key)
            if before is None:
                self._pending[key] = _Pending(payload, recv_ns)
            else:
                counts.superseded += 1
                self._pending[key] = _Pending(payload, recv_ns, (before.payload, before.recv_ns))

    def poll(self, *, now_ns: int) -> Snapshot:
        """Take every pending sample, decode and account for each, and return the snapshot."""
        with self._tick_lock:
            with self._lock:
                taken, self._pending = self._pending, {}
            outcomes: list[tuple[str, Rejected | None]] = []
            for key, sample in taken.items():
                try:
                    self._accept(key, sample, now_ns=now_ns)
                except Rejected as rejected:
                    outcomes.append((key, rejected))
                except Exception as err:
                    # decode() raises nothing but Rejected (fuzzed in the tests); should that
                    # ever break, the sample is still accounted for and the tick goes on.
                    _LOG.exception("unexpected error on %s", key)
                    outcomes.append((key, Rejected(Reason.MALFORMED, f"unexpected {err!r}")))
                else:
                    outcomes.append((key, None))
            expired = self._expire(now_ns=now_ns)
            with self._lock:
                for key, outcome in outcomes:
                    counts = self._counts[key]
                    if outcome is None:
                        counts.used += 1
                    else:
                        counts.rejected[outcome.reason] += 1
                        counts.last_rejection = (outcome.reason, outcome.detail)
                for key in expired:
                    self._counts[key].expired += 1
            used = frozenset(key for key, outcome in outcomes if outcome is None)
            return self._snapshot(now_ns=now_ns, fresh=used)

    def stats(self) -> InboxStats:
        """A consistent copy of every counter; callable from any thread."""
        with self._tick_lock, self._lock:
            keys = {
                key: KeyStats(
                    received=c.received,
                    used=c.used,
                    superseded=c.superseded,
                    pending=1 if key in self._pending else 0,
                    expired=c.expired,
                    rejected=dict(c.rejected),
                    last_rejection=c.last_rejection,
                )
                for key, c in self._counts.items()
            }
            duplicates = {}
            for key, s in self._sessions.items():
                parsed = self._parsed.get(key)
                if s.detections and parsed is not None:
                    duplicates[key] = DuplicatePublisher(
                        key=key,
                        category=parsed.category,
                        entity_id=parsed.entity_id,
                        sender_ids=tuple(sorted(s.sender_ids)),
                        sessions=tuple(sorted(s.last_seen_ns)),
                        detections=s.detections,
                    )
            return InboxStats(keys=keys, duplicates=duplicates, overflow=self._overflow)

    # ------------------------------------------------------------------------------ tick side

    def _parse(self, key: str) -> BusKey | None:
        if key not in self._parsed:
            self._parsed[key] = parse_key(key, fleet=self._fleet)
        return self._parsed[key]

    def _accept(self, key: str, sample: _Pending, *, now_ns: int) -> None:
        parsed = self._parse(key)
        if parsed is None or parsed.category is Category.ALIVE:
            raise Rejected(Reason.BAD_KEY, f"{key!r} is not a data key of fleet {self._fleet!r}")
        message = decode(sample.payload, category=parsed.category, key_id=parsed.entity_id)
        if sample.displaced is not None:
            payload, recv_ns = sample.displaced
            # The usual case, one publisher faster than the tick, costs a header read only.
            if session_of(payload) not in (None, message.session):
                try:
                    earlier = decode(payload, category=parsed.category, key_id=parsed.entity_id)
                except Rejected:
                    pass
                else:
                    self._watch_sessions(key, earlier, recv_ns=recv_ns)
        self._watch_sessions(key, message, recv_ns=sample.recv_ns)
        check_time(message, now_ns=now_ns, limits=self._limits)
        held = self._held.get(key)
        if held is not None and message.stamp_ns < held.message.stamp_ns:
            raise Rejected(Reason.STALE, "older than the message already held for this key")
        self._held[key] = Received(key=key, message=message, recv_ns=sample.recv_ns)

    def _watch_sessions(self, key: str, message: AnyMessage, *, recv_ns: int) -> None:
        nonce = message.session
        sessions = self._sessions.get(key)
        if sessions is None:
            self._sessions[key] = _Sessions(
                current=nonce, last_seen_ns={nonce: recv_ns}, sender_ids={message.sender_id}
            )
            return
        window_start_ns = recv_ns - self._duplicate_window_ns
        for old, seen_ns in list(sessions.last_seen_ns.items()):
            if seen_ns < window_start_ns:
                del sessions.last_seen_ns[old]
        if nonce != sessions.current:
            # A, B, A: the nonce we switch back to is still live, so two publishers are.
            if nonce in sessions.last_seen_ns:
                sessions.detections += 1
                sessions.sender_ids.add(message.sender_id)
            else:
                sessions.sender_ids = {message.sender_id}
            sessions.current = nonce
        sessions.last_seen_ns[nonce] = recv_ns
        while len(sessions.last_seen_ns) > _SESSIONS_REMEMBERED:
            oldest = min(sessions.last_seen_ns, key=sessions.last_seen_ns.__getitem__)
            del sessions.last_seen_ns[oldest]

    def _expire(self, *, now_ns: int) -> list[str]:
        expired = []
        for key, held in self._held.items():
            try:
                check_time(held.message, now_ns=now_ns, limits=self._limits)
            except Rejected:
                expired.append(key)
        for key in expired:
            del self._held[key]
        return expired

    def _snapshot(self, *, now_ns: int, fresh: frozenset[str]) -> Snapshot:
        states: dict[int, Received[VehicleState]] = {}
        tracks: dict[int, Received[TrackReport]] = {}
        intents: dict[int, Received[Intent]] = {}
        commands: dict[int, Received[Command]] = {}
        for held in self._held.values():
            # The casts only restate what the match just established about held.message.
            match held.message:
                case VehicleState(vehicle_id=vehicle_id):
                    states[vehicle_id] = cast(Received[VehicleState], held)
                case TrackReport(sensor_id=sensor_id):
                    tracks[sensor_id] = cast(Received[TrackReport], held)
                case Intent(vehicle_id=vehicle_id):
                    intents[vehicle_id] = cast(Received[Intent], held)
                case Command(vehicle_id=vehicle_id):
                    commands[vehicle_id] = cast(Received[Command], held)
        return Snapshot(
            now_ns=now_ns,
            states=states,
            tracks=tracks,
            intents=intents,
            commands=commands,
            fresh=fresh,
        )


class RejectionReporter:
    """Logs at most one summary line per ``interval_ns`` of what was rejected since the last one.

    Time is an argument (``now_ns``), so tests drive it in virtual time.

    Parameters
    ----------
    interval_ns : int
        Least time between two summary lines.
    logger : logging.Logger, optional
        Where the line goes (level WARNING); this module's logger by default.
    max_keys_listed : int
        Keys named in one line, the most rejected first.
    """

    def __init__(
        self,
        *,
        interval_ns: int = 10_000_000_000,
        logger: logging.Logger | None = None,
        max_keys_listed: int = 5,
    ) -> None:
        self._interval_ns = interval_ns
        self._logger = _LOG if logger is None else logger
        self._max_keys_listed = max_keys_listed
        self._last_report_ns: int | None = None
        self._baseline: InboxStats | None = None

    def report(self, stats: InboxStats, *, now_ns: int) -> str | None:
        """Log and return a summary if one is due and anything new was rejected, else ``None``."""
        if self._last_report_ns is not None and now_ns - self._last_report_ns < self._interval_ns:
            return None
        line = self._summary(stats, now_ns=now_ns)
        if line is None:
            return None
        self._logger.warning("%s", line)
        self._last_report_ns = now_ns
        self._baseline = stats
        return line

    def _summary(self, stats: InboxStats, *, now_ns: int) -> str | None:
        base = self._baseline
        per_key: list[tuple[int, str]] = []
        by_reason: Counter[Reason] = Counter()
        for key, counts in stats.keys.items():
            before = base.keys.get(key) if base is not None else None
            delta = Counter(counts.rejected)
            if before is not None:
                delta.subtract(before.rejected)
            delta = +delta
            if not delta:
                continue
            by_reason.update(delta)
            reasons = ", ".join(f"{r.value} x{n}" for r, n in sorted(delta.items()))
            last = counts.last_rejection
            detail = f" (last: {last[1]})" if last is not None else ""
            per_key.append((sum(delta.values()), f"{key}: {reasons}{detail}"))
        new_duplicates = [
            d
            for key, d in sorted(stats.duplicates.items())
            if base is None
            or key not in base.duplicates
            or base.duplicates[key].detections < d.detections
        ]
        overflow = stats.overflow - (base.overflow if base is not None else 0)
        if not per_key and not new_duplicates and overflow == 0:
            return None
        since = (
            "since start"
            if self._last_report_ns is None
            else f"in the last {(now_ns - self._last_report_ns) / 1e9:.1f} s"
        )
        parts = []
        if per_key:
            per_key.sort(key=lambda item: (-item[0], item[1]))
            listed = [text for _, text in per_key[: self._max_keys_listed]]
            if len(per_key) > self._max_keys_listed:
                listed.append(f"+{len(per_key) - self._max_keys_listed} more keys")
            totals = ", ".join(f"{r.value}={n}" for r, n in sorted(by_reason.items()))
            parts.append(f"rejected {sum(by_reason.values())} ({totals}): " + "; ".join(listed))
        if new_duplicates:
            named = ", ".join(
                f"{d.key} (sender ids {list(d.sender_ids)}, {len(d.sessions)} sessions)"
                for d in new_duplicates
            )
            parts.append(f"two publishers on one id: {named}")
        if overflow:
            parts.append(f"{overflow} samples on keys beyond the key limit")
        return f"bus inputs {since}: " + " | ".join(parts)


class CountsReporter:
    """Like :class:`RejectionReporter` for inputs that do not come from the bus.

    ``report`` takes counters per reason (an autopilot link's rejected messages, an own report
    that failed validation) and logs at most one WARNING line per ``interval_ns`` naming what
    grew since the last line. Time is an argument.
    """

    def __init__(
        self, what: str, *, interval_ns: int = 10_000_000_000, logger: logging.Logger | None = None
    ) -> None:
        self._what = what
        self._interval_ns = interval_ns
        self._logger = _LOG if logger is None else logger
        self._last_report_ns: int | None = None
        self._baseline: dict[str, int] = {}

    def report(self, counts: Mapping[str, int], *, now_ns: int) -> str | None:
        """Log and return a line if one is due and any count grew, else ``None``."""
        if self._last_report_ns is not None and now_ns - self._last_report_ns < self._interval_ns:
            return None
        grown = {
            k: n - self._baseline.get(k, 0)
            for k, n in counts.items()
            if n > self._baseline.get(k, 0)
        }
        if not grown:
            return None
        since = (
            "since start"
            if self._last_report_ns is None
            else f"in the last {(now_ns - self._last_report_ns) / 1e9:.1f} s"
        )
        listed = ", ".join(f"{k} x{n}" for k, n in sorted(grown.items()))
        line = f"{self._what} rejected {since}: {listed}"
        self._logger.warning("%s", line)
        self._last_report_ns = now_ns
        self._baseline = dict(counts)
        return line
