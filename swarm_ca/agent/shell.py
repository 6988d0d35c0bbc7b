"""The agent's imperative shell: bus, autopilot link, clock and tick log around :class:`AgentCore`.

One :meth:`AgentShell.step` is one decision tick: drain the bus capture, read the autopilot's
latest telemetry, run the core, publish, log, and hand the decision to the autopilot link. The
link streams setpoints at its own fixed rate, latest value only, and yields when someone else
takes the vehicle; the shell never queues anything. :func:`run_agent` drives steps at the
configured rate on the host clock until asked to stop.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.tick import (
    CATEGORY,
    AgentCore,
    OwnReport,
    TickDecision,
    TickInput,
)
from swarm_ca.agent.ticklog import TickLogWriter
from swarm_ca.io.autopilot import AutopilotLink, Telemetry, open_link
from swarm_ca.io.autopilot.commander import LinkCommander
from swarm_ca.io.bus import Bus, ZenohBus
from swarm_ca.io.capture import Capture, Outgoing
from swarm_ca.io.inbox import CountsReporter, RejectionReporter
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import new_session_nonce
from swarm_ca.io.pacing import run_paced, stop_on_signals

_LOG = logging.getLogger("swarm_ca.agent")


class UtcClock(Protocol):
    """The shell's time: UTC nanoseconds (for stamps) and monotonic seconds (for pacing)."""

    def utc_ns(self) -> int:
        """UTC now, integer ns."""
        ...

    def monotonic_s(self) -> float:
        """Seconds on a monotonic clock."""
        ...


class HostClock:
    """The host's clocks."""

    def utc_ns(self) -> int:
        """``time.time_ns()``."""
        return time.time_ns()

    def monotonic_s(self) -> float:
        """``time.monotonic()``."""
        return time.monotonic()


def own_report(t: Telemetry) -> OwnReport:
    """The tick's view of the autopilot's telemetry."""
    return OwnReport(
        lat_deg=t.lat_deg,
        lon_deg=t.lon_deg,
        alt_msl_m=t.alt_msl_m,
        vel_ned_mps=t.vel_ned_mps,
        stamp_ns=t.position_stamp_ns,
        mode=t.mode,
        armed=t.armed,
    )


@dataclass(slots=True)
class Counters:
    """What the shell did, for its status lines."""

    ticks: int = 0
    overruns: int = 0


@dataclass(slots=True)
class AgentShell:
    """One agent: a core, a bus, an autopilot link; :meth:`step` is one tick."""

    config: AgentConfig
    bus: Bus
    link: AutopilotLink
    clock: UtcClock = field(default_factory=HostClock)
    log: TickLogWriter | None = None
    core: AgentCore = field(init=False)
    capture: Capture = field(default_factory=Capture)
    counters: Counters = field(default_factory=Counters)
    last_decision: TickDecision | None = None
    commander: LinkCommander = field(init=False)
    reporter: RejectionReporter = field(init=False)
    input_reporter: CountsReporter = field(init=False)
    """The autopilot's bad messages and the own reports not used (DESIGN.md §6)."""

    def __post_init__(self) -> None:
        self.core = AgentCore(self.config, session=new_session_nonce())
        self.commander = LinkCommander(self.link, self.config.vehicle_id)
        self.reporter = RejectionReporter(logger=_LOG)
        self.input_reporter = CountsReporter(
            f"vehicle {self.config.vehicle_id}: autopilot inputs", logger=_LOG
        )
        for category in (Category.STATE, Category.TRACK, Category.INTENT):
            self.bus.subscribe(self.capture, category=category)
        self.bus.subscribe(self.capture, category=Category.CMD, entity_id=self.config.vehicle_id)
        self.bus.declare_presence(role="agent", entity_id=self.config.vehicle_id)
        if self.log is not None:
            self.log.header(self.config, self.core.session)

    def gcs_alive(self) -> bool:
        """A ground station's liveliness token is present."""
        return any(m.role == "gcs" for m in self.bus.presence())

    def step(self) -> TickDecision:
        """One decision tick (see the module docstring)."""
        telemetry = self.link.telemetry()
        inp = TickInput(
            now_ns=self.clock.utc_ns(),
            own=None if telemetry is None else own_report(telemetry),
            samples=self.capture.drain(),
            gcs_alive=self.gcs_alive(),
        )
        out = self.core.tick(inp, on_state=self._publish)
        for msg in out.publish:
            self._publish(msg)
        if self.log is not None:
            self.log.tick(inp, out.decision)
        for event in out.events:
            _LOG.info("vehicle %d: %s", self.config.vehicle_id, event)
        self.commander.command(out.decision, telemetry)
        if self.counters.ticks % max(round(self.config.rate_hz), 1) == 0:
            # Rejections are summarised at most every 10 s; looking once a second is enough.
            self.reporter.report(self.core.inbox.stats(), now_ns=inp.now_ns)
            self.input_reporter.report(self.input_rejections(), now_ns=inp.now_ns)
        self.counters.ticks += 1
        self.last_decision = out.decision
        return out.decision

    def input_rejections(self) -> dict[str, int]:
        """The autopilot link's dropped messages and the own reports not used, per reason."""
        counts = {f"message {k}": n for k, n in self.link.rejected().items()}
        counts.update({f"own state {k}": n for k, n in self.core.own_rejected.items()})
        return counts

    def _publish(self, msg: Outgoing) -> None:
        self.bus.publish(msg.payload, category=CATEGORY[msg.category], entity_id=msg.entity_id)

    async def close(self) -> None:
        """Hand back if avoiding, stop the link and the bus."""
        await self.commander.close()
        await self.link.close()
        await self.bus.close()
        if self.log is not None:
            self.log.close()


async def run_agent(
    config: AgentConfig,
    *,
    stop: asyncio.Event | None = None,
    status_every_s: float = 10.0,
    on_ready: Callable[[AgentShell], None] | None = None,
) -> int:
    """Run one agent until ``stop`` is set (or SIGINT/SIGTERM); returns the exit status."""
    stop = stop or asyncio.Event()
    stop_on_signals(stop)
    bus = await ZenohBus.open(fleet=config.fleet, config=config.bus)
    try:
        link = await open_link(
            config.mavlink, system_id=config.system_id, vehicle_id=config.vehicle_id
        )
    except BaseException:
        await bus.close()
        raise
    log = TickLogWriter(config.log) if config.log is not None else None
    shell = AgentShell(config, bus, link, log=log)
    if on_ready is not None:
        on_ready(shell)
    _LOG.info(
        "vehicle %d: agent running at %.1f Hz on fleet %r (autopilot %s)",
        config.vehicle_id,
        config.rate_hz,
        config.fleet,
        link.firmware.value,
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
    return 0


def _status(shell: AgentShell) -> None:
    stats = shell.core.inbox.stats()
    d = shell.last_decision
    _LOG.info(
        "vehicle %d: %d ticks (%d overruns); bus used %d, rejected %d %s, superseded %d; "
        "%s; link %s",
        shell.config.vehicle_id,
        shell.counters.ticks,
        shell.counters.overruns,
        stats.used,
        stats.rejected_total,
        {k.value: v for k, v in stats.rejected.items()},
        shell.capture.superseded,
        "in conflict" if d is not None and d.in_conflict else "clear",
        shell.link.avoidance_state.value,
    )
