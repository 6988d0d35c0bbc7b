"""``swarm-ca bridge adsb|remoteid``: non-cooperative sensor tracks onto the bus (the I/O shell).

Command lines::

    swarm-ca bridge adsb --mavlink URL --sensor-id N --fleet F --connect tcp/127.0.0.1:7447
        [--icao-map 0xABCDEF=3,...] [--system-id S] [--rate-hz 2] [--max-age-s 3]
        [--geometric-datum msl|hae] [--geoid-undulation-m N] [common options]
    swarm-ca bridge remoteid (--listen udp:127.0.0.1:PORT | --mavlink URL) --sensor-id N
        --fleet F --connect tcp/127.0.0.1:7447 [--uas-map UAS_ID=3,...] [--rate-hz 2]
        [--max-age-s 3] [--geoid-undulation-m N] [--pressure-offset-m M] [common options]

common options: ``--zenoh-config FILE``, ``--zenoh-mode peer|client`` (default client),
``--report-every-s S`` (rejection log interval, default 10), ``-v``.

Rules
-----
1. One bridge process is one sensor: it publishes on ``swarm/{fleet}/track/{sensor_id}`` with
   one :class:`~swarm_ca.io.messages.Encoder` (sender id = sensor id) and holds the liveliness
   token ``swarm/{fleet}/alive/sensor/{sensor_id}`` while it runs.
2. Inputs are read as they arrive (an asyncio reader on the MAVLink descriptor, or a datagram
   endpoint), converted at once by the pure receivers (``AdsbReceiver``, ``RemoteIdReceiver``)
   and held latest per track. Every
   ``1 / rate_hz`` s one ``TrackReport`` with every fresh track is published, stamped with the
   scan time; an empty one too (a live sensor that sees nothing says so).
3. A report is validated before it is sent; a track that would fail the receivers' validation
   is left out (and logged), since one bad track gets a whole report rejected.
4. Bad input is counted per reason and logged at most once per ``--report-every-s``; nothing a
   sender does stops the bridge. On a MAVLink link the bridge sends a 1 Hz HEARTBEAT (system
   245, component 192) so that UDP and TCP peers keep sending to it.
5. Exit status: 0 after SIGINT/SIGTERM; 2 for a bad configuration (an option value, or an
   input that cannot be opened with it), with a message naming the option to fix; 3 when the
   bus cannot be opened (nobody listening at ``--connect``), as for the agent.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import math
import os
import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final, Protocol

import msgspec
import zenoh
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from swarm_ca.io.autopilot.pymavlink_link import (
    NET_SCHEMES,
    PymavlinkTransport,
    companion_heartbeat,
)
from swarm_ca.io.autopilot.types import LinkError
from swarm_ca.io.bus import Bus, BusOpenError, ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.keys import MAX_ENTITY_ID, Category, track_key, validate_name
from swarm_ca.io.messages import Encoder, Rejected, Track, TrackReport, validate
from swarm_ca.io.shell_config import ConfigError, add_bus_options, bus_from, bus_table
from swarm_ca.io.tracks.adsb import MAX_ICAO_ADDRESS, AdsbConfig, AdsbReceiver
from swarm_ca.io.tracks.remote_id import RemoteIdConfig, RemoteIdReceiver
from swarm_ca.io.tracks.scan import RejectionCounter, RejectionLog

_LOG: Final = logging.getLogger("swarm_ca.bridge")
_SOURCE_SYSTEM: Final = 245
_SOURCE_COMPONENT: Final = 192  # MAV_COMP_ID_ONBOARD_COMPUTER2: the agent uses ..._COMPUTER (191)
_HEARTBEAT_S: Final = 1.0
_POLL_S: Final = 0.02
_ENDPOINT: Final = re.compile(r"[a-z][a-z0-9+-]*/\S+")


class BusUnavailableError(RuntimeError):
    """The bus could not be opened with a valid configuration (module rule 5)."""


# ------------------------------------------------------------------------------- publishing


class Source(Protocol):
    """A receiver the bridge publishes from."""

    @property
    def rejections(self) -> RejectionCounter:
        """Rejected inputs per reason."""
        ...

    def scan(self, *, now_ns: int) -> tuple[Track, ...]:
        """Every fresh track at ``now_ns``."""
        ...


class TrackPublisher:
    """One sensor's reports on a :class:`~swarm_ca.io.bus.Bus` (module rules 1-3).

    Parameters
    ----------
    bus : Bus
        Where to publish.
    sensor_id : int
        The sensor's id, sender id and key id.
    session : int, optional
        The encoder's session nonce (random by default).
    """

    def __init__(self, bus: Bus, *, sensor_id: int, session: int | None = None) -> None:
        self.bus = bus
        self.sensor_id = sensor_id
        self._encoder = Encoder(sender_id=sensor_id, session=session)
        self._msgpack = msgspec.msgpack.Encoder()
        self.reports = 0
        self.tracks = 0
        self.dropped_tracks = 0

    def declare(self) -> None:
        """Hold the liveliness token ``swarm/{fleet}/alive/sensor/{sensor_id}``."""
        self.bus.declare_presence(role="sensor", entity_id=self.sensor_id)

    def publish(self, tracks: tuple[Track, ...], *, now_ns: int) -> TrackReport:
        """Publish one scan stamped ``now_ns``; the report as sent."""
        report = self._encoder.stamp(
            TrackReport(stamp_ns=now_ns, sensor_id=self.sensor_id, tracks=tracks)
        )
        try:
            validate(report, category=Category.TRACK, key_id=self.sensor_id)
        except Rejected as whole:
            keep = tuple(t for t in tracks if self._valid(report, t))
            self.dropped_tracks += len(tracks) - len(keep)
            _LOG.error(
                "sensor %d: %d tracks left out: %s", self.sensor_id, len(tracks) - len(keep), whole
            )
            report = msgspec.structs.replace(report, tracks=keep)
        self.bus.publish(
            self._msgpack.encode(report), category=Category.TRACK, entity_id=self.sensor_id
        )
        self.reports += 1
        self.tracks += len(report.tracks)
        return report

    def _valid(self, report: TrackReport, track: Track) -> bool:
        try:
            validate(
                msgspec.structs.replace(report, tracks=(track,)),
                category=Category.TRACK,
                key_id=self.sensor_id,
            )
        except Rejected:
            return False
        return True


async def publish_scans(
    source: Source,
    publisher: TrackPublisher,
    *,
    rate_hz: float,
    stop: asyncio.Event,
    rejection_log: RejectionLog,
    clock_ns: Callable[[], int] = time.time_ns,
) -> None:
    """Publish one scan every ``1 / rate_hz`` s until ``stop`` is set (module rule 2)."""
    period_s = 1.0 / rate_hz
    next_s = time.monotonic()
    while not stop.is_set():
        now_ns = clock_ns()
        publisher.publish(source.scan(now_ns=now_ns), now_ns=now_ns)
        rejection_log.report(source.rejections, now_ns=now_ns)
        next_s += period_s
        now_s = time.monotonic()
        if now_s > next_s:
            next_s = now_s
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), timeout=next_s - now_s)


# ------------------------------------------------------------------------------- inputs


_READ_ERROR_LOG_EVERY = 1000


class MavlinkInput:
    """Bytes from a pymavlink connection to ``on_bytes``, plus a 1 Hz HEARTBEAT (module rule 4)."""

    def __init__(self, url: str, on_bytes: Callable[[bytes, int], object]) -> None:
        self.url = url
        self._on_bytes = on_bytes
        try:
            self._transport = PymavlinkTransport(
                url, source_system=_SOURCE_SYSTEM, source_component=_SOURCE_COMPONENT
            )
        except LinkError as err:
            raise ConfigError(f"--mavlink: {err}") from None
        self._packer = mavlink.MAVLink(
            None, srcSystem=_SOURCE_SYSTEM, srcComponent=_SOURCE_COMPONENT
        )
        self._fd: int | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self.read_errors = 0

    def start(self) -> None:
        """Read on the loop (a reader on the descriptor, or polling) and send heartbeats."""
        loop = asyncio.get_running_loop()
        self._fd = self._transport.fileno()
        if self._fd is not None:
            loop.add_reader(self._fd, self._read)
        else:
            self._tasks.append(asyncio.create_task(self._poll(), name="mavlink-poll"))
        self._tasks.append(asyncio.create_task(self._heartbeats(), name="mavlink-heartbeat"))

    async def close(self) -> None:
        """Stop reading and writing; close the connection."""
        if self._fd is not None:
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_reader(self._fd)
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._transport.close()

    def _read(self) -> None:
        try:
            data = self._transport.read()
        except Exception as err:  # a failing connection must not kill the loop (DESIGN.md §6)
            self.read_errors += 1
            # Counted, and said: at the first error and then at every 1000th (a dead serial
            # port raises on every poll).
            if self.read_errors % _READ_ERROR_LOG_EVERY == 1:
                _LOG.warning(
                    "reading %s failed (%d read error(s) so far): %s",
                    self.url,
                    self.read_errors,
                    err,
                )
            return
        if data:
            self._on_bytes(data, time.time_ns())

    async def _poll(self) -> None:
        while True:
            self._read()
            await asyncio.sleep(_POLL_S)

    async def _heartbeats(self) -> None:
        heartbeat = companion_heartbeat()
        while True:
            data = heartbeat.pack(self._packer)
            try:
                if self._transport.blocking_writes:
                    await asyncio.to_thread(self._transport.write, data)
                else:
                    self._transport.write(data)
            except Exception as err:  # a peer not there yet; try again next second
                _LOG.debug("heartbeat to %s failed: %s", self.url, err)
            await asyncio.sleep(_HEARTBEAT_S)


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes, int], object]) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self._on_datagram(data, time.time_ns())

    def error_received(self, exc: Exception) -> None:
        _LOG.debug("datagram endpoint error: %s", exc)


async def open_datagrams(
    host: str, port: int, on_datagram: Callable[[bytes, int], object]
) -> tuple[asyncio.DatagramTransport, int]:
    """Bind ``host:port`` and hand every datagram to ``on_datagram``; (transport, bound port)."""
    loop = asyncio.get_running_loop()
    try:
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(on_datagram), local_addr=(host, port)
        )
    except OSError as err:
        raise ConfigError(f"--listen udp:{host}:{port}: cannot bind: {err}") from None
    bound_port = int(transport.get_extra_info("sockname")[1])
    return transport, bound_port


# ------------------------------------------------------------------------------- configuration


def parse_icao_map(items: Sequence[str]) -> dict[int, int]:
    """``["0xABCDEF=3,0x123456=4", ...]`` -> {ICAO address: vehicle id}."""
    mapping: dict[int, int] = {}
    for item in _split(items):
        icao_text, sep, vehicle_text = item.partition("=")
        try:
            if not sep:
                raise ValueError(item)
            icao = int(icao_text.strip(), 16)
            vehicle_id = int(vehicle_text.strip(), 10)
        except ValueError:
            raise ConfigError(
                f"--icao-map: {item!r} is not ICAO=VEHICLE_ID "
                "(a 24-bit hex address such as 0xA1B2C3, a vehicle id 1..4294967295)"
            ) from None
        if not 1 <= icao <= MAX_ICAO_ADDRESS:
            raise ConfigError(f"--icao-map: ICAO address {icao_text} is not in 0x000001..0xFFFFFF")
        _check_vehicle(f"--icao-map {item!r}", vehicle_id)
        if mapping.get(icao, vehicle_id) != vehicle_id:
            raise ConfigError(f"--icao-map: {icao_text} is mapped to two vehicles")
        mapping[icao] = vehicle_id
    return mapping


def parse_uas_map(items: Sequence[str]) -> dict[str, int]:
    """``["SERIAL=3,OTHER=4", ...]`` -> {UAS ID text: vehicle id}."""
    mapping: dict[str, int] = {}
    for item in _split(items):
        uas_id, sep, vehicle_text = item.rpartition("=")
        try:
            if not sep or not uas_id.strip():
                raise ValueError(item)
            vehicle_id = int(vehicle_text.strip(), 10)
        except ValueError:
            raise ConfigError(
                f"--uas-map: {item!r} is not UAS_ID=VEHICLE_ID (the Basic ID's UAS ID, e.g. a "
                "serial number, and a vehicle id 1..4294967295)"
            ) from None
        _check_vehicle(f"--uas-map {item!r}", vehicle_id)
        if mapping.get(uas_id.strip(), vehicle_id) != vehicle_id:
            raise ConfigError(f"--uas-map: {uas_id!r} is mapped to two vehicles")
        mapping[uas_id.strip()] = vehicle_id
    return mapping


def parse_listen(text: str) -> tuple[str, int]:
    """``udp:HOST:PORT`` -> (host, port); port 0 binds any free port."""
    scheme, _, rest = text.partition(":")
    host, _, port_text = rest.rpartition(":")
    if scheme != "udp" or not host or not port_text.isdigit() or int(port_text) > 65535:
        raise ConfigError(
            f"--listen: expected udp:HOST:PORT (e.g. udp:127.0.0.1:14600), got {text!r}"
        )
    return host, int(port_text)


def check_mavlink_url(url: str) -> str:
    """``url`` if it is a pymavlink connection string this bridge can open, else ConfigError."""
    scheme, sep, rest = url.partition(":")
    if sep and scheme in NET_SCHEMES:
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) <= 65535:
            raise ConfigError(f"--mavlink: expected {scheme}:HOST:PORT, got {url!r}")
        return url
    device, _, baud = url.partition(",")
    if not os.path.exists(device) or (baud and not baud.isdigit()):
        raise ConfigError(
            f"--mavlink: {url!r} is neither udpin:/udpout:/tcp:/tcpin:HOST:PORT nor an existing "
            "serial DEVICE[,BAUD]"
        )
    return url


def _check_vehicle(what: str, vehicle_id: int) -> None:
    if not 1 <= vehicle_id <= MAX_ENTITY_ID:
        raise ConfigError(f"{what}: vehicle id must be in 1..{MAX_ENTITY_ID}")


def _split(items: Sequence[str]) -> list[str]:
    return [part for item in items for part in item.split(",") if part.strip()]


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sensor-id", type=int, required=True, help="this sensor's id, 1..4294967295")
    p.add_argument("--fleet", required=True, help="fleet name (the bus key segment)")
    add_bus_options(p)
    p.add_argument("--rate-hz", type=float, default=2.0, help="scans published per second (2)")
    p.add_argument(
        "--max-age-s", type=float, default=3.0, help="tracks older than this are not sent (3)"
    )
    p.add_argument(
        "--report-every-s",
        type=float,
        default=10.0,
        help="least time between two rejection log lines (10)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm-ca bridge",
        description="Publish a non-cooperative sensor's tracks on the swarm bus.",
    )
    sub = parser.add_subparsers(dest="kind", metavar="{adsb,remoteid}", required=True)
    adsb = sub.add_parser(
        "adsb", help="ADS-B traffic read as MAVLink ADSB_VEHICLE (autopilot or receiver)"
    )
    adsb.add_argument(
        "--mavlink",
        required=True,
        metavar="URL",
        help="udpin:H:P | udpout:H:P | tcp:H:P | tcpin:H:P | DEVICE[,BAUD]",
    )
    adsb.add_argument(
        "--icao-map",
        action="append",
        default=[],
        metavar="ICAO=VEHICLE,...",
        help="fleet transponders (own aircraft included): hex ICAO address = vehicle id",
    )
    adsb.add_argument("--system-id", type=int, help="only ADSB_VEHICLE from this MAVLink system id")
    adsb.add_argument(
        "--geometric-datum",
        choices=("msl", "hae"),
        default="msl",
        help="what the receiver's GEOMETRIC altitude is measured from (msl, as MAVLink says)",
    )
    adsb.add_argument(
        "--geoid-undulation-m",
        type=float,
        default=0.0,
        help="geoid height above the ellipsoid at the site (EGM96), for --geometric-datum hae",
    )
    _add_common(adsb)
    rid = sub.add_parser("remoteid", help="Remote ID (Open Drone ID) broadcasts")
    source = rid.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--listen",
        metavar="udp:HOST:PORT",
        help="datagrams of a 6-byte transmitter address + one ODID message or message pack",
    )
    source.add_argument(
        "--mavlink",
        metavar="URL",
        help="MAVLink OPEN_DRONE_ID_BASIC_ID / _LOCATION messages instead",
    )
    rid.add_argument(
        "--uas-map",
        action="append",
        default=[],
        metavar="UAS_ID=VEHICLE,...",
        help="fleet aircraft's Remote ID UAS IDs = vehicle ids",
    )
    rid.add_argument(
        "--geoid-undulation-m",
        type=float,
        default=0.0,
        help="geoid height above the ellipsoid at the site (EGM96): MSL = HAE - N",
    )
    rid.add_argument(
        "--pressure-offset-m",
        type=float,
        default=0.0,
        help="MSL altitude minus pressure altitude at the site (QNH correction)",
    )
    _add_common(rid)
    return parser


@dataclass(frozen=True, slots=True)
class BridgeConfig:
    """A validated command line."""

    kind: str
    sensor_id: int
    fleet: str
    bus: BusConfig
    rate_hz: float
    report_every_s: float
    mavlink: str | None
    listen: tuple[str, int] | None
    adsb: AdsbConfig | None
    remote_id: RemoteIdConfig | None
    system_id: int | None
    verbose: bool


def build_config(args: argparse.Namespace) -> BridgeConfig:
    """The configuration the options describe; ConfigError names what to fix."""
    if not 1 <= args.sensor_id <= MAX_ENTITY_ID:
        raise ConfigError(f"--sensor-id must be in 1..{MAX_ENTITY_ID}, got {args.sensor_id}")
    try:
        validate_name(args.fleet)
    except ValueError as err:
        raise ConfigError(f"--fleet: {err}") from None
    for name in ("rate_hz", "max_age_s"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"--{name.replace('_', '-')} must be > 0, got {value}")
    if not (math.isfinite(args.report_every_s) and args.report_every_s >= 0.0):
        raise ConfigError(f"--report-every-s must be >= 0, got {args.report_every_s}")
    if not args.connect and args.zenoh_config is None:
        raise ConfigError(
            "give --connect ENDPOINT (the router, e.g. tcp/127.0.0.1:7447) or --zenoh-config FILE"
        )
    for endpoint in args.connect or ():
        if _ENDPOINT.fullmatch(endpoint) is None:
            raise ConfigError(
                f"--connect: expected PROTOCOL/ADDRESS such as tcp/127.0.0.1:7447, got {endpoint!r}"
            )
    if args.zenoh_config is not None and not os.path.isfile(args.zenoh_config):
        raise ConfigError(f"--zenoh-config: no such file {str(args.zenoh_config)!r}")
    bus = bus_from(bus_table(args))
    mavlink_url = check_mavlink_url(args.mavlink) if args.mavlink is not None else None
    adsb: AdsbConfig | None = None
    remote_id: RemoteIdConfig | None = None
    listen: tuple[str, int] | None = None
    system_id: int | None = None
    try:
        if args.kind == "adsb":
            system_id = args.system_id
            if system_id is not None and not 1 <= system_id <= 255:
                raise ConfigError(f"--system-id must be in 1..255, got {system_id}")
            adsb = AdsbConfig(
                icao_to_vehicle=parse_icao_map(args.icao_map),
                max_age_s=args.max_age_s,
                geometric_datum=args.geometric_datum,
                geoid_undulation_m=args.geoid_undulation_m,
            )
        else:
            listen = parse_listen(args.listen) if args.listen is not None else None
            remote_id = RemoteIdConfig(
                uas_to_vehicle=parse_uas_map(args.uas_map),
                max_age_s=args.max_age_s,
                forget_after_s=max(30.0, args.max_age_s),
                geoid_undulation_m=args.geoid_undulation_m,
                pressure_offset_m=args.pressure_offset_m,
            )
    except ConfigError:
        raise
    except ValueError as err:
        raise ConfigError(str(err)) from None
    return BridgeConfig(
        kind=args.kind,
        sensor_id=args.sensor_id,
        fleet=args.fleet,
        bus=bus,
        rate_hz=args.rate_hz,
        report_every_s=args.report_every_s,
        mavlink=mavlink_url,
        listen=listen,
        adsb=adsb,
        remote_id=remote_id,
        system_id=system_id,
        verbose=args.verbose,
    )


# ------------------------------------------------------------------------------- running


async def run_bridge(config: BridgeConfig, *, stop: asyncio.Event | None = None) -> int:
    """Run one bridge until ``stop`` is set or SIGINT/SIGTERM; the exit status (module rule 5)."""
    stop = stop or asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    source: AdsbReceiver | RemoteIdReceiver
    closers: list[Callable[[], object]] = []
    mav: MavlinkInput | None = None
    where: str
    if config.adsb is not None:
        adsb = AdsbReceiver(config.adsb, system_id=config.system_id)
        source = adsb
        assert config.mavlink is not None
        mav = MavlinkInput(config.mavlink, lambda data, recv_ns: adsb.feed(data, recv_ns=recv_ns))
        where = f"ADSB_VEHICLE from {config.mavlink}"
    else:
        assert config.remote_id is not None
        rid = RemoteIdReceiver(config.remote_id)
        source = rid
        if config.listen is not None:
            transport, port = await open_datagrams(
                *config.listen, lambda data, recv_ns: rid.feed(data, recv_ns=recv_ns)
            )
            closers.append(transport.close)
            where = f"Remote ID datagrams on udp:{config.listen[0]}:{port}"
        else:
            assert config.mavlink is not None
            mav = MavlinkInput(
                config.mavlink,
                lambda data, recv_ns: rid.feed_mavlink_bytes(data, recv_ns=recv_ns),
            )
            where = f"OPEN_DRONE_ID messages from {config.mavlink}"
    try:
        bus = await ZenohBus.open(fleet=config.fleet, config=config.bus)
    except (BusOpenError, zenoh.ZError) as err:
        for close in closers:
            close()
        if mav is not None:
            await mav.close()
        raise BusUnavailableError(str(err)) from None
    publisher = TrackPublisher(bus, sensor_id=config.sensor_id)
    prefix = f"bridge {config.kind} sensor {config.sensor_id}"
    rejection_log = RejectionLog(
        interval_ns=round(config.report_every_s * 1e9), prefix=prefix, logger=_LOG
    )
    try:
        publisher.declare()
        if mav is not None:
            mav.start()
        print(
            f"swarm-ca {prefix}: publishing {track_key(config.fleet, config.sensor_id)} "
            f"at {config.rate_hz:g} Hz from {where}",
            flush=True,
        )
        await publish_scans(
            source, publisher, rate_hz=config.rate_hz, stop=stop, rejection_log=rejection_log
        )
    finally:
        if mav is not None:
            await mav.close()
        for close in closers:
            close()
        await bus.close()
    rejected = {r.value: n for r, n in sorted(source.rejections.totals().items())}
    print(
        f"swarm-ca {prefix} stopped: {publisher.reports} reports, {publisher.tracks} tracks "
        f"published; rejected {source.rejections.total} {rejected}",
        flush=True,
    )
    return 0


def main(argv: Sequence[str]) -> int:
    """Run ``swarm-ca bridge ...``; returns the exit status (module rule 5)."""
    try:
        args = _parser().parse_args(list(argv))
    except SystemExit as done:  # argparse exits 2 on a usage error, 0 after --help
        return int(done.code) if isinstance(done.code, int) else 2
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        config = build_config(args)
        return asyncio.run(run_bridge(config))
    except ConfigError as err:
        print(f"swarm-ca bridge {args.kind}: {err}", file=sys.stderr, flush=True)
        return 2
    except BusUnavailableError as err:
        print(f"swarm-ca bridge {args.kind}: {err}", file=sys.stderr, flush=True)
        return 3
