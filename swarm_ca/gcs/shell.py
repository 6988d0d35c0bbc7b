"""The ground station's imperative shell: bus, MAVLink hub, clock and view around :class:`GcsCore`.

One :meth:`GcsShell.step` is one decision tick: drain the bus capture, read the bridged
aircraft's latest telemetry, run the core, publish every command (then the bridged states),
hand each bridged aircraft's decision to its link, and pass the tick to the operator's view.
Links stream setpoints at their own fixed rate, latest value only, and yield when someone else
takes a vehicle; the shell never queues anything. :func:`run_gcs` drives steps at the
configured rate on the host clock until asked to stop.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

from swarm_ca.gcs.config import GcsConfig
from swarm_ca.gcs.tick import BridgedReport, GcsCore, GcsTickInput, GcsTickOutput
from swarm_ca.gcs.ticklog import GcsTickLogWriter
from swarm_ca.io.autopilot.commander import LinkCommander
from swarm_ca.io.bus import Bus, ZenohBus
from swarm_ca.io.capture import Capture, Outgoing
from swarm_ca.io.inbox import CountsReporter, RejectionReporter
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import new_session_nonce
from swarm_ca.io.pacing import run_paced, stop_on_signals
from swarm_ca.io.tracks.adsb import AdsbConfig, AdsbReceiver, adsb_from_report
from swarm_ca.io.tracks.bridge import TrackPublisher
from swarm_ca.io.tracks.scan import RejectionLog

if TYPE_CHECKING:
    from swarm_ca.io.autopilot.pymavlink_link import MavlinkHub

_LOG = logging.getLogger("swarm_ca.gcs")

CATEGORY = {"state": Category.STATE, "cmd": Category.CMD, "track": Category.TRACK}


class UtcClock(Protocol):
    """The shell's time: UTC nanoseconds (for stamps)."""

    def utc_ns(self) -> int:
        """UTC now, integer ns."""
        ...


class HostClock:
    """The host's clock."""

    def utc_ns(self) -> int:
        """``time.time_ns()``."""
        return time.time_ns()


@dataclass(slots=True)
class Counters:
    """What the shell did, for its status lines."""

    ticks: int = 0
    overruns: int = 0
    commands: int = 0
    tick_s_max: float = 0.0


@dataclass(slots=True)
class GcsShell:
    """One ground station: a core, a bus, optionally a MAVLink hub; :meth:`step` is one tick."""

    config: GcsConfig
    bus: Bus
    hub: MavlinkHub | None = None
    clock: UtcClock = field(default_factory=HostClock)
    on_tick: Callable[[GcsTickOutput], None] | None = None
    """Called after every tick (the operator's view)."""
    core: GcsCore = field(init=False)
    capture: Capture = field(default_factory=Capture)
    counters: Counters = field(default_factory=Counters)
    commanders: dict[int, LinkCommander] = field(default_factory=dict)
    reporter: RejectionReporter = field(init=False)
    input_reporter: CountsReporter = field(init=False)
    """The bridged autopilots' bad messages and the reports not used (DESIGN.md §6)."""
    last: GcsTickOutput | None = None
    adsb: HubAdsb | None = None
    log: GcsTickLogWriter | None = None

    def __post_init__(self) -> None:
        self.core = GcsCore(self.config, session=new_session_nonce())
        if self.config.log is not None:
            self.log = GcsTickLogWriter(self.config.log)
            self.log.header(self.config, self.core.session)
        self.reporter = RejectionReporter(logger=_LOG)
        self.input_reporter = CountsReporter("bridged autopilot inputs", logger=_LOG)
        for category in (Category.STATE, Category.TRACK, Category.INTENT):
            self.bus.subscribe(self.capture, category=category)
        self.bus.declare_presence(role="gcs", entity_id=self.config.gcs_id)
        hub = self.config.hub
        if hub is not None and hub.adsb_sensor_id is not None:
            self.adsb = HubAdsb(TrackPublisher(self.bus, sensor_id=hub.adsb_sensor_id))
            self.adsb.publisher.declare()

    def _bridged(self) -> list[BridgedReport]:
        if self.hub is None:
            return []
        reports = []
        for vid in self.hub.vehicle_ids():
            t = self.hub.vehicle(vid).telemetry()
            if t is None:
                continue
            reports.append(
                BridgedReport(
                    vehicle_id=vid,
                    lat_deg=t.lat_deg,
                    lon_deg=t.lon_deg,
                    alt_msl_m=t.alt_msl_m,
                    vel_ned_mps=t.vel_ned_mps,
                    stamp_ns=t.position_stamp_ns,
                    mode=t.mode,
                )
            )
        return reports

    def input_rejections(self) -> dict[str, int]:
        """Per reason: the bridged links' dropped messages and the bridged reports not used."""
        counts: dict[str, int] = {}
        if self.hub is not None:
            for vid in self.hub.vehicle_ids():
                for k, n in self.hub.vehicle(vid).rejected().items():
                    counts[f"vehicle {vid} message {k}"] = n
        counts.update({f"state {k}": n for k, n in self.core.bridged_rejected.items()})
        return counts

    def step(self) -> GcsTickOutput:
        """One decision tick (see the module docstring)."""
        started = time.perf_counter()
        inp = GcsTickInput(
            now_ns=self.clock.utc_ns(), samples=self.capture.drain(), bridged=self._bridged()
        )
        out = self.core.tick(inp)
        if self.log is not None:
            self.log.tick(inp, out)
        # Commands first: they are what an aircraft in conflict is waiting for.
        for msg in sorted(out.publish, key=lambda m: m.category != "cmd"):
            self._publish(msg)
        self.counters.commands += len(out.commands)
        if self.hub is not None:
            for vid, vc in out.commands.items():
                if not vc.bridged:
                    continue
                link = self.hub.vehicle(vid)
                commander = self.commanders.get(vid)
                if commander is None:
                    commander = self.commanders[vid] = LinkCommander(link, vid)
                commander.command(vc, link.telemetry())
        if self.adsb is not None and self.hub is not None:
            self.adsb.step(self.hub, now_ns=inp.now_ns)
        for event in out.events:
            _LOG.info("%s", event)
        if self.counters.ticks % max(round(self.config.rate_hz), 1) == 0:
            self.reporter.report(self.core.inbox.stats(), now_ns=inp.now_ns)
            self.input_reporter.report(self.input_rejections(), now_ns=inp.now_ns)
        if self.on_tick is not None:
            self.on_tick(out)
        self.counters.ticks += 1
        self.counters.tick_s_max = max(self.counters.tick_s_max, time.perf_counter() - started)
        self.last = out
        return out

    def _publish(self, msg: Outgoing) -> None:
        self.bus.publish(msg.payload, category=CATEGORY[msg.category], entity_id=msg.entity_id)

    async def close(self) -> None:
        """Hand every bridged aircraft back, stop the hub and the bus, close the tick log."""
        for commander in self.commanders.values():
            await commander.close()
        if self.hub is not None:
            await self.hub.close()
        await self.bus.close()
        if self.log is not None:
            self.log.close()


@dataclass(slots=True)
class HubAdsb:
    """The ADS-B traffic the bridged autopilots hear, published as one sensor's tracks.

    Every ``ADSB_VEHICLE`` an autopilot on the hub forwards is converted once
    (:mod:`swarm_ca.io.tracks.adsb`: validation, datum, uncertainty) into one receiver's scan
    table; a scan of every fresh track is published every ``period_s``. Rejected reports are
    counted per reason and logged rate-limited.
    """

    publisher: TrackPublisher
    period_s: float = 0.5
    receiver: AdsbReceiver = field(default_factory=lambda: AdsbReceiver(AdsbConfig()))
    log: RejectionLog = field(
        default_factory=lambda: RejectionLog(
            interval_ns=10_000_000_000, prefix="ground station ADS-B", logger=_LOG
        )
    )
    _seen: dict[tuple[int, int], float] = field(default_factory=dict)
    _next_ns: int = 0

    def step(self, hub: MavlinkHub, *, now_ns: int) -> None:
        """Take new reports from every bridged vehicle; publish a scan when one is due."""
        mono_now = time.monotonic()
        for vid in hub.vehicle_ids():
            for icao, report in hub.vehicle(vid).adsb_traffic().items():
                key = (vid, icao)
                if self._seen.get(key) == report.received_monotonic_s:
                    continue
                self._seen[key] = report.received_monotonic_s
                recv_ns = now_ns - round((mono_now - report.received_monotonic_s) * 1e9)
                self.receiver.put(adsb_from_report(report), recv_ns=recv_ns)
        if now_ns >= self._next_ns:
            self._next_ns = now_ns + round(self.period_s * 1e9)
            self.publisher.publish(self.receiver.scan(now_ns=now_ns), now_ns=now_ns)
            self.log.report(self.receiver.rejections, now_ns=now_ns)


def tune_gc() -> None:
    """Keep Python's cyclic collector off the tick's tail latency.

    A tick allocates a few thousand short-lived objects (decoded messages, commands) and none
    that form cycles; the default thresholds run a collection over every long-lived object
    several times a tick. Freezing what start-up built and raising the first threshold took
    the p95 tick at N = 1000 from 44 to 32 ms (``benchmarks/bench_gcs.py``).
    """
    gc.collect()
    gc.freeze()
    gc.set_threshold(100_000, 50, 100)


async def run_gcs(
    config: GcsConfig,
    *,
    stop: asyncio.Event | None = None,
    status_every_s: float = 10.0,
    on_ready: Callable[[GcsShell], None] | None = None,
    on_tick: Callable[[GcsTickOutput], None] | None = None,
) -> int:
    """Run the ground station until ``stop`` is set (or SIGINT/SIGTERM); returns the status."""
    stop = stop or asyncio.Event()
    stop_on_signals(stop)
    view = None
    if config.view.enabled:
        from swarm_ca.gcs.operator import GcsView

        view = GcsView(config.view, rate_hz=config.rate_hz, params=config.avoidance)
    try:
        bus = await ZenohBus.open(fleet=config.fleet, config=config.bus)
    except BaseException:
        if view is not None:
            view.close()
        raise
    hub = None
    if config.hub is not None:
        from swarm_ca.io.autopilot import open_hub

        try:
            hub = await open_hub(
                config.hub.url,
                vehicle_ids=dict(config.hub.vehicles) or None,
                system_ids=frozenset(config.hub.vehicles) or None,
            )
        except BaseException:
            await bus.close()
            if view is not None:
                view.close()
            raise
    shell = GcsShell(config, bus, hub, on_tick=on_tick)
    if view is not None:
        gcs_view = view

        def show(out: GcsTickOutput) -> None:
            gcs_view.update(out, presence=bus.presence, stats=shell.core.inbox.stats)
            if on_tick is not None:
                on_tick(out)

        shell.on_tick = show
    if on_ready is not None:
        on_ready(shell)
    tune_gc()
    _LOG.info(
        "ground station %d running at %.1f Hz on fleet %r%s",
        config.gcs_id,
        config.rate_hz,
        config.fleet,
        "" if config.hub is None else f" (MAVLink hub {config.hub.url})",
    )
    try:
        await run_paced(
            shell.step,
            rate_hz=config.rate_hz,
            stop=stop,
            counters=shell.counters,
            status=lambda: _status(shell),
            status_every_s=status_every_s,
        )
    finally:
        await shell.close()
        if view is not None:
            view.close()
    return 0


def _status(shell: GcsShell) -> None:
    stats = shell.core.inbox.stats()
    last = shell.last
    n_conflict = 0 if last is None else sum(c.in_conflict for c in last.commands.values())
    _LOG.info(
        "%d ticks (%d overruns, slowest %.1f ms); commanding %d aircraft, %d in conflict, "
        "%d tracks; bus used %d, rejected %d %s, superseded %d; bridged %s",
        shell.counters.ticks,
        shell.counters.overruns,
        shell.counters.tick_s_max * 1e3,
        0 if last is None else len(last.commands),
        n_conflict,
        0 if last is None else len(last.snapshot.tracks),
        stats.used,
        stats.rejected_total,
        {k.value: v for k, v in stats.rejected.items()},
        shell.capture.superseded,
        [] if shell.hub is None else shell.hub.vehicle_ids(),
    )
