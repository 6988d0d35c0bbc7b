"""``swarm-ca demo``: a real multi-process trial of the swarm on loopback, in three modes.

It starts, as separate processes, a Zenoh router (``swarm-ca router``), simulated ArduCopter
vehicles (``python -m sim.vehicle``) flying back-and-forth route-surveillance legs, an agent
(``swarm-ca agent``) per aircraft that has a companion computer, and in the centralised and
mixed modes the ground station (``swarm-ca gcs``). It flies the head-on intruder itself (its
sensor tracks are published by this process); the ADS-B intruder of the mixed mode is traffic
that vehicle 7's simulator reports (``--traffic``).
The legs are laid out for encounters that would collide without avoidance, far apart:

- **head-on**: two aircraft on one leg, 180 degrees out of phase (Ch. IV §2.1);
- **three-ship**: three aircraft on legs 120 degrees apart through one point;
- **intruder**: one aircraft against a non-cooperative intruder flying its leg the other way;
- **adsb** (mixed mode): one aircraft against an intruder its autopilot hears on ADS-B.

Modes (``--mode``):

- ``decentralised``: every aircraft has an agent deciding its own avoidance; the intruder's
  true position is published as a track (a perfect sensor).
- ``centralised``: the ground station decides for everyone and publishes the commands; every
  agent flies them (and would take over if the ground station were lost); the intruder is seen
  by the simulated sensor (``sim.sensor``, a radar on the aircraft it meets).
- ``mixed``: aircraft 1 and 5 decide alone, 2, 4 and 6 follow the ground station, 3 and 7 have
  no companion computer and are flown by the ground station over its MAVLink link (one
  connection, two system ids); intruders come through the simulated sensor and, for aircraft
  7, through ADS-B (``ADSB_VEHICLE`` from its autopilot, bridged to tracks by the ground station).

The demo watches the bus, prints progress, and at the end prints a per-pair table (minimum
lateral separation, minimum slant range, CPA time, time in avoidance, deviation from the route)
and who flew each aircraft's avoidance, and writes PNG plots and a rerun recording. It stops
every process it started, by PID, also on Ctrl-C.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.sensor import Mount, SimulatedSensor
from sim.sensor import preset as sensor_preset
from sim.vehicle.spawn import free_port
from swarm_ca.io.bus import BusOpenError, ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.capture import Capture, Sample
from swarm_ca.io.keys import Category, parse_key
from swarm_ca.io.messages import (
    Command,
    Encoder,
    Intent,
    Rejected,
    Track,
    TrackReport,
    VehicleState,
    decode,
)
from swarm_ca.io.world import Origin

ORIGIN = Origin(39.7800, -84.0800, 300.0)  # near Wright-Patterson AFB, where AFIT flew
FLEET = "demo"
ROUTE_ALT_M = 50.0
SPEED_MPS = 14.0
LEG_M = 1000.0
INTRUDER_SENSOR_ID = 900
INTRUDER_TRACK_ID = 1


@dataclass(frozen=True, slots=True)
class Leg:
    """A back-and-forth route-surveillance leg: centre (ENU m), first course, length."""

    vehicle_id: int
    group: str
    centre_enu_m: tuple[float, float]
    course_deg: float
    """True course of the first pass, clockwise from north."""
    role: str = "agent"
    """"agent" (decides alone), "follow" (an agent following the ground station) or "bridged"
    (no companion computer: the ground station flies it over its MAVLink link)."""


MODES = ("decentralised", "centralised", "mixed")
DEFAULT_GROUPS = {
    "decentralised": ("head-on", "three-ship", "intruder"),
    "centralised": ("head-on", "three-ship", "intruder"),
    "mixed": ("head-on", "three-ship", "intruder", "adsb"),
}
MIXED_ROLES = {1: "agent", 2: "follow", 3: "bridged", 4: "follow", 5: "agent", 6: "follow"}
MIXED_ROLES[7] = "bridged"
ROLE_NAMES = {"agent": "own agent", "follow": "agent following GCS", "bridged": "GCS MAVLink"}


def layout(
    groups: Sequence[str] = DEFAULT_GROUPS["decentralised"], mode: str = "decentralised"
) -> list[Leg]:
    """The demo's legs and who flies each (module docstring)."""
    legs = {
        "head-on": [Leg(1, "head-on", (0.0, 0.0), 0.0), Leg(2, "head-on", (0.0, 0.0), 180.0)],
        "three-ship": [
            Leg(3, "three-ship", (2500.0, 0.0), 0.0),
            Leg(4, "three-ship", (2500.0, 0.0), 120.0),
            Leg(5, "three-ship", (2500.0, 0.0), 240.0),
        ],
        "intruder": [Leg(6, "intruder", (5000.0, 0.0), 90.0)],
        "adsb": [Leg(7, "adsb", (7500.0, 0.0), 90.0)],
    }
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    out = []
    for g in groups:
        for leg in legs[g]:
            role = {"decentralised": "agent", "centralised": "follow"}.get(
                mode, MIXED_ROLES[leg.vehicle_id]
            )
            out.append(Leg(leg.vehicle_id, leg.group, leg.centre_enu_m, leg.course_deg, role))
    return out


@dataclass(slots=True)
class Intruder:
    """A non-cooperative aircraft flying straight, seen by a perfect sensor."""

    start_enu_m: np.ndarray
    vel_enu_mps: np.ndarray

    def position(self, t_s: float) -> np.ndarray:
        """ENU position at ``t_s`` after the start."""
        pos: np.ndarray = self.start_enu_m + self.vel_enu_mps * t_s
        return pos


def intruder_for(leg: Leg, leg_m: float = LEG_M) -> Intruder:
    """Head-on to ``leg``'s first pass, meeting it at the leg's centre."""
    c = math.radians(leg.course_deg)
    along = np.array([math.sin(c), math.cos(c), 0.0])
    centre = np.array([leg.centre_enu_m[0], leg.centre_enu_m[1], ROUTE_ALT_M])
    return Intruder(centre + along * (leg_m / 2.0), -along * SPEED_MPS)


@dataclass(slots=True)
class Proc:
    """A child process the demo started (and must stop)."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    log_start: int = 0
    """Where this process's output begins in ``log_path`` (a restart appends to its log)."""

    def output(self) -> str:
        """What this process has written to its log so far."""
        with self.log_path.open("rb") as fh:
            fh.seek(self.log_start)
            return fh.read().decode(errors="replace")


@dataclass(slots=True)
class Recording:
    """What the demo saw on the bus: positions and avoidance per vehicle over time."""

    t_s: dict[int, list[float]] = field(default_factory=dict)
    pos: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    conflict_t: dict[int, list[float]] = field(default_factory=dict)
    avoiding_t: dict[int, list[float]] = field(default_factory=dict)
    sense: dict[int, list[int]] = field(default_factory=dict)
    following_t: dict[int, list[float]] = field(default_factory=dict)
    """Ticks at which an agent flew the ground station's command (its Intent says so)."""
    own_t: dict[int, list[float]] = field(default_factory=dict)
    """Ticks at which an agent flew its own decision."""
    gcs_conflict_t: dict[int, list[float]] = field(default_factory=dict)
    """Ticks at which the ground station commanded an aircraft in conflict."""
    intruders: dict[str, tuple[list[float], list[tuple[float, float, float]]]] = field(
        default_factory=dict
    )
    """Non-cooperative aircraft by name ("intruder", "adsb"): their true positions."""
    tracks_seen: dict[str, int] = field(default_factory=dict)
    """Track reports received on the bus, by track source ("sim", "adsb", ...)."""
    rejected: int = 0

    def intruder(self, name: str) -> tuple[list[float], list[tuple[float, float, float]]]:
        """The (times, positions) lists of one intruder, created on first use."""
        return self.intruders.setdefault(name, ([], []))


ADSB_ICAO = 0xA0B0C7
SENSOR_ID = INTRUDER_SENSOR_ID
ADSB_SENSOR_ID = 910


class Demo:
    """Starts the processes, watches the bus, reports (module docstring)."""

    def __init__(
        self,
        out: Path,
        *,
        duration_s: float,
        preset: str,
        groups: Sequence[str] | None = None,
        leg_m: float = LEG_M,
        agent_args: Sequence[str] = (),
        mode: str = "decentralised",
        sensor: str | None = None,
    ) -> None:
        self.out = out
        self.duration_s = duration_s
        self.preset = preset
        self.leg_m = leg_m
        self.mode = mode
        self.agent_args = list(agent_args)
        self.procs: list[Proc] = []
        self.legs = layout(DEFAULT_GROUPS[mode] if groups is None else groups, mode)
        self.router_port = free_port(kind=socket.SOCK_STREAM)
        # Every UDP port of the trial at once, held until all are chosen: ports picked one by
        # one can repeat, and two simulated vehicles on one port would swap their agents.
        udp = _distinct_udp_ports(len(self.legs) + 1)
        self.hub_port = udp[0]
        self.vehicle_ports = dict(zip((leg.vehicle_id for leg in self.legs), udp[1:], strict=True))
        self.rec = Recording()
        self.t0_ns = 0
        single = [leg for leg in self.legs if leg.group == "intruder"]
        self.intruder = intruder_for(single[0], leg_m) if single else None
        self.intruder_leg = single[0] if single else None
        self.sensor_preset = sensor or (None if mode == "decentralised" else "realistic")
        """The simulated sensor that sees the intruder (``sim.sensor`` preset); None: its true
        state is published as a track (the decentralised default)."""
        self.garbage = False
        """Publish bad input on every key kind during the trial (the agents must reject it)."""
        self.kill_at: dict[int, float] = {}
        """Agents to SIGKILL during the trial: vehicle id -> trial time (s)."""
        self.killed_at_ns: dict[int, int] = {}
        self.presence_left_ns: dict[int, int] = {}
        self.gcs_outage: tuple[float, float] | None = None
        """Trial times (s) at which the ground station is killed (SIGKILL) and restarted."""
        self.gcs_events: list[tuple[float, str]] = []
        self.view_save: Path | None = None
        self.view_port: int | None = None

    @property
    def has_gcs(self) -> bool:
        """Whether the mode runs a ground station."""
        return self.mode != "decentralised"

    @property
    def bridged(self) -> list[Leg]:
        """Aircraft flown by the ground station over its MAVLink link."""
        return [leg for leg in self.legs if leg.role == "bridged"]

    # ------------------------------------------------------------------------------ processes
    def spawn(self, name: str, args: Sequence[str]) -> Proc:
        """Start a child process whose output goes to ``logs/<name>.log``; :meth:`stop` ends it."""
        log_path = self.out / "logs" / f"{name}.log"
        log_path.parent.mkdir(parents=True, exist_ok=True)
        # A trial's logs are its own (an earlier trial's lines in the same folder would pass for
        # this one's start-up lines); a process restarted within the trial appends to its log.
        restart = any(p.name == name for p in self.procs)
        fh = log_path.open("ab" if restart else "wb")
        start = fh.tell()
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        popen = subprocess.Popen(list(args), stdout=fh, stderr=subprocess.STDOUT, env=env)
        fh.close()
        proc = Proc(name, popen, log_path, start)
        self.procs.append(proc)
        return proc

    def wait_for_line(self, proc: Proc, text: str, timeout_s: float) -> None:
        """Wait until ``proc`` itself writes ``text``; RuntimeError if it exits or times out."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.popen.poll() is not None:
                raise RuntimeError(
                    f"{proc.name} exited ({proc.popen.returncode}); see {proc.log_path}"
                )
            if text in proc.output():
                return
            time.sleep(0.05)
        raise RuntimeError(
            f"{proc.name} did not start within {timeout_s:.0f} s; see {proc.log_path}"
        )

    @property
    def endpoint(self) -> str:
        """The router's endpoint."""
        return f"tcp/127.0.0.1:{self.router_port}"

    def _origin_arg(self) -> str:
        return f"{ORIGIN.lat_deg},{ORIGIN.lon_deg},{ORIGIN.alt_msl_m}"

    def _vehicle_args(self, leg: Leg, mavlink: str) -> list[str]:
        lat, lon, _ = ORIGIN.to_geodetic(np.array([[*leg.centre_enu_m, 0.0]]))
        args = [
            sys.executable,
            "-m",
            "sim.vehicle",
            "--personality",
            "copter",
            "--sysid",
            str(leg.vehicle_id),
            "--mavlink",
            mavlink,
            "--leg",
            f"{lat[0]:.8f},{lon[0]:.8f},{leg.course_deg},{self.leg_m}",
            "--home",
            f"{lat[0]:.8f},{lon[0]:.8f},{ORIGIN.alt_msl_m}",
            "--route-alt-m",
            str(ROUTE_ALT_M),
            "--speed-mps",
            str(SPEED_MPS),
            "--start-in-auto",
            "--preset",
            self.preset,
            "--seed",
            str(leg.vehicle_id),
        ]
        if leg.group == "adsb":
            # Its autopilot hears an intruder on ADS-B, flying the leg head-on from its far end;
            # both start when the vehicle boots, so they meet at the leg's centre.
            intruder = intruder_for(leg, self.leg_m)
            ilat, ilon, ialt = ORIGIN.to_geodetic(intruder.start_enu_m[None, :])
            course = (leg.course_deg + 180.0) % 360.0
            args += [
                "--traffic",
                f"{ADSB_ICAO},INTRUDR,{ilat[0]:.8f},{ilon[0]:.8f},{ialt[0]:.2f},"
                f"{course},{SPEED_MPS}",
            ]
        return args

    def start_gcs(self) -> Proc:
        """The ground station (also after an outage): bus, MAVLink hub, ADS-B bridge, view."""
        args = [
            sys.executable,
            "-m",
            "swarm_ca",
            "gcs",
            "--fleet",
            FLEET,
            "--connect",
            self.endpoint,
            "--origin",
            self._origin_arg(),
        ]
        if self.bridged:
            args += [
                "--mavlink",
                f"udpin:127.0.0.1:{self.hub_port}",
                "--mavlink-vehicles",
                ",".join(f"{leg.vehicle_id}={leg.vehicle_id}" for leg in self.bridged),
                "--adsb-sensor-id",
                str(ADSB_SENSOR_ID),
            ]
        if self.view_save is not None:
            args += ["--save-view", str(self.view_save)]
        if self.view_port is not None:
            args += ["--view-port", str(self.view_port)]
        proc = self.spawn("gcs", args)
        self.wait_for_line(proc, "ground station", 20.0)
        return proc

    def start(self) -> None:
        """Router, ground station, vehicles, agents (in that order)."""
        exe = sys.executable
        router = self.spawn("router", [exe, "-m", "swarm_ca", "router", "--listen", self.endpoint])
        self.wait_for_line(router, "listening", 20.0)
        if self.has_gcs:
            self.start_gcs()
        ports = {}
        vehicles = []
        for leg in self.legs:
            if leg.role == "bridged":
                # One ground-station radio for every bridged aircraft (several system ids).
                mavlink = f"udpout:127.0.0.1:{self.hub_port}"
            else:
                ports[leg.vehicle_id] = port = self.vehicle_ports[leg.vehicle_id]
                mavlink = f"udpin:127.0.0.1:{port}"
            vehicles.append(
                self.spawn(f"vehicle-{leg.vehicle_id}", self._vehicle_args(leg, mavlink))
            )
        for proc in vehicles:
            self.wait_for_line(proc, "sim.vehicle:", 20.0)
        for leg in self.legs:
            if leg.role == "bridged":
                continue
            extra = ["--no-follow-gcs"] if self.has_gcs and leg.role == "agent" else []
            self.spawn(
                f"agent-{leg.vehicle_id}",
                [
                    exe,
                    "-m",
                    "swarm_ca",
                    "agent",
                    "--vehicle-id",
                    str(leg.vehicle_id),
                    "--fleet",
                    FLEET,
                    "--mavlink",
                    f"udpout:127.0.0.1:{ports[leg.vehicle_id]}",
                    "--system-id",
                    str(leg.vehicle_id),
                    "--connect",
                    self.endpoint,
                    "--origin",
                    self._origin_arg(),
                    "--log",
                    str(self.out / "logs" / f"agent-{leg.vehicle_id}.tlog"),
                    *extra,
                    *self.agent_args,
                ],
            )

    def stop(self) -> None:
        """SIGTERM every child by PID, then SIGKILL what lingers."""
        for proc in reversed(self.procs):
            if proc.popen.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.popen.pid, signal.SIGTERM)
        deadline = time.monotonic() + 8.0
        for proc in reversed(self.procs):
            try:
                proc.popen.wait(max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.popen.pid, signal.SIGKILL)
                proc.popen.wait(5.0)

    # ------------------------------------------------------------------------------- watching
    async def watch(self) -> None:
        """Follow the bus until the trial is over; fly the intruder and its sensor meanwhile."""
        bus = await ZenohBus.open(
            fleet=FLEET, config=BusConfig(mode="client", connect=(self.endpoint,))
        )
        capture = Capture()
        for category in (Category.STATE, Category.INTENT, Category.CMD, Category.TRACK):
            bus.subscribe(capture, category=category)
        encoder = Encoder(sender_id=SENSOR_ID)
        n = len(self.legs)
        try:
            # The trial's clock starts when every aircraft is on the bus.
            deadline = time.monotonic() + 60.0
            seen: set[int] = set()
            while len(seen) < n:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"only aircraft {sorted(seen)} came up; see {self.out}/logs")
                for s in capture.drain():
                    key = parse_key(s.key, fleet=FLEET)
                    if key is not None and key.category is Category.STATE:
                        seen.add(key.entity_id)
                await asyncio.sleep(0.1)
            print(f"all {n} aircraft up; flying for {self.duration_s:.0f} s", flush=True)
            self.t0_ns = time.time_ns()
            sensor = self._sensor(encoder)
            last_print = 0.0
            watch = asyncio.ensure_future(self._watch_presence(bus))
            while (t := (time.time_ns() - self.t0_ns) * 1e-9) < self.duration_s:
                if self.intruder is not None:
                    self._publish_intruder(bus, encoder, sensor, t)
                if self.garbage:
                    _publish_garbage(bus, time.time_ns())
                self._kill_due(t)
                self._gcs_outage_due(t)
                self._record(capture.drain())
                if t - last_print >= 5.0:
                    last_print = t
                    print(self._progress(t), flush=True)
                await asyncio.sleep(0.1)
            watch.cancel()
        finally:
            await bus.close()

    def _sensor(self, encoder: Encoder) -> SimulatedSensor | None:
        """The simulated sensor on the intruder's target aircraft (None: the perfect track)."""
        if self.intruder is None or self.sensor_preset is None:
            return None
        return SimulatedSensor(
            sensor_preset(self.sensor_preset),
            encoder=encoder,
            origin=ORIGIN,
            rng=np.random.default_rng(2009),
            start_ns=self.t0_ns,
        )

    def _kill_due(self, t_s: float) -> None:
        for vid, at_s in list(self.kill_at.items()):
            if t_s >= at_s and vid not in self.killed_at_ns:
                proc = next(p for p in self.procs if p.name == f"agent-{vid}")
                os.kill(proc.popen.pid, signal.SIGKILL)
                self.killed_at_ns[vid] = time.time_ns()
                print(f"t = {t_s:5.1f} s: agent {vid} killed (SIGKILL)", flush=True)

    def _gcs_outage_due(self, t_s: float) -> None:
        if self.gcs_outage is None or not self.has_gcs:
            return
        down, up = self.gcs_outage
        events = {e for _, e in self.gcs_events}
        if t_s >= down and "killed" not in events:
            proc = next(p for p in self.procs if p.name == "gcs" and p.popen.poll() is None)
            os.kill(proc.popen.pid, signal.SIGKILL)
            proc.popen.wait(5.0)
            self.gcs_events.append((t_s, "killed"))
            print(f"t = {t_s:5.1f} s: ground station killed (SIGKILL)", flush=True)
        elif t_s >= up and "killed" in events and "restarted" not in events:
            self.start_gcs()
            self.gcs_events.append(((time.time_ns() - self.t0_ns) * 1e-9, "restarted"))
            print(f"t = {t_s:5.1f} s: ground station restarted", flush=True)

    async def _watch_presence(self, bus: ZenohBus) -> None:
        async for event in bus.watch_presence():
            if not event.alive and event.member.role == "agent":
                self.presence_left_ns.setdefault(event.member.entity_id, time.time_ns())

    def _publish_intruder(
        self, bus: ZenohBus, encoder: Encoder, sensor: SimulatedSensor | None, t_s: float
    ) -> None:
        assert self.intruder is not None
        now = time.time_ns()
        p = self.intruder.position(t_s)
        v = self.intruder.vel_enu_mps
        times, positions = self.rec.intruder("intruder")
        times.append(t_s)
        positions.append((float(p[0]), float(p[1]), float(p[2])))
        if sensor is None:
            self._publish_perfect_track(bus, encoder, p, v, now)
            return
        # The sensor rides on the aircraft the intruder meets (its latest state on the bus).
        assert self.intruder_leg is not None
        platform = self._latest_enu(self.intruder_leg.vehicle_id)
        if platform is not None:
            while sensor.next_scan_ns <= now:
                scan_ns = sensor.next_scan_ns
                t_scan = (scan_ns - self.t0_ns) * 1e-9
                mount_pos, mount_vel = platform
                sensor.scan(
                    scan_ns,
                    target_ids=[1],
                    pos_enu_m=self.intruder.position(t_scan)[None, :],
                    vel_enu_mps=v[None, :],
                    mount=Mount.on_platform(mount_pos, mount_vel),
                )
        for release in sensor.poll(now):
            bus.publish(release.payload, category=Category.TRACK, entity_id=sensor.sensor_id)

    def _latest_enu(self, vid: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The latest recorded position and velocity (finite difference) of one aircraft."""
        t, p = self.rec.t_s.get(vid, []), self.rec.pos.get(vid, [])
        if len(t) < 2 or t[-1] <= t[-2]:
            return None
        v = (np.array(p[-1]) - np.array(p[-2])) / (t[-1] - t[-2])
        if not np.any(v):
            return None
        return np.array(p[-1]), v

    def _publish_perfect_track(
        self, bus: ZenohBus, encoder: Encoder, p: np.ndarray, v: np.ndarray, now: int
    ) -> None:
        lat, lon, alt = ORIGIN.to_geodetic(p[None, :])
        track = Track(
            track_id=INTRUDER_TRACK_ID,
            lat_deg=float(lat[0]),
            lon_deg=float(lon[0]),
            alt_msl_m=float(alt[0]),
            vel_ned_mps=(float(v[1]), float(v[0]), float(-v[2])),
            pos_sigma_h_m=1.0,
            pos_sigma_v_m=1.0,
            vel_sigma_h_mps=0.2,
            vel_sigma_v_mps=0.2,
            t_valid_ns=now,
            source="sim",
        )
        report = TrackReport(sensor_id=SENSOR_ID, stamp_ns=now, tracks=(track,))
        bus.publish(encoder.encode(report), category=Category.TRACK, entity_id=SENSOR_ID)

    def _record(self, samples: Sequence[Sample]) -> None:
        for s in samples:
            key = parse_key(s.key, fleet=FLEET)
            if key is None:
                continue
            try:
                msg = decode(s.payload, category=key.category, key_id=key.entity_id)
            except Rejected:
                self.rec.rejected += 1
                continue
            t = (msg.stamp_ns - self.t0_ns) * 1e-9
            if isinstance(msg, VehicleState):
                p = ORIGIN.to_enu(
                    np.array([msg.lat_deg]), np.array([msg.lon_deg]), np.array([msg.alt_msl_m])
                )[0]
                self.rec.t_s.setdefault(msg.vehicle_id, []).append(t)
                self.rec.pos.setdefault(msg.vehicle_id, []).append(
                    (float(p[0]), float(p[1]), float(p[2]))
                )
                if msg.in_avoidance:
                    self.rec.avoiding_t.setdefault(msg.vehicle_id, []).append(t)
            elif isinstance(msg, Intent):
                flown = self.rec.following_t if msg.following_gcs else self.rec.own_t
                if msg.in_conflict:
                    self.rec.conflict_t.setdefault(msg.vehicle_id, []).append(t)
                    self.rec.sense.setdefault(msg.vehicle_id, []).append(msg.sense)
                    flown.setdefault(msg.vehicle_id, []).append(t)
            elif isinstance(msg, Command):
                if msg.in_conflict:
                    self.rec.gcs_conflict_t.setdefault(msg.vehicle_id, []).append(t)
            elif isinstance(msg, TrackReport):
                for track in msg.tracks:
                    self.rec.tracks_seen[track.source] = (
                        self.rec.tracks_seen.get(track.source, 0) + 1
                    )
                    if track.source == "adsb":
                        pe = ORIGIN.to_enu(
                            np.array([track.lat_deg]),
                            np.array([track.lon_deg]),
                            np.array([track.alt_msl_m]),
                        )[0]
                        times, positions = self.rec.intruder("adsb")
                        times.append((track.t_valid_ns - self.t0_ns) * 1e-9)
                        positions.append((float(pe[0]), float(pe[1]), float(pe[2])))

    def _progress(self, t_s: float) -> str:
        avoiding = sorted(v for v, ts in self.rec.conflict_t.items() if ts and t_s - ts[-1] < 1.0)
        closest = _closest_so_far(self.rec)
        return (
            f"t = {t_s:5.1f} s: states from {len(self.rec.pos)} aircraft; in conflict now: "
            f"{avoiding or 'none'}; closest so far {closest}"
        )


def _distinct_udp_ports(n: int) -> list[int]:
    """``n`` different loopback UDP ports, free when chosen."""
    socks = []
    try:
        for _ in range(n):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(("127.0.0.1", 0))
            socks.append(sock)
        return [int(sock.getsockname()[1]) for sock in socks]
    finally:
        for sock in socks:
            sock.close()


GARBAGE_SENDER = 901


def _publish_garbage(bus: ZenohBus, now_ns: int) -> None:
    """Bad input on every key kind: bytes, wrong schema, NaN, out of range, spoofed, wrong kind."""
    import msgspec

    good = VehicleState(
        schema=1,
        sender_id=GARBAGE_SENDER,
        seq=0,
        stamp_ns=now_ns,
        session=7,
        vehicle_id=GARBAGE_SENDER,
        lat_deg=ORIGIN.lat_deg,
        lon_deg=ORIGIN.lon_deg,
        alt_msl_m=400.0,
        vel_ned_mps=(1.0, 0.0, 0.0),
    )
    raw = msgspec.to_builtins(good)
    enc = msgspec.msgpack.encode
    g = GARBAGE_SENDER
    # One key each: the bus keeps the latest sample per key, so they must not supersede.
    bad = [
        (Category.STATE, g, b"\x00\xffnot msgpack"),
        (Category.TRACK, g, b"\x93\x01\x02"),
        (Category.INTENT, g, b""),
        (Category.CMD, 1, b"garbage"),
        (
            Category.STATE,
            g + 1,
            enc({**raw, "schema": 99, "sender_id": g + 1, "vehicle_id": g + 1}),
        ),
        (
            Category.STATE,
            g + 2,
            enc({**raw, "lat_deg": math.nan, "sender_id": g + 2, "vehicle_id": g + 2}),
        ),
        (
            Category.STATE,
            g + 3,
            enc({**raw, "lat_deg": 95.0, "sender_id": g + 3, "vehicle_id": g + 3}),
        ),
        (Category.STATE, 2, enc(good)),  # spoofed: sender 901 on vehicle 2's key
        # ... and on a key nobody else publishes, so that vehicle 2's own states, which
        # supersede the spoof there before a tick takes it, cannot hide every spoof.
        (Category.STATE, g + 5, enc(good)),
        (Category.INTENT, g + 4, enc(good)),  # a state on an intent key
    ]
    for category, entity_id, payload in bad:
        bus.publish(payload, category=category, entity_id=entity_id)


def _closest_so_far(rec: Recording) -> str:
    best: tuple[float, str] | None = None
    for (a, b), (rh, r, _, _) in _pair_metrics(rec).items():
        if best is None or r < best[0]:
            best = (r, f"{r:.1f} m slant / {rh:.1f} m lateral ({a}-{b})")
    return "–" if best is None else best[1]


def _track(rec: Recording, vid: int | str) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(vid, str) and not vid.isdigit():
        times, positions = rec.intruders.get(vid, ([], []))
        order = np.argsort(np.array(times))
        return np.array(times)[order], np.array(positions).reshape(-1, 3)[order]
    t = np.array(rec.t_s.get(int(vid), []))
    p = np.array(rec.pos.get(int(vid), []))
    order = np.argsort(t)
    return t[order], p[order].reshape(-1, 3)


def _pair_metrics(rec: Recording) -> dict[tuple[str, str], tuple[float, float, float, float]]:
    """(min lateral, min slant, CPA time, dz at CPA) of every pair that came within 400 m."""
    names: list[int | str] = [*sorted(rec.pos), *sorted(rec.intruders)]
    out: dict[tuple[str, str], tuple[float, float, float, float]] = {}
    for i, a in enumerate(names):
        ta, pa = _track(rec, a)
        if ta.shape[0] < 2:
            continue
        for b in names[i + 1 :]:
            tb, pb = _track(rec, b)
            if tb.shape[0] < 2:
                continue
            lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
            if hi <= lo:
                continue
            t = np.arange(lo, hi, 0.05)
            pa_i = np.column_stack([np.interp(t, ta, pa[:, k]) for k in range(3)])
            pb_i = np.column_stack([np.interp(t, tb, pb[:, k]) for k in range(3)])
            d = pa_i - pb_i
            rh = np.hypot(d[:, 0], d[:, 1])
            r = np.linalg.norm(d, axis=1)
            k = int(np.argmin(r))
            if r[k] < 400.0:
                out[(str(a), str(b))] = (float(rh.min()), float(r[k]), float(t[k]), float(d[k, 2]))
    return out


def _duration_s(times: list[float], period_s: float = 0.1) -> float:
    """Time covered by samples taken every ``period_s`` (gaps of lost samples count once)."""
    t = np.unique(np.round(np.asarray(times) / period_s))
    return float(t.shape[0] * period_s)


def _deviation_m(rec: Recording, leg: Leg) -> float:
    """Largest distance from the leg's line (the planned route) over the trial."""
    _, p = _track(rec, leg.vehicle_id)
    if p.shape[0] == 0:
        return math.nan
    c = math.radians(leg.course_deg)
    normal = np.array([math.cos(c), -math.sin(c)])
    rel = p[:, :2] - np.array(leg.centre_enu_m)
    return float(np.abs(rel @ normal).max())


def report(demo: Demo) -> str:
    """The per-pair table and who flew each aircraft (Markdown), also written to ``table.md``."""
    rec = demo.rec
    legs = {leg.vehicle_id: leg for leg in demo.legs}
    lines = [
        f"Mode: {demo.mode}; plant preset: {demo.preset}"
        + (
            ""
            if demo.intruder is None
            else f"; intruder sensor: {demo.sensor_preset or 'true state'}"
        ),
        "",
        "| pair | group | min lateral [m] | min slant [m] | CPA [s] | dz at CPA [m] | "
        "time in avoidance [s] (each) | max deviation from route [m] (each) | separation kept |",
        "|---|---|---:|---:|---:|---:|---|---|---|",
    ]
    all_kept = True
    for (a, b), (rh, r, t_cpa, dz) in sorted(_pair_metrics(rec).items()):
        group = legs[int(a)].group if a.isdigit() else a
        avoid = []
        dev = []
        for v in (a, b):
            if v.isdigit():
                avoid.append(f"{_duration_s(rec.avoiding_t.get(int(v), [])):.1f}")
                dev.append(f"{_deviation_m(rec, legs[int(v)]):.0f}")
            else:
                avoid.append("–")
                dev.append("–")
        kept = _kept_always(rec, a, b)
        all_kept &= kept
        lines.append(
            f"| {a}–{b} | {group} | {rh:.1f} | {r:.1f} | {t_cpa:.1f} | {dz:.1f} | "
            f"{' / '.join(avoid)} | {' / '.join(dev)} | {'yes' if kept else 'NO'} |"
        )
    lines.append("")
    lines.append(
        f"Separation kept in every pair: {'yes' if all_kept else 'NO'} "
        f"(R = 30 m lateral or VO = 10 m vertical at every sample). "
        f"Bus messages the demo could not decode: {rec.rejected}."
    )
    lines += ["", *flown_by(demo)]
    return "\n".join(lines) + "\n"


def flown_by(demo: Demo) -> list[str]:
    """Who flew each aircraft's avoidance: its own agent, the ground station, or both in turn."""
    rec = demo.rec
    out = [
        "| aircraft | set-up | in conflict [s] | flown by own agent [s] | "
        "flown by ground station [s] | handovers |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for leg in demo.legs:
        vid = leg.vehicle_id
        if leg.role == "bridged":
            conflict = _duration_s(rec.gcs_conflict_t.get(vid, []))
            own, gcs, handovers = 0.0, conflict, 0
        else:
            conflict = _duration_s(rec.conflict_t.get(vid, []))
            own = _duration_s(rec.own_t.get(vid, []))
            gcs = _duration_s(rec.following_t.get(vid, []))
            handovers = _handovers(rec.own_t.get(vid, []), rec.following_t.get(vid, []))
        out.append(
            f"| {vid} | {ROLE_NAMES[leg.role]} | {conflict:.1f} | {own:.1f} | {gcs:.1f} | "
            f"{handovers} |"
        )
    for t_s, what in demo.gcs_events:
        out.append(f"\nGround station {what} at t = {t_s:.1f} s.")
    if rec.tracks_seen:
        seen = ", ".join(f"{n} from {src}" for src, n in sorted(rec.tracks_seen.items()))
        out.append(f"\nNon-cooperative tracks on the bus: {seen}.")
    return out


def _handovers(own_t: list[float], gcs_t: list[float]) -> int:
    """How often the source of an aircraft's avoidance changed while in conflict."""
    marks = sorted([(t, 0) for t in own_t] + [(t, 1) for t in gcs_t])
    return sum(1 for (_, a), (_, b) in itertools.pairwise(marks) if a != b)


def _kept_always(rec: Recording, a: str, b: str) -> bool:
    ta, pa = _track(rec, a if not a.isdigit() else int(a))
    tb, pb = _track(rec, b if not b.isdigit() else int(b))
    lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    t = np.arange(lo, hi, 0.05)
    d = np.column_stack([np.interp(t, ta, pa[:, k]) - np.interp(t, tb, pb[:, k]) for k in range(3)])
    lost = (np.hypot(d[:, 0], d[:, 1]) < 30.0) & (np.abs(d[:, 2]) < 10.0)
    return not bool(lost.any())


def plots(demo: Demo) -> list[Path]:
    """Top view of every track and slant range of the close pairs (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = demo.rec
    paths = []
    groups = list(dict.fromkeys(leg.group for leg in demo.legs))
    fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 5), squeeze=False)
    for ax, group in zip(axes[0], groups, strict=True):
        for leg in demo.legs:
            if leg.group != group:
                continue
            _, p = _track(rec, leg.vehicle_id)
            if p.shape[0]:
                ax.plot(p[:, 0], p[:, 1], label=f"UAS {leg.vehicle_id}")
        if group in rec.intruders:
            _, p = _track(rec, group)
            ax.plot(p[:, 0], p[:, 1], "k--", label="non-cooperative")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(group)
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(demo.out / "demo_top.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for a, b in sorted(_pair_metrics(rec)):
        ta, pa = _track(rec, a if not a.isdigit() else int(a))
        tb, pb = _track(rec, b if not b.isdigit() else int(b))
        lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
        t = np.arange(lo, hi, 0.1)
        d = np.column_stack(
            [np.interp(t, ta, pa[:, k]) - np.interp(t, tb, pb[:, k]) for k in range(3)]
        )
        ax.plot(t, np.linalg.norm(d, axis=1), label=f"{a}–{b}")
    ax.axhline(30.0, color="k", linestyle="--", label="R")
    ax.axhline(400.0, color="k", linestyle=":", label="DMAX")
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("slant range [m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    paths.append(demo.out / "demo_range.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


def recording(demo: Demo) -> Path:
    """A rerun recording of the trial: every aircraft's position over time and its trail."""
    import rerun as rr

    rec = demo.rec
    path = demo.out / "demo.rrd"
    stream = rr.RecordingStream("swarm_ca_demo")
    stream.save(path)
    names: list[int | str] = [*sorted(rec.pos), *sorted(rec.intruders)]
    for name in names:
        t, p = _track(rec, name)
        if t.shape[0] == 0:
            continue
        base = f"aircraft/{name}"
        stream.log(f"{base}/trail", rr.LineStrips3D([p]), static=True)
        stream.send_columns(
            f"{base}/position",
            indexes=[rr.TimeColumn("time", duration=t)],
            columns=rr.Points3D.columns(positions=p),
        )
        if isinstance(name, int) and rec.conflict_t.get(name):
            ct = np.array(rec.conflict_t[name])
            stream.send_columns(
                f"{base}/sense",
                indexes=[rr.TimeColumn("time", duration=ct)],
                columns=rr.Scalars.columns(scalars=np.array(rec.sense[name], dtype=float)),
            )
    stream.flush()
    stream.disconnect()
    return path


def main(argv: Sequence[str]) -> int:
    """Run the demo; exit status 0 when separation was kept in every pair."""
    ap = argparse.ArgumentParser(prog="swarm-ca demo", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--mode",
        choices=MODES,
        default="decentralised",
        help="who decides: every aircraft alone (default), the ground station, or a mix",
    )
    ap.add_argument("--duration-s", type=float, default=60.0, help="trial length (default 60)")
    ap.add_argument(
        "--preset",
        choices=("ideal", "realistic"),
        default="ideal",
        help="simulated vehicles' plant (default ideal)",
    )
    ap.add_argument(
        "--sensor",
        choices=("ideal", "realistic"),
        help="the simulated sensor that sees the intruder (default: a perfect track when "
        "decentralised, the realistic radar otherwise)",
    )
    ap.add_argument(
        "--gcs-outage",
        metavar="DOWN,UP",
        help="kill the ground station (SIGKILL) at DOWN s and restart it at UP s",
    )
    ap.add_argument("--view-port", type=int, help="serve the ground station's rerun web viewer")
    ap.add_argument("--out", type=Path, default=Path("out/demo"))
    a = ap.parse_args(list(argv))
    a.out.mkdir(parents=True, exist_ok=True)
    demo = Demo(a.out, duration_s=a.duration_s, preset=a.preset, mode=a.mode, sensor=a.sensor)
    if a.gcs_outage is not None:
        try:
            down, up = (float(v) for v in a.gcs_outage.split(","))
        except ValueError:
            ap.error(f"--gcs-outage: expected DOWN,UP in seconds, got {a.gcs_outage!r}")
        if not 0.0 <= down < up:
            ap.error("--gcs-outage: expected 0 <= DOWN < UP")
        if not demo.has_gcs:
            ap.error("--gcs-outage needs --mode centralised or mixed")
        demo.gcs_outage = (down, up)
    if demo.has_gcs:
        demo.view_save = a.out / "gcs_view.rrd"
        demo.view_port = a.view_port
    agents = sum(leg.role != "bridged" for leg in demo.legs)
    print(
        f"{demo.mode}: starting a router, {len(demo.legs)} simulated copters, {agents} agents"
        + (" and the ground station" if demo.has_gcs else "")
        + f" on loopback (logs in {a.out}/logs)",
        flush=True,
    )
    try:
        demo.start()
        asyncio.run(demo.watch())
    except KeyboardInterrupt:
        print("interrupted: stopping every process", file=sys.stderr)
        return 130
    except (RuntimeError, BusOpenError) as exc:
        print(f"swarm-ca demo: {exc}", file=sys.stderr)
        return 1
    finally:
        demo.stop()
    table = report(demo)
    (a.out / "table.md").write_text(table, encoding="utf-8")
    (a.out / "trial.json").write_text(
        json.dumps({f"{k[0]}-{k[1]}": v for k, v in _pair_metrics(demo.rec).items()}, indent=1)
    )
    paths = plots(demo)
    rrd = recording(demo)
    print()
    print(table)
    extra = f", the ground station's view {demo.view_save.name}" if demo.view_save else ""
    print(
        f"Wrote {a.out}/table.md, {', '.join(p.name for p in paths)}, {rrd.name}{extra}; "
        f"tick logs in {a.out}/logs (swarm-ca replay LOG)."
    )
    return 0 if "Separation kept in every pair: yes" in table else 1
