"""Operator events from successive frames and bus facts: conflicts, modes, failover, rejections.

Time is an argument (``now_ns``, UTC ns), nothing is read from a clock and nothing is printed:
:meth:`EventTracker.update` returns the events and the caller decides where they go (the
operator view's text log, the process log).

Rules
-----
1. An event is a fact that changed: a state that persists is not reported again, so one
   encounter gives one start and one end whatever the frame rate.
2. A conflict is an unordered pair: two aircraft are one conflict whether one or both list the
   other; an aircraft and a track are another, the track named by the id it is given as
   (stable across frames only if the caller's track ids are). A conflict starts on the first
   frame it is listed and ends once it has gone unlisted for ``conflict_end_hold_s``, so a pair
   that flickers at a cone's edge is one conflict.
3. ``modes`` names every vehicle with a fresh state: a vehicle joins with its first report, is
   lost when it is no longer reported (and then forgotten entirely, rule 4 included), and a
   change of mode is reported with both modes.
4. Avoidance (``VehicleState.in_avoidance``) and following the ground station
   (``Intent.following_gcs``) are reported on change only, never at first sight, so a watcher
   started mid-flight reports no transition that did not happen. A vehicle missing from the
   mapping is forgotten: its next report is again a first sight. Falling back from the ground
   station's commands to the agent's own avoidance (failover) is a warning.
5. Presence: every member that appears or disappears, with its role; the loss of a ground
   station or of an agent is a warning.
6. Rejected inputs: at most one summary per ``rejection_interval_s`` of what was rejected since
   the previous summary (per key and reason, duplicate publishers, key overflow), by
   :class:`~swarm_ca.io.inbox.RejectionReporter`; a warning.
7. An input given as ``None`` was not observed this frame: its state is kept and nothing about
   it is reported.
8. The events of one update come in this order: presence, vehicles (joined, mode, avoidance,
   failover, lost; by id), conflicts (starts, then ends; by pair), rejections.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Final

from swarm_ca.io.bus import Member
from swarm_ca.io.inbox import InboxStats, RejectionReporter

INFO: Final = "INFO"
WARN: Final = "WARN"

AIRCRAFT_KIND: Final = 0
TRACK_KIND: Final = 1

_WARN_ROLES: Final = frozenset({"gcs", "agent"})

ConflictRow = tuple[int, int | str, int]
"""(vehicle id, partner, partner kind): kind 0 a fleet aircraft (its id), 1 a sensor track (an
id or a label such as ``"T100/3"``)."""
PairKey = tuple[int, int, int | str]

_Emit = Callable[[str, str], None]


@dataclass(frozen=True, slots=True)
class Event:
    """One operator event: when (UTC ns), how serious (``"INFO"`` or ``"WARN"``), what."""

    stamp_ns: int
    level: str
    text: str


@dataclass(slots=True)
class _Conflict:
    start_ns: int
    last_seen_ns: int


def _pair_key(vehicle_id: int, partner: int | str, kind: int) -> PairKey:
    """The unordered pair of a conflict row (rule 2): (kind, first id, second id or label)."""
    if kind == AIRCRAFT_KIND:
        low, high = sorted((int(vehicle_id), int(partner)))
        return (AIRCRAFT_KIND, low, high)
    return (TRACK_KIND, int(vehicle_id), partner)


def _pair_order(key: PairKey) -> tuple[int, int, int, int, str]:
    """Sorting key of pairs: by kind and ids, track ids before track labels."""
    kind, a, b = key
    return (kind, a, 1, 0, b) if isinstance(b, str) else (kind, a, 0, b, "")


def _pair_text(key: PairKey) -> str:
    kind, a, b = key
    other = f"vehicle {b}" if kind == AIRCRAFT_KIND else f"track {b}"
    return f"vehicle {a} and {other}"


def _quiet_logger() -> logging.Logger:
    """A logger outside the logging tree that drops everything (the events are the output)."""
    quiet = logging.Logger("swarm_ca.gcs.events")
    quiet.addHandler(logging.NullHandler())
    return quiet


class EventTracker:
    """Turns successive frames into operator events (module rules 1-8).

    Parameters
    ----------
    conflict_end_hold_s : float
        How long a conflict must go unlisted before it ends (rule 2), seconds, ``>= 0``.
    rejection_interval_s : float
        Least time between two rejection summaries (rule 6), seconds.
    logger : logging.Logger, optional
        Where the rejection reporter also logs its summary; by default nowhere.
    """

    def __init__(
        self,
        *,
        conflict_end_hold_s: float = 1.0,
        rejection_interval_s: float = 10.0,
        logger: logging.Logger | None = None,
    ) -> None:
        if not math.isfinite(conflict_end_hold_s) or conflict_end_hold_s < 0.0:
            raise ValueError(f"conflict_end_hold_s must be >= 0, got {conflict_end_hold_s}")
        self._hold_ns = int(conflict_end_hold_s * 1e9)
        self._conflicts: dict[PairKey, _Conflict] = {}
        self._modes: dict[int, str] = {}
        self._avoiding: dict[int, bool] = {}
        self._following: dict[int, bool] = {}
        self._members: set[Member] | None = None
        self._rejections = RejectionReporter(
            interval_ns=int(rejection_interval_s * 1e9),
            logger=_quiet_logger() if logger is None else logger,
        )

    @property
    def active_conflicts(self) -> frozenset[PairKey]:
        """The conflicts started and not yet ended, as (kind, first id, second id or label)."""
        return frozenset(self._conflicts)

    def update(
        self,
        now_ns: int,
        *,
        conflicts: Iterable[ConflictRow] | None = None,
        modes: Mapping[int, str] | None = None,
        in_avoidance: Mapping[int, bool] | None = None,
        following_gcs: Mapping[int, bool] | None = None,
        presence: Iterable[Member] | None = None,
        inbox_stats: InboxStats | None = None,
    ) -> list[Event]:
        """The events of one frame at ``now_ns``; every input is optional (rule 7).

        Parameters
        ----------
        now_ns : int
            The frame's time, UTC ns; non-decreasing from call to call.
        conflicts : iterable of (vehicle id, partner, partner kind), optional
            Every conflict listed this frame (rule 2).
        modes : mapping of vehicle id to str, optional
            The autopilot mode of every vehicle with a fresh state (rule 3).
        in_avoidance : mapping of vehicle id to bool, optional
            Whether each vehicle is flying an avoidance manoeuvre (rule 4).
        following_gcs : mapping of vehicle id to bool, optional
            Whether each agent flies the ground station's commands (rule 4).
        presence : iterable of Member, optional
            The members whose liveliness token is seen (rule 5).
        inbox_stats : InboxStats, optional
            The inbox's counters (rule 6).
        """
        events: list[Event] = []

        def emit(level: str, text: str) -> None:
            events.append(Event(now_ns, level, text))

        if presence is not None:
            self._presence(set(presence), emit)
        if modes is not None:
            self._vehicle_modes(modes, emit)
        if in_avoidance is not None:
            self._avoiding = self._transitions(
                self._avoiding,
                in_avoidance,
                emit,
                on=(INFO, "vehicle {} entered avoidance"),
                off=(INFO, "vehicle {} left avoidance"),
            )
        if following_gcs is not None:
            self._following = self._transitions(
                self._following,
                following_gcs,
                emit,
                on=(INFO, "vehicle {} now flies the ground station's commands"),
                off=(WARN, "vehicle {} fell back to its own avoidance (ground station not used)"),
            )
        if modes is not None:
            for vid in sorted(set(self._modes) - set(modes)):
                emit(WARN, f"vehicle {vid} lost (no fresh state)")
                del self._modes[vid]
                self._avoiding.pop(vid, None)
                self._following.pop(vid, None)
        if conflicts is not None:
            self._conflict_rows(now_ns, conflicts, emit)
        if inbox_stats is not None:
            line = self._rejections.report(inbox_stats, now_ns=now_ns)
            if line is not None:
                emit(WARN, line)
        return events

    def _presence(self, members: set[Member], emit: _Emit) -> None:
        before = set() if self._members is None else self._members
        for m in sorted(members - before, key=_member_order):
            emit(INFO, f"{m.role} {m.entity_id} present")
        for m in sorted(before - members, key=_member_order):
            level = WARN if m.role in _WARN_ROLES else INFO
            emit(level, f"{m.role} {m.entity_id} gone (liveliness lost)")
        self._members = members

    def _vehicle_modes(self, modes: Mapping[int, str], emit: _Emit) -> None:
        for vid in sorted(modes):
            mode = modes[vid]
            old = self._modes.get(vid)
            if old is None:
                emit(INFO, f"vehicle {vid} joined (mode {mode or '?'})")
            elif old != mode:
                emit(INFO, f"vehicle {vid} mode {old or '?'} -> {mode or '?'}")
            self._modes[vid] = mode

    @staticmethod
    def _transitions(
        before: dict[int, bool],
        now: Mapping[int, bool],
        emit: _Emit,
        *,
        on: tuple[str, str],
        off: tuple[str, str],
    ) -> dict[int, bool]:
        for vid in sorted(now):
            old = before.get(vid)
            value = bool(now[vid])
            if old is not None and old != value:
                level, text = on if value else off
                emit(level, text.format(vid))
        return {vid: bool(v) for vid, v in now.items()}

    def _conflict_rows(self, now_ns: int, rows: Iterable[ConflictRow], emit: _Emit) -> None:
        listed = {_pair_key(a, b, int(k)) for a, b, k in rows}
        for key in sorted(listed, key=_pair_order):
            held = self._conflicts.get(key)
            if held is None:
                self._conflicts[key] = _Conflict(start_ns=now_ns, last_seen_ns=now_ns)
                emit(WARN, f"conflict: {_pair_text(key)}")
            else:
                held.last_seen_ns = now_ns
        for key in sorted(set(self._conflicts) - listed, key=_pair_order):
            held = self._conflicts[key]
            if now_ns - held.last_seen_ns >= self._hold_ns:
                lasted_s = (held.last_seen_ns - held.start_ns) * 1e-9
                emit(INFO, f"conflict over: {_pair_text(key)} (lasted {lasted_s:.1f} s)")
                del self._conflicts[key]


def _member_order(m: Member) -> tuple[str, int]:
    return (m.role, m.entity_id)
