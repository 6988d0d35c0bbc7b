"""``swarm-ca view``: watch a fleet's bus and show it to an operator (rerun web viewer and/or .rrd).

The watcher only listens: it subscribes to every state, track, intent and command of the fleet
through one :class:`~swarm_ca.io.inbox.Inbox`, holds no liveliness token and publishes nothing.
Positions are in the local ENU frame about ``--origin`` (by default the first state heard);
times are the host's UTC clock.

Rules of a frame (:meth:`Watcher.step`):

1. The snapshot is every fresh state and track propagated to the frame time
   (:func:`swarm_ca.io.world.build_snapshot`), as an agent or the ground station builds it.
2. A vehicle is shown in conflict when its fresh ``Intent`` or ``Command`` says so; its active
   cone bounds and conflict partners are then evaluated from the watcher's snapshot with the
   flags that message carries (:func:`swarm_ca.core.display.active_cone_bounds`). The
   partners an agent names in its ``Intent`` are drawn too (fleet vehicles only: an agent's
   track ids are its own).
3. Commands are plotted from the ground station's fresh ``Command`` messages; an agent flying
   its own avoidance publishes no command, so it has no command series.
4. Events (conflicts, modes, avoidance, failover, presence, rejected inputs) go to the view's
   text log and to this process's log.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from swarm_ca.core import AvoidanceFlags, AvoidanceParams, Snapshot, Traffic
from swarm_ca.core.display import ActiveCones, active_cone_bounds
from swarm_ca.gcs.events import WARN, EventTracker
from swarm_ca.gcs.view import (
    CommandSample,
    OperatorView,
    ViewOptions,
    conflicts_of_cones,
    track_labels,
)
from swarm_ca.io.bus import Bus, ZenohBus
from swarm_ca.io.inbox import Inbox
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Command, Intent, TimeLimits
from swarm_ca.io.shell_config import add_bus_options, bus_from, bus_table, origin_option
from swarm_ca.io.world import Origin, TrackPolicy, build_snapshot

_LOG = logging.getLogger("swarm_ca.gcs.view")


@dataclass(frozen=True, slots=True)
class FrameSummary:
    """What one watcher frame showed."""

    now_ns: int
    aircraft: int
    tracks: int
    in_conflict: tuple[int, ...]
    events: int


class Watcher:
    """A passive fleet watcher: bus inbox -> snapshot -> operator view (module rules 1-4).

    Parameters
    ----------
    bus : Bus
        The fleet's bus; the watcher subscribes to it at once.
    view : OperatorView
        Where frames and events go.
    origin : Origin, optional
        The local frame's origin; the first state heard (lowest id) by default.
    params : AvoidanceParams
        Protected volume and the parameters the cones are evaluated with.
    max_age_s : float
        Inputs older than this are not shown (as the agents' ``max_age_s``).
    policy : TrackPolicy
        How tracks are widened and de-duplicated.
    """

    def __init__(
        self,
        bus: Bus,
        view: OperatorView,
        *,
        origin: Origin | None = None,
        params: AvoidanceParams | None = None,
        max_age_s: float = 1.5,
        policy: TrackPolicy | None = None,
    ) -> None:
        self.bus = bus
        self.view = view
        self.origin = origin
        self.params = AvoidanceParams() if params is None else params
        self.max_age_s = max_age_s
        self.policy = TrackPolicy() if policy is None else policy
        self.inbox = Inbox(fleet=bus.fleet, limits=TimeLimits(max_age_ns=int(max_age_s * 1e9)))
        self.events = EventTracker()
        for category in (Category.STATE, Category.TRACK, Category.INTENT, Category.CMD):
            bus.subscribe(self.inbox, category=category)

    def step(self, now_ns: int) -> FrameSummary:
        """Take the bus inputs, log one frame and its events at ``now_ns`` (UTC ns)."""
        taken = self.inbox.poll(now_ns=now_ns)
        states = {vid: r.message for vid, r in taken.states.items()}
        reports = {sid: r.message for sid, r in taken.tracks.items()}
        if self.origin is None and states:
            first = states[min(states)]
            self.origin = Origin(first.lat_deg, first.lon_deg, first.alt_msl_m)
            _LOG.info(
                "origin set to vehicle %d's position %.6f, %.6f, %.1f m",
                first.vehicle_id,
                first.lat_deg,
                first.lon_deg,
                first.alt_msl_m,
            )
        labels: list[str] = []
        if self.origin is None:
            snapshot = Snapshot.of(Traffic.empty())
        else:
            snapshot, table = build_snapshot(
                states,
                reports,
                now_ns=now_ns,
                origin=self.origin,
                max_age_s=self.max_age_s,
                r_lat_m=self.params.r_lat_m,
                vo_m=self.params.vo_m,
                policy=self.policy,
            )
            labels = track_labels(table)
        present = {int(v) for v in snapshot.aircraft.ids}
        intents = {vid: r.message for vid, r in taken.intents.items() if vid in present}
        commands = {vid: r.message for vid, r in taken.commands.items() if vid in present}
        flags = _conflict_flags(intents, commands)
        cones = active_cone_bounds(snapshot, flags, flags=flags, params=self.params)
        rows = _conflict_rows(intents, cones, present)
        in_avoidance = {vid: states[vid].in_avoidance for vid in present}
        modes = {vid: states[vid].mode for vid in present}
        self.view.log_frame(
            now_ns,
            snapshot=snapshot,
            in_avoidance=in_avoidance,
            conflicts=rows,
            cone_bounds=cones,
            commands={
                vid: CommandSample(c.course_rate_radps, c.fpa_rate_radps, c.speed_cmd_mps)
                for vid, c in commands.items()
            },
            modes=modes,
            track_labels=labels,
        )
        named_rows = [(a, b if kind == 0 else _track_name(labels, b), kind) for a, b, kind in rows]
        events = self.events.update(
            now_ns,
            conflicts=named_rows,
            modes=modes,
            in_avoidance=in_avoidance,
            following_gcs={vid: i.following_gcs for vid, i in intents.items()},
            presence=self.bus.presence(),
            inbox_stats=self.inbox.stats(),
        )
        for e in events:
            self.view.event(e.stamp_ns, e.text, level=e.level)
            _LOG.log(logging.WARNING if e.level == WARN else logging.INFO, "%s", e.text)
        return FrameSummary(
            now_ns=now_ns,
            aircraft=len(snapshot.aircraft),
            tracks=len(snapshot.tracks),
            in_conflict=tuple(sorted(flags)),
            events=len(events),
        )


def _conflict_flags(
    intents: dict[int, Intent], commands: dict[int, Command]
) -> dict[int, AvoidanceFlags]:
    """The flags of every vehicle whose Intent or Command says it is in conflict (rule 2)."""
    out: dict[int, AvoidanceFlags] = {}
    for vid, c in commands.items():
        if c.in_conflict:
            out[vid] = AvoidanceFlags(
                c.violation, c.evasion_h, c.evasion_v, c.bound_h, c.bound_v, c.sense
            )
    # An agent's own Intent wins over the ground station's Command: it says what flies.
    for vid, i in intents.items():
        if i.in_conflict:
            out[vid] = AvoidanceFlags(
                i.violation, i.evasion_h, i.evasion_v, i.bound_h, i.bound_v, i.sense
            )
    return out


def _conflict_rows(
    intents: dict[int, Intent], cones: ActiveCones, present: set[int]
) -> list[tuple[int, int, int]]:
    rows = set(conflicts_of_cones(cones))
    for vid, intent in intents.items():
        if intent.in_conflict:
            rows.update(
                (vid, other, 0) for other in intent.conflict_vehicle_ids if other in present
            )
    return sorted(rows)


def _track_name(labels: list[str], core_id: int) -> str:
    return labels[core_id - 1] if 1 <= core_id <= len(labels) else f"T{core_id}"


# ------------------------------------------------------------------------------------ process
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swarm-ca view",
        description="Watch a fleet's bus and show every aircraft, its trail, the conflicts, the "
        "active cone bounds and the commands in the rerun viewer (a web viewer on 127.0.0.1 "
        "and/or a .rrd file); events go to a text log.",
    )
    p.add_argument("--fleet", required=True, help="fleet name (the bus key segment)")
    add_bus_options(p)
    p.add_argument("--origin", help="local frame origin LAT,LON[,ALT_M] (default: first state)")
    p.add_argument("--rate-hz", type=float, default=5.0, help="frames per second (default 5)")
    p.add_argument("--web-port", type=int, help="serve the web viewer on 127.0.0.1:PORT")
    p.add_argument(
        "--grpc-port", type=int, help="port of the recording's gRPC server (default any)"
    )
    p.add_argument("--save", type=Path, metavar="FILE.rrd", help="write the recording to a file")
    p.add_argument("--max-age-s", type=float, default=1.5, help="oldest input shown (default 1.5)")
    p.add_argument("--trail-s", type=float, default=60.0, help="trail length (default 60)")
    p.add_argument("--duration-s", type=float, help="stop after this long (default: a signal)")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def parse_origin(text: str) -> Origin:
    """``--origin LAT,LON[,ALT_M]`` as an :class:`Origin`; ValueError naming the option."""
    values = origin_option(text)
    try:
        return Origin(*values)
    except ValueError as exc:
        raise ValueError(f"--origin: {exc}") from None


async def run_watcher(
    a: argparse.Namespace,
    *,
    stop: asyncio.Event | None = None,
    clock_ns: Callable[[], int] = time.time_ns,
) -> int:
    """Run the watcher the options describe until ``stop``, a signal or ``--duration-s``."""
    stop = stop or asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    origin = None if a.origin is None else parse_origin(a.origin)
    bus = await ZenohBus.open(fleet=a.fleet, config=bus_from(bus_table(a)))
    try:
        view = OperatorView.open(
            web_port=a.web_port,
            save_path=a.save,
            grpc_port=a.grpc_port,
            options=ViewOptions(trail_s=a.trail_s),
        )
    except BaseException:
        await bus.close()
        raise
    try:
        watcher = Watcher(bus, view, origin=origin, max_age_s=a.max_age_s)
        if view.url is not None:
            print(f"swarm-ca view: web viewer at {view.url}", flush=True)
        if view.save_path is not None:
            print(f"swarm-ca view: recording to {view.save_path}", flush=True)
        period_s = 1.0 / a.rate_hz
        start_s = time.monotonic()
        next_s = start_s
        while not stop.is_set():
            watcher.step(clock_ns())
            now_s = time.monotonic()
            if a.duration_s is not None and now_s - start_s >= a.duration_s:
                break
            next_s = max(next_s + period_s, now_s)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), timeout=next_s - now_s)
    finally:
        view.close()
        await bus.close()
    return 0


def main(argv: Sequence[str]) -> int:
    """Run ``swarm-ca view``; returns the exit status."""
    a = _parser().parse_args(list(argv))
    logging.basicConfig(
        level=logging.DEBUG if a.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if a.web_port is None and a.save is None:
        print("swarm-ca view: give --web-port PORT, --save FILE.rrd, or both", file=sys.stderr)
        return 2
    if not a.rate_hz > 0.0:
        print("swarm-ca view: --rate-hz must be positive", file=sys.stderr)
        return 2
    if a.connect is None and a.zenoh_config is None:
        print("swarm-ca view: give --connect ENDPOINT or --zenoh-config FILE", file=sys.stderr)
        return 2
    if a.origin is not None:
        try:
            parse_origin(a.origin)
        except ValueError as exc:
            print(f"swarm-ca view: {exc}", file=sys.stderr)
            return 2
    return asyncio.run(run_watcher(a))
