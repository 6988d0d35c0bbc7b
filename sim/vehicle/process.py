"""The simulated vehicle as a process: ``python -m sim.vehicle --personality copter ...``.

The I/O shell around :class:`sim.vehicle.core.VehicleCore`: one ``selectors`` loop, no threads,
the monotonic clock. It wakes when bytes arrive or the core has something due (physics runs at
50 Hz), so ten or more vehicles fit on two cores. SIGTERM and SIGINT end it cleanly (exit 0).
It prints one line saying where it listens, then only warnings.

Links (``--mavlink``, repeatable), as pymavlink/MAVProxy spell them:
``udpin:HOST:PORT`` (listen; answer every peer heard in the last 10 s), ``udpout:HOST:PORT``
(send there, hear the replies), ``tcpin:HOST:PORT`` (server, any number of clients),
``tcp:HOST:PORT``
(connect, reconnecting every second), ``DEVICE[,BAUD]`` (a serial device or pseudo-terminal).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import math
import os
import selectors
import signal
import socket
import sys
import termios
import time
import tty
from collections.abc import Sequence
from dataclasses import replace
from types import FrameType

import numpy as np

from sim.vehicle.core import TrafficTarget, VehicleConfig, VehicleCore
from sim.vehicle.mission import GeoPoint, Route
from sim.vehicle.personality import PERSONALITIES
from sim.vehicle.plant import PRESETS

_PEER_TIMEOUT_S = 10.0
_FileObj = socket.socket | int


class _Link:
    """One transport: readable file objects, and a way to send one message to every peer."""

    url: str

    def files(self) -> list[_FileObj]:
        raise NotImplementedError

    def on_readable(self, fileobj: _FileObj) -> list[bytes]:
        raise NotImplementedError

    def send(self, datagrams: list[bytes]) -> None:
        raise NotImplementedError

    def poll(self, now_s: float) -> None:
        """Periodic housekeeping (reconnects)."""

    def close(self) -> None:
        raise NotImplementedError


def _hostport(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


class _UdpLink(_Link):
    def __init__(self, url: str, *, listen: bool) -> None:
        self.url = url
        addr = _hostport(url.split(":", 1)[1])
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self._fixed: tuple[str, int] | None = None
        if listen:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind(addr)
        else:
            self._fixed = addr
        self._peers: dict[tuple[str, int], float] = {}

    def files(self) -> list[_FileObj]:
        return [self.sock]

    def on_readable(self, fileobj: _FileObj) -> list[bytes]:
        out = []
        for _ in range(64):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP port unreachable from a peer that went away
                break
            if self._fixed is None:
                self._peers[addr] = time.monotonic()
            out.append(data)
        return out

    def send(self, datagrams: list[bytes]) -> None:
        targets = [self._fixed] if self._fixed is not None else list(self._peers)
        for addr in targets:
            for d in datagrams:
                try:
                    self.sock.sendto(d, addr)
                except OSError:
                    break

    def poll(self, now_s: float) -> None:
        for addr, seen in list(self._peers.items()):
            if now_s - seen > _PEER_TIMEOUT_S:
                del self._peers[addr]

    def close(self) -> None:
        self.sock.close()


class _TcpServerLink(_Link):
    def __init__(self, url: str) -> None:
        self.url = url
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(_hostport(url.split(":", 1)[1]))
        self.listener.listen(4)
        self.listener.setblocking(False)
        self.clients: list[socket.socket] = []
        self.changed = False

    def files(self) -> list[_FileObj]:
        return [self.listener, *self.clients]

    def on_readable(self, fileobj: _FileObj) -> list[bytes]:
        if fileobj is self.listener:
            try:
                conn, _ = self.listener.accept()
            except OSError:
                return []
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.clients.append(conn)
            self.changed = True
            return []
        assert isinstance(fileobj, socket.socket)
        try:
            data = fileobj.recv(65535)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            data = b""
        if not data:
            self._drop(fileobj)
            return []
        return [data]

    def _drop(self, conn: socket.socket) -> None:
        if conn in self.clients:
            self.clients.remove(conn)
            self.changed = True
        conn.close()

    def send(self, datagrams: list[bytes]) -> None:
        blob = b"".join(datagrams)
        for conn in list(self.clients):
            try:
                conn.send(blob)  # a full buffer drops the rest: telemetry is latest-only
            except (BlockingIOError, InterruptedError):
                pass
            except OSError:
                self._drop(conn)

    def close(self) -> None:
        for c in self.clients:
            c.close()
        self.listener.close()


class _TcpClientLink(_Link):
    def __init__(self, url: str) -> None:
        self.url = url
        self.addr = _hostport(url.split(":", 1)[1])
        self.sock: socket.socket | None = None
        self._next_try_s = 0.0
        self.changed = False

    def files(self) -> list[_FileObj]:
        return [] if self.sock is None else [self.sock]

    def poll(self, now_s: float) -> None:
        if self.sock is not None or now_s < self._next_try_s:
            return
        self._next_try_s = now_s + 1.0
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            s.settimeout(0.5)
            s.connect(self.addr)
        except OSError:
            s.close()
            return
        s.setblocking(False)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock = s
        self.changed = True

    def on_readable(self, fileobj: _FileObj) -> list[bytes]:
        assert self.sock is not None
        try:
            data = self.sock.recv(65535)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            data = b""
        if not data:
            self.sock.close()
            self.sock = None
            self.changed = True
            return []
        return [data]

    def send(self, datagrams: list[bytes]) -> None:
        if self.sock is None:
            return
        try:
            self.sock.send(b"".join(datagrams))
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self.sock.close()
            self.sock = None
            self.changed = True

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()


class _SerialLink(_Link):
    def __init__(self, url: str) -> None:
        self.url = url
        device, _, baud = url.partition(",")
        self.fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        if os.isatty(self.fd):
            tty.setraw(self.fd)
            if baud:
                attrs = termios.tcgetattr(self.fd)
                speed = getattr(termios, f"B{int(baud)}", None)
                if speed is not None:
                    attrs[4] = attrs[5] = speed
                    termios.tcsetattr(self.fd, termios.TCSANOW, attrs)

    def files(self) -> list[_FileObj]:
        return [self.fd]

    def on_readable(self, fileobj: _FileObj) -> list[bytes]:
        try:
            data = os.read(self.fd, 4096)
        except BlockingIOError:
            return []
        except OSError as exc:
            if exc.errno == errno.EIO:  # the other end of a pty is closed
                return []
            raise
        return [data] if data else []

    def send(self, datagrams: list[bytes]) -> None:
        blob = b"".join(datagrams)
        # A full line buffer drops telemetry rather than queueing it.
        with contextlib.suppress(OSError):
            os.write(self.fd, blob)

    def close(self) -> None:
        os.close(self.fd)


def open_link(url: str) -> _Link:
    """A transport from a pymavlink-style connection string."""
    if url.startswith("udpin:"):
        return _UdpLink(url, listen=True)
    if url.startswith(("udpout:", "udp:")):
        return _UdpLink(url, listen=False)
    if url.startswith("tcpin:"):
        return _TcpServerLink(url)
    if url.startswith("tcp:"):
        return _TcpClientLink(url)
    return _SerialLink(url)


# --------------------------------------------------------------------------------- CLI
def _parse_traffic(text: str) -> TrafficTarget:
    parts = text.split(",")
    if len(parts) != 7:
        raise argparse.ArgumentTypeError(
            "traffic is ICAO,CALLSIGN,LAT,LON,ALT_MSL_M,COURSE_DEG,SPEED_MPS"
        )
    icao = int(parts[0], 0)
    lat, lon, alt, course, speed = (float(p) for p in parts[2:])
    return TrafficTarget(icao, parts[1], GeoPoint(lat, lon, alt), course, speed)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m sim.vehicle``."""
    p = argparse.ArgumentParser(
        prog="python -m sim.vehicle",
        description="A simulated ArduCopter / ArduPlane / PX4 vehicle speaking MAVLink 2.",
    )
    p.add_argument("--personality", choices=sorted(PERSONALITIES), default="copter")
    p.add_argument("--sysid", type=int, default=1, help="MAV_SYSID, 1..255 (default 1)")
    p.add_argument("--compid", type=int, default=1, help="component id (default 1, autopilot)")
    p.add_argument(
        "--mavlink",
        action="append",
        metavar="URL",
        help="udpin:H:P | udpout:H:P | tcpin:H:P | tcp:H:P | DEVICE[,BAUD]; "
        "repeatable (default udpin:127.0.0.1:14550)",
    )
    p.add_argument(
        "--home",
        type=GeoPoint.parse,
        metavar="LAT,LON,ALT",
        help="home, altitude MSL (default: the route's first waypoint, 0 m)",
    )
    p.add_argument("--preset", choices=sorted(PRESETS), default="ideal")
    p.add_argument(
        "--calm",
        action="store_true",
        help="the preset's responses without its wind, noise and link impairments",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (noise, gusts, loss)")
    route = p.add_mutually_exclusive_group()
    route.add_argument(
        "--route", metavar="LAT,LON:LAT,LON", help="back-and-forth legs between two waypoints"
    )
    route.add_argument(
        "--leg",
        metavar="LAT,LON,COURSE_DEG,LENGTH_M",
        help="back-and-forth legs of LENGTH_M centred on LAT,LON, the first "
        "flown along COURSE_DEG (true, clockwise from north)",
    )
    p.add_argument(
        "--route-alt-m",
        type=float,
        default=50.0,
        help="altitude of the legs above home (default 50)",
    )
    p.add_argument(
        "--speed-mps",
        type=float,
        default=14.0,
        help="cruise speed: copter WPNAV_SPEED, plane AIRSPEED_CRUISE (default 14)",
    )
    p.add_argument(
        "--start-in-auto",
        action="store_true",
        help="start armed and airborne at the first waypoint, in the mission mode",
    )
    p.add_argument(
        "--traffic",
        action="append",
        type=_parse_traffic,
        default=[],
        metavar="ICAO,CALLSIGN,LAT,LON,ALT,COURSE_DEG,SPEED_MPS",
        help="ADS-B traffic to forward as ADSB_VEHICLE (repeatable)",
    )
    p.add_argument("--wind-ned", metavar="N,E", help="mean wind towards N,E m/s (overrides)")
    p.add_argument(
        "--arm-delay-s",
        type=float,
        default=0.0,
        help="pre-arm checks fail for this long after boot (default 0)",
    )
    return p


def config_from_args(args: argparse.Namespace) -> VehicleConfig:
    """The vehicle configuration the command line describes."""
    personality = PERSONALITIES[args.personality]
    preset = PRESETS[args.preset]()
    if args.calm:
        preset = preset.calm()
    if args.wind_ned:
        n, e = (float(x) for x in args.wind_ned.split(","))
        preset = replace(preset, wind=replace(preset.wind, mean_ned_mps=(n, e, 0.0)))
    route: Route | None = None
    if args.route:
        a_text, _, b_text = args.route.partition(":")
        a, b = GeoPoint.parse(a_text), GeoPoint.parse(b_text)
        route = Route(a, b, args.route_alt_m)
    elif args.leg:
        lat, lon, course, length = (float(x) for x in args.leg.split(","))
        route = Route.leg(
            GeoPoint(lat, lon, 0.0), course_deg=course, length_m=length, alt_rel_m=args.route_alt_m
        )
    home = args.home
    if home is None:
        home = (
            GeoPoint(route.a.lat_deg, route.a.lon_deg, 0.0)
            if route
            else GeoPoint(35.0, -117.0, 600.0)
        )
    from sim.vehicle.core import AutopilotTimings

    return VehicleConfig(
        personality=personality,
        system_id=args.sysid,
        component_id=args.compid,
        home=home,
        preset=preset,
        timings=AutopilotTimings(arm_ready_s=args.arm_delay_s),
        cruise_speed_mps=args.speed_mps,
        route=route,
        start_in_auto=args.start_in_auto,
        traffic=tuple(args.traffic),
    )


def run(config: VehicleConfig, urls: Sequence[str], *, seed: int) -> int:
    """Serve ``config`` on ``urls`` until SIGTERM/SIGINT; the exit status."""
    stop = False

    def on_signal(signum: int, frame: FrameType | None) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    links = [open_link(u) for u in urls]
    sel = selectors.DefaultSelector()
    registered: dict[_FileObj, _Link] = {}

    def sync() -> None:
        current = {f: link for link in links for f in link.files()}
        for f in list(registered):
            if f not in current:
                sel.unregister(f)
                del registered[f]
        for f, link in current.items():
            if f not in registered:
                sel.register(f, selectors.EVENT_READ, data=(link, f))
                registered[f] = link

    now = time.monotonic()
    core = VehicleCore(config, rng=np.random.default_rng(seed), now_s=now, unix_time_s=time.time())
    for link in links:
        link.poll(now)
    sync()
    p = config.personality
    print(
        f"sim.vehicle: {p.name} sysid {config.system_id} on {', '.join(urls)} "
        f"(preset {config.preset.name}, mode {core.mode_name})",
        flush=True,
    )
    try:
        while not stop:
            now = time.monotonic()
            timeout = min(max(core.next_deadline_s() - now, 0.0), 0.05)
            for key, _ in sel.select(timeout):
                # registered with (link, file object) as its data: the key's own fileobj is
                # typed as any file-descriptor-like, the link takes only its own kinds.
                source: _Link
                fileobj: _FileObj
                source, fileobj = key.data
                for data in source.on_readable(fileobj):
                    core.receive_data(data, time.monotonic())
            now = time.monotonic()
            core.advance(now)
            out = core.data_to_send(now)
            if out:
                for link in links:
                    link.send(out)
            for link in links:
                link.poll(now)
            sync()
    finally:
        sel.close()
        for link in links:
            link.close()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sim.vehicle``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
    except ValueError as exc:
        parser.error(str(exc))
    urls = args.mavlink or ["udpin:127.0.0.1:14550"]
    if not math.isfinite(args.speed_mps) or args.speed_mps <= 0:
        parser.error("--speed-mps must be > 0")
    try:
        return run(config, urls, seed=args.seed)
    except OSError as exc:
        print(f"sim.vehicle: {exc}", file=sys.stderr)
        return 1
