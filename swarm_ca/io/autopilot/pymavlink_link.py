"""The autopilot link over pymavlink: one connection, any number of vehicles (system ids).

Connection strings are pymavlink's (``udpin:H:P``, ``udpout:H:P``, ``tcp:H:P``, ``tcpin:H:P``,
serial ``DEVICE,BAUD``). The connection is opened by ``mavutil.mavlink_connection``; bytes are
read by one daemon thread (select + recv, parsing there) and handed to the asyncio loop with
``call_soon_threadsafe``; everything else - sessions, streaming, writes - runs in the loop.
Writes that may block (TCP, serial) go through a single writer thread so the loop never waits
on a full buffer; while one is in progress newer setpoints replace older ones and a superseded
setpoint is never written (:mod:`swarm_ca.io.autopilot.streamer`, rule 3).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import select
import threading
import time
from collections.abc import AsyncIterator, Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Protocol

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from swarm_ca.io.autopilot.clock import Clock, MonotonicClock
from swarm_ca.io.autopilot.events import EventFanout
from swarm_ca.io.autopilot.modes import Firmware
from swarm_ca.io.autopilot.session import SessionConfig, VehicleSession
from swarm_ca.io.autopilot.setpoints import Setpoint
from swarm_ca.io.autopilot.streamer import LatencyStats
from swarm_ca.io.autopilot.types import (
    AdsbReport,
    AvoidanceOutcome,
    AvoidanceState,
    LinkError,
    LinkEvent,
    Telemetry,
)

_log = logging.getLogger(__name__)
MAV_COMP_ID_ONBOARD_COMPUTER = 191
_DEFAULT_CONFIG = SessionConfig()
MAV_TYPE_ONBOARD_CONTROLLER = int(mavlink.MAV_TYPE_ONBOARD_CONTROLLER)
MAV_AUTOPILOT_INVALID = int(mavlink.MAV_AUTOPILOT_INVALID)
NET_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
"""The network schemes of pymavlink connection strings (anything else is a serial device)."""


def companion_heartbeat() -> Any:
    """The HEARTBEAT a companion computer sends: onboard controller, no autopilot, active."""
    return mavlink.MAVLink_heartbeat_message(
        MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, 4, 3
    )


class Transport(Protocol):
    """Bytes in and out (the pymavlink connection, or a fake in tests)."""

    blocking_writes: bool
    """True when ``write`` may block (TCP, serial): it then runs on the writer thread."""

    def fileno(self) -> int | None:
        """A descriptor to select on, or None (then ``read`` is polled)."""
        ...

    def read(self) -> bytes:
        """Whatever bytes are available now (b"" for none); never blocks for long."""
        ...

    def write(self, data: bytes) -> None:
        """Send bytes (one MAVLink message)."""
        ...

    def close(self) -> None:
        """Release the connection."""
        ...


class PymavlinkTransport:
    """A transport over ``mavutil.mavlink_connection``."""

    def __init__(self, url: str, *, source_system: int, source_component: int) -> None:
        self.url = url
        kwargs: dict[str, Any] = {
            "source_system": source_system,
            "source_component": source_component,
        }
        device = url
        is_net = url.split(":", 1)[0] in NET_SCHEMES
        if not is_net and "," in url and not os.path.exists(url):
            device, baud = url.rsplit(",", 1)
            kwargs["baud"] = int(baud)
        try:
            self._conn = mavutil.mavlink_connection(device, **kwargs)
        except Exception as exc:  # pymavlink raises bare exceptions for bad strings
            raise LinkError(f"cannot open {url!r}: {exc}") from exc
        self.blocking_writes = not url.startswith(("udpin:", "udpout:", "udp:", "udpbcast:"))
        # pymavlink's UDP server adds peers while receiving and iterates them while writing:
        # reads (reader thread) and writes (loop) of a UDP link take turns. Both are
        # non-blocking, so neither waits long. TCP and serial writes block and need no lock.
        self._lock: threading.Lock | contextlib.nullcontext[None] = (
            contextlib.nullcontext() if self.blocking_writes else threading.Lock()
        )

    def fileno(self) -> int | None:
        """See :class:`Transport`."""
        fd = getattr(self._conn, "fd", None)
        return int(fd) if fd is not None else None

    def read(self) -> bytes:
        """See :class:`Transport`."""
        try:
            with self._lock:
                data = self._conn.recv(65535)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            return b""
        if not data:
            return b""
        return bytes(data) if not isinstance(data, bytes) else data

    def write(self, data: bytes) -> None:
        """See :class:`Transport`."""
        with self._lock:
            self._conn.write(data)

    def close(self) -> None:
        """See :class:`Transport`."""
        with contextlib.suppress(Exception):
            self._conn.close()


class MavlinkHub:
    """One MAVLink connection serving every vehicle (system id) heard on it.

    ``vehicle_ids`` maps system ids to fleet vehicle ids (default: equal); ``system_ids``, if
    given, limits which system ids become vehicles.
    """

    def __init__(
        self,
        transport: Transport,
        *,
        source_system: int = 245,
        source_component: int = MAV_COMP_ID_ONBOARD_COMPUTER,
        vehicle_ids: Mapping[int, int] | Callable[[int], int] | None = None,
        system_ids: frozenset[int] | None = None,
        config: SessionConfig = _DEFAULT_CONFIG,
        clock: Clock | None = None,
    ) -> None:
        self.transport = transport
        self.source_system = source_system
        self.config = config
        self.clock: Clock = clock or MonotonicClock()
        if callable(vehicle_ids):
            self._vehicle_id_of: Callable[[int], int] = vehicle_ids
        else:
            mapping = dict(vehicle_ids or {})
            self._vehicle_id_of = lambda sysid: mapping.get(sysid, sysid)
        self._system_ids = system_ids
        self._packer = mavlink.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self._sessions: dict[int, VehicleSession] = {}
        self._links: dict[int, VehicleLink] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._wake = asyncio.Event()
        self._new_vehicle = asyncio.Event()
        self._closed = False
        self._reader: threading.Thread | None = None
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mavlink-writer")
        self._pump_task: asyncio.Task[None] | None = None
        self._next_heartbeat_s = 0.0
        self.write_errors = 0
        self.pump_errors = 0
        self.bytes_written = 0
        self._wall_offset = time.time() - time.monotonic()

    # ------------------------------------------------------------------ lifecycle
    async def start(self) -> None:
        """Start the reader thread and the writer loop."""
        self._loop = asyncio.get_running_loop()
        self._reader = threading.Thread(
            target=self._read_forever, name="mavlink-reader", daemon=True
        )
        self._reader.start()
        self._pump_task = asyncio.create_task(self._pump(), name="mavlink-pump")

    async def close(self) -> None:
        """Stop streaming, stop the threads, close the connection."""
        if self._closed:
            return
        self._closed = True
        for s in self._sessions.values():
            s.schedule.stop()
        self._wake.set()
        if self._pump_task is not None:
            self._pump_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._pump_task
        if self._reader is not None:
            await asyncio.to_thread(self._reader.join, 2.0)
        self._writer.shutdown(wait=True)
        self.transport.close()

    # ------------------------------------------------------------------ vehicles
    def vehicle_ids(self) -> list[int]:
        """Vehicle ids heard so far."""
        return sorted(self._links)

    def vehicle(self, vehicle_id: int) -> VehicleLink:
        """The link of a vehicle already heard; LinkError otherwise."""
        link = self._links.get(vehicle_id)
        if link is None:
            raise LinkError(f"vehicle {vehicle_id} not heard on {self}")
        return link

    async def wait_vehicle(
        self, vehicle_id: int | None = None, *, timeout_s: float = 30.0
    ) -> VehicleLink:
        """The link of ``vehicle_id`` (or the first vehicle) once its heartbeat is heard."""
        deadline = time.monotonic() + timeout_s
        while True:
            for vid, link in self._links.items():
                if (vehicle_id is None or vid == vehicle_id) and link.firmware is not (
                    Firmware.UNKNOWN
                ):
                    return link
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise LinkError(f"no autopilot heartbeat within {timeout_s} s")
            self._new_vehicle.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._new_vehicle.wait(), min(remaining, 0.5))

    # ------------------------------------------------------------------ reading (thread)
    def _read_forever(self) -> None:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        loop = self._loop
        assert loop is not None
        while not self._closed:
            fd = self.transport.fileno()
            if fd is not None:
                try:
                    ready, _, _ = select.select([fd], [], [], 0.1)
                except (OSError, ValueError):
                    time.sleep(0.05)
                    continue
                if not ready:
                    continue
            data = self.transport.read()
            if not data:
                if fd is None:
                    time.sleep(0.002)
                continue
            now = self.clock.now()
            try:
                msgs = parser.parse_buffer(data) or []
            except Exception:  # a corrupt stream must not kill the reader
                continue
            msgs = [m for m in msgs if m.get_type() != "BAD_DATA"]
            if msgs:
                try:
                    loop.call_soon_threadsafe(self._on_messages, msgs, now)
                except RuntimeError:  # loop closed
                    return

    def _on_messages(self, msgs: list[Any], now_s: float) -> None:
        for msg in msgs:
            sysid = msg.get_srcSystem()
            if sysid == self.source_system:
                continue
            session = self._sessions.get(sysid)
            if session is None:
                if msg.get_type() != "HEARTBEAT" or msg.get_srcComponent() != 1:
                    continue
                if self._system_ids is not None and sysid not in self._system_ids:
                    continue
                if int(msg.autopilot) == MAV_AUTOPILOT_INVALID:
                    continue
                vid = self._vehicle_id_of(sysid)
                if vid in self._links:
                    continue  # another system id already claims this vehicle id
                session = VehicleSession(
                    system_id=sysid,
                    vehicle_id=vid,
                    own_system_id=self.source_system,
                    config=self.config,
                    wall_minus_monotonic_s=self._wall_offset,
                )
                self._sessions[sysid] = session
                self._links[vid] = VehicleLink(self, session)
            session.handle(msg, now_s)
        self._new_vehicle.set()
        self._dispatch()
        self._wake.set()

    def _dispatch(self) -> None:
        for session in self._sessions.values():
            events = session.take_events()
            if events:
                link = self._links[session.vehicle_id]
                for ev in events:
                    link._deliver(ev)

    # ------------------------------------------------------------------ writing (loop)
    def wake(self) -> None:
        """Something changed (a setpoint, a request): let the pump look now."""
        self._wake.set()

    async def _write(self, data: bytes) -> None:
        try:
            if self.transport.blocking_writes:
                loop = asyncio.get_running_loop()
                await loop.run_in_executor(self._writer, self.transport.write, data)
            else:
                self.transport.write(data)
            self.bytes_written += len(data)
        except Exception:  # a failing write must not stop the pump (counted, retried later)
            self.write_errors += 1

    async def _pump(self) -> None:
        while not self._closed:
            try:
                await self._pump_round()
            except asyncio.CancelledError:
                raise
            except Exception:  # DESIGN §6: report, never stop the loop
                self.pump_errors += 1
                if self.pump_errors <= 3 or self.pump_errors % 100 == 0:
                    _log.exception("autopilot link pump error #%d", self.pump_errors)
                await asyncio.sleep(0.05)

    async def _pump_round(self) -> None:
        """One round: heartbeat, setpoints and commands due, then sleep until the next."""
        now = self.clock.now()
        if now >= self._next_heartbeat_s:
            self._next_heartbeat_s = now + 1.0
            await self._write(companion_heartbeat().pack(self._packer))
        more = False
        for session in list(self._sessions.values()):
            outs = session.poll(self.clock.now(), max_commands=1)
            more = more or any(o.seq is None for o in outs)
            for out in outs:
                if out.seq is not None and not session.is_current(out.seq, self.clock.now()):
                    continue  # superseded while the transport was busy: never late
                await self._write(out.msg.pack(self._packer))
                if out.seq is not None:
                    session.sent(out.seq, self.clock.now())
        self._dispatch()
        deadline = min(
            [self._next_heartbeat_s, *(s.next_deadline_s() for s in self._sessions.values())]
        )
        timeout = max(0.0, min(deadline - self.clock.now(), 0.5))
        if more or timeout <= 0.0:
            # Always yield: the reader's callbacks must run between two rounds.
            await asyncio.sleep(0)
        else:
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), timeout)


class VehicleLink:
    """:class:`~swarm_ca.io.autopilot.link.AutopilotLink` for one system id of a hub."""

    def __init__(self, hub: MavlinkHub, session: VehicleSession, *, owns_hub: bool = False) -> None:
        self._hub = hub
        self._session = session
        self.owns_hub = owns_hub
        self._fanout = EventFanout()

    # queries
    @property
    def vehicle_id(self) -> int:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._session.vehicle_id

    @property
    def system_id(self) -> int:
        """The MAVLink system id."""
        return self._session.system_id

    @property
    def firmware(self) -> Firmware:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._session.firmware

    @property
    def session(self) -> VehicleSession:
        """The sans-I/O session (counters, schedule) for diagnostics."""
        return self._session

    def telemetry(self) -> Telemetry | None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._session.telemetry

    def adsb_traffic(self) -> dict[int, AdsbReport]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return dict(self._session.adsb)

    @property
    def avoidance_state(self) -> AvoidanceState:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._session.state

    @property
    def yielded(self) -> bool:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._session.state is AvoidanceState.YIELDED

    def latency(self) -> LatencyStats:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._session.schedule.latency

    def rejected(self) -> dict[str, int]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return dict(self._session.rejected)

    # events
    def subscribe(self, callback: Callable[[LinkEvent], None]) -> Callable[[], None]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._fanout.subscribe(callback)

    def events(self) -> AsyncIterator[LinkEvent]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._fanout.events()

    @property
    def dropped_events(self) -> int:
        """Events dropped because an ``events()`` reader fell behind."""
        return self._fanout.dropped

    def _deliver(self, event: LinkEvent) -> None:
        self._fanout.deliver(event)

    # commands
    async def _settle(self, busy: AvoidanceState, timeout_s: float) -> AvoidanceOutcome:
        deadline = time.monotonic() + timeout_s
        while self._session.state is busy:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            await self._fanout.wait_change(min(remaining, 0.2))
        m = self._session.machine
        return AvoidanceOutcome(self._session.state, "" if m is None else m.last_reason)

    async def enter_avoidance(self, *, timeout_s: float = 5.0) -> AvoidanceOutcome:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        refused = self._session.enter(self._hub.clock.now())
        if refused is not None:
            return refused
        self._hub._dispatch()
        self._hub.wake()
        return await self._settle(AvoidanceState.ENTERING, timeout_s)

    def set_setpoint(self, setpoint: Setpoint) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        self._session.offer(setpoint, self._hub.clock.now())
        if self._session.schedule.active:
            self._hub.wake()

    async def end_avoidance(self, *, timeout_s: float = 5.0) -> AvoidanceOutcome:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        not_avoiding = self._session.end(self._hub.clock.now())
        if not_avoiding is not None:
            return not_avoiding
        self._hub._dispatch()
        self._hub.wake()
        return await self._settle(AvoidanceState.RETURNING, timeout_s)

    def end_encounter(self) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        self._session.end_encounter(self._hub.clock.now())
        self._hub._dispatch()

    async def close(self) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        self._session.schedule.stop()
        if self.owns_hub:
            await self._hub.close()


async def open_hub(
    url: str,
    *,
    source_system: int = 245,
    source_component: int = MAV_COMP_ID_ONBOARD_COMPUTER,
    vehicle_ids: Mapping[int, int] | Callable[[int], int] | None = None,
    system_ids: frozenset[int] | None = None,
    config: SessionConfig = _DEFAULT_CONFIG,
) -> MavlinkHub:
    """Open a connection serving every vehicle on it (a ground-station bridge)."""
    transport = await asyncio.to_thread(
        PymavlinkTransport, url, source_system=source_system, source_component=source_component
    )
    hub = MavlinkHub(
        transport,
        source_system=source_system,
        source_component=source_component,
        vehicle_ids=vehicle_ids,
        system_ids=system_ids,
        config=config,
    )
    await hub.start()
    return hub


async def open_vehicle(
    url: str,
    *,
    system_id: int | None = None,
    vehicle_id: int | None = None,
    source_system: int = 245,
    config: SessionConfig = _DEFAULT_CONFIG,
    timeout_s: float = 30.0,
) -> VehicleLink:
    """Open a connection and wait for one vehicle (onboard: the companion's own autopilot)."""
    ids = None if system_id is None else frozenset({system_id})
    mapping: Callable[[int], int] | None = None
    if vehicle_id is not None:
        vid = vehicle_id

        def mapping(sysid: int) -> int:
            return vid

    hub = await open_hub(
        url, source_system=source_system, system_ids=ids, vehicle_ids=mapping, config=config
    )
    try:
        link = await hub.wait_vehicle(timeout_s=timeout_s)
    except BaseException:
        await hub.close()
        raise
    link.owns_hub = True
    return link
