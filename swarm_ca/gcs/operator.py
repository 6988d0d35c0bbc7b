"""The ground station's operator view: each tick's picture and events to :class:`OperatorView`.

Rules
-----
1. Frames go to the view at ``view.rate_hz`` at most (every k-th tick); events are never
   decimated: the core's events of every tick (conflicts, origin, non-finite commands) and the
   :class:`~swarm_ca.gcs.events.EventTracker`'s (conflict start and end per pair, mode changes,
   failover between an agent and the ground station, presence, rejected inputs).
2. Cone bounds are drawn for aircraft in conflict, computed by the core's display helper from
   the memory the tick's step started from, so they are the cones that step used.
3. The view never stops the ground station: an error while logging is reported once and the
   view is closed.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable

import numpy as np

from swarm_ca.core import AvoidanceParams
from swarm_ca.core.display import active_cone_bounds
from swarm_ca.gcs.config import ViewConfig
from swarm_ca.gcs.events import EventTracker
from swarm_ca.gcs.tick import GcsTickOutput
from swarm_ca.gcs.view import OperatorView, commands_of, conflicts_of, track_labels
from swarm_ca.io.bus import Member
from swarm_ca.io.inbox import InboxStats

_LOG = logging.getLogger("swarm_ca.gcs")


class GcsView:
    """What the ground station shows (module rules); ``update`` once per tick."""

    def __init__(self, config: ViewConfig, *, rate_hz: float, params: AvoidanceParams) -> None:
        self.view: OperatorView | None = OperatorView.open(
            web_port=config.web_port, save_path=config.save
        )
        if self.view.url is not None:
            _LOG.info("operator view: %s", self.view.url)
        self.params = params
        self.every = max(round(rate_hz / config.rate_hz), 1)
        self.tracker = EventTracker()
        self.ticks = 0

    def update(
        self,
        out: GcsTickOutput,
        *,
        presence: Callable[[], Iterable[Member]],
        stats: Callable[[], InboxStats],
    ) -> None:
        """Log one tick (rules 1-3); ``presence`` and ``stats`` are asked for on frame ticks."""
        view = self.view
        if view is None:
            return
        try:
            for text in out.events:
                view.event(out.now_ns, text)
            self.ticks += 1
            if (self.ticks - 1) % self.every or out.decision is None:
                return
            self._frame(view, out, presence=presence, stats=stats)
        except Exception:
            _LOG.exception("operator view failed; closing it (the ground station runs on)")
            self.close()

    def _frame(
        self,
        view: OperatorView,
        out: GcsTickOutput,
        *,
        presence: Callable[[], Iterable[Member]],
        stats: Callable[[], InboxStats],
    ) -> None:
        decision = out.decision
        assert decision is not None
        conflict_ids = decision.ids[decision.in_conflict]
        cones = None
        if conflict_ids.shape[0] and out.memory_in is not None:
            flags = {int(v): out.memory_in.get(int(v)).flags for v in conflict_ids}
            cones = active_cone_bounds(
                out.snapshot, np.sort(conflict_ids), flags=flags, params=self.params
            )
        modes = {vid: r.message.mode for vid, r in out.bus.states.items()}
        for vid, c in out.commands.items():
            if c.bridged:
                modes.setdefault(vid, "bridged")
        in_avoidance = {vid: r.message.in_avoidance for vid, r in out.bus.states.items()}
        for vid, c in out.commands.items():
            if c.bridged:
                in_avoidance[vid] = c.want_avoidance
        following = {vid: r.message.following_gcs for vid, r in out.bus.intents.items()}
        conflicts = conflicts_of(decision)
        view.log_frame(
            out.now_ns,
            snapshot=out.snapshot,
            in_avoidance=in_avoidance,
            conflicts=conflicts,
            cone_bounds=cones,
            commands=commands_of(decision),
            modes=modes,
            track_labels=track_labels(out.table),
        )
        for event in self.tracker.update(
            out.now_ns,
            conflicts=conflicts,
            modes=modes,
            in_avoidance=in_avoidance,
            following_gcs=following,
            presence=presence(),
            inbox_stats=stats(),
        ):
            view.event(event.stamp_ns, event.text, level=event.level)

    def close(self) -> None:
        """Flush and close the view (idempotent)."""
        if self.view is not None:
            self.view.close()
            self.view = None
