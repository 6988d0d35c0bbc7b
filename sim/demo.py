"""``swarm-ca demo``: a real multi-process trial of the decentralised swarm on loopback.

It starts, as separate processes, a Zenoh router (``swarm-ca router``), simulated ArduCopter
vehicles (``python -m sim.vehicle``) flying back-and-forth route-surveillance legs, and one
agent (``swarm-ca agent``) per vehicle; it flies a non-cooperative intruder itself and publishes
its true position as tracks. The legs are laid out for three encounters that would collide
without avoidance, far apart from each other:

- **head-on**: two aircraft on one leg, 180 degrees out of phase (Ch. IV §2.1);
- **three-ship**: three aircraft on legs 120 degrees apart through one point;
- **intruder**: one aircraft against a non-cooperative intruder flying its leg the other way.

The demo watches the bus (every ``VehicleState`` and ``Intent``), prints progress, and at the end
prints a per-pair table (minimum lateral separation, minimum slant range, CPA time, time in
avoidance, deviation from the route) and writes PNG plots and a rerun recording. It stops every
process it started, by PID, also on Ctrl-C.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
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

from sim.vehicle.spawn import free_port
from swarm_ca.io.bus import ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.capture import Capture
from swarm_ca.io.keys import Category, parse_key
from swarm_ca.io.messages import (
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


def layout(groups: Sequence[str] = ("head-on", "three-ship", "intruder")) -> list[Leg]:
    """The demo's legs: a head-on pair, a three-ship and a single aircraft (module docstring)."""
    legs = {
        "head-on": [Leg(1, "head-on", (0.0, 0.0), 0.0), Leg(2, "head-on", (0.0, 0.0), 180.0)],
        "three-ship": [
            Leg(3, "three-ship", (2500.0, 0.0), 0.0),
            Leg(4, "three-ship", (2500.0, 0.0), 120.0),
            Leg(5, "three-ship", (2500.0, 0.0), 240.0),
        ],
        "intruder": [Leg(6, "intruder", (5000.0, 0.0), 90.0)],
    }
    return [leg for g in groups for leg in legs[g]]


@dataclass(slots=True)
class Intruder:
    """A non-cooperative aircraft flying straight, seen by a perfect sensor."""

    start_enu_m: np.ndarray
    vel_enu_mps: np.ndarray

    def position(self, t_s: float) -> np.ndarray:
        """ENU position at ``t_s`` after the start."""
        return self.start_enu_m + self.vel_enu_mps * t_s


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


@dataclass(slots=True)
class Recording:
    """What the demo saw on the bus: positions and avoidance per vehicle over time."""

    t_s: dict[int, list[float]] = field(default_factory=dict)
    pos: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)
    conflict_t: dict[int, list[float]] = field(default_factory=dict)
    avoiding_t: dict[int, list[float]] = field(default_factory=dict)
    sense: dict[int, list[int]] = field(default_factory=dict)
    intruder_t: list[float] = field(default_factory=list)
    intruder_pos: list[tuple[float, float, float]] = field(default_factory=list)
    rejected: int = 0


class Demo:
    """Starts the processes, watches the bus, reports (module docstring)."""

    def __init__(
        self,
        out: Path,
        *,
        duration_s: float,
        preset: str,
        groups: Sequence[str] = ("head-on", "three-ship", "intruder"),
        leg_m: float = LEG_M,
        agent_args: Sequence[str] = (),
    ) -> None:
        self.out = out
        self.duration_s = duration_s
        self.preset = preset
        self.leg_m = leg_m
        self.agent_args = list(agent_args)
        self.procs: list[Proc] = []
        self.legs = layout(groups)
        self.router_port = free_port(kind=socket.SOCK_STREAM)
        self.rec = Recording()
        self.t0_ns = 0
        single = [leg for leg in self.legs if leg.group == "intruder"]
        self.intruder = intruder_for(single[0], leg_m) if single else None
        self.garbage = False
        """Publish bad input on every key kind during the trial (the agents must reject it)."""
        self.kill_at: dict[int, float] = {}
        """Agents to SIGKILL during the trial: vehicle id -> trial time (s)."""
        self.killed_at_ns: dict[int, int] = {}
        self.presence_left_ns: dict[int, int] = {}

    # ------------------------------------------------------------------------------ processes
    def _spawn(self, name: str, args: Sequence[str]) -> Proc:
        log_path = self.out / "logs" / f"{name}.log"
        log_path.parent.mkdir(parents=True, exist_ok=True)
        fh = log_path.open("wb")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        popen = subprocess.Popen(list(args), stdout=fh, stderr=subprocess.STDOUT, env=env)
        fh.close()
        proc = Proc(name, popen, log_path)
        self.procs.append(proc)
        return proc

    def _wait_for_line(self, proc: Proc, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.popen.poll() is not None:
                raise RuntimeError(
                    f"{proc.name} exited ({proc.popen.returncode}); see {proc.log_path}"
                )
            if text in proc.log_path.read_text(errors="replace"):
                return
            time.sleep(0.05)
        raise RuntimeError(
            f"{proc.name} did not start within {timeout_s:.0f} s; see {proc.log_path}"
        )

    def start(self) -> None:
        """Router, vehicles, agents (in that order)."""
        exe = sys.executable
        endpoint = f"tcp/127.0.0.1:{self.router_port}"
        router = self._spawn("router", [exe, "-m", "swarm_ca", "router", "--listen", endpoint])
        self._wait_for_line(router, "listening", 20.0)
        ports = {}
        for leg in self.legs:
            port = free_port()
            ports[leg.vehicle_id] = port
            lat, lon, _ = ORIGIN.to_geodetic(np.array([[*leg.centre_enu_m, 0.0]]))
            self._spawn(
                f"vehicle-{leg.vehicle_id}",
                [
                    exe,
                    "-m",
                    "sim.vehicle",
                    "--personality",
                    "copter",
                    "--sysid",
                    str(leg.vehicle_id),
                    "--mavlink",
                    f"udpin:127.0.0.1:{port}",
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
                ],
            )
        for proc in list(self.procs[1:]):
            self._wait_for_line(proc, "sim.vehicle:", 20.0)
        for leg in self.legs:
            self._spawn(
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
                    "--connect",
                    endpoint,
                    "--origin",
                    f"{ORIGIN.lat_deg},{ORIGIN.lon_deg},{ORIGIN.alt_msl_m}",
                    "--log",
                    str(self.out / "logs" / f"agent-{leg.vehicle_id}.tlog"),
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
        """Follow the bus until the trial is over; publish the intruder's tracks meanwhile."""
        bus = await ZenohBus.open(
            fleet=FLEET,
            config=BusConfig(mode="client", connect=(f"tcp/127.0.0.1:{self.router_port}",)),
        )
        capture = Capture()
        bus.subscribe(capture, category=Category.STATE)
        bus.subscribe(capture, category=Category.INTENT)
        encoder = Encoder(sender_id=INTRUDER_SENSOR_ID)
        n = len(self.legs)
        try:
            # The trial's clock starts when every agent is on the bus.
            deadline = time.monotonic() + 60.0
            seen: set[int] = set()
            while len(seen) < n:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"only agents {sorted(seen)} came up; see {self.out}/logs")
                for s in capture.drain():
                    key = parse_key(s.key, fleet=FLEET)
                    if key is not None and key.category is Category.STATE:
                        seen.add(key.entity_id)
                await asyncio.sleep(0.1)
            print(f"all {n} agents up; flying for {self.duration_s:.0f} s", flush=True)
            self.t0_ns = time.time_ns()
            last_print = 0.0
            watch = asyncio.ensure_future(self._watch_presence(bus))
            while (t := (time.time_ns() - self.t0_ns) * 1e-9) < self.duration_s:
                if self.intruder is not None:
                    self._publish_intruder(bus, encoder, t)
                if self.garbage:
                    _publish_garbage(bus, time.time_ns())
                self._kill_due(t)
                self._record(capture.drain())
                if t - last_print >= 5.0:
                    last_print = t
                    print(self._progress(t), flush=True)
                await asyncio.sleep(0.1)
            watch.cancel()
        finally:
            await bus.close()

    def _kill_due(self, t_s: float) -> None:
        for vid, at_s in list(self.kill_at.items()):
            if t_s >= at_s and vid not in self.killed_at_ns:
                proc = next(p for p in self.procs if p.name == f"agent-{vid}")
                os.kill(proc.popen.pid, signal.SIGKILL)
                self.killed_at_ns[vid] = time.time_ns()
                print(f"t = {t_s:5.1f} s: agent {vid} killed (SIGKILL)", flush=True)

    async def _watch_presence(self, bus: ZenohBus) -> None:
        async for event in bus.watch_presence():
            if not event.alive and event.member.role == "agent":
                self.presence_left_ns.setdefault(event.member.entity_id, time.time_ns())

    def _publish_intruder(self, bus: ZenohBus, encoder: Encoder, t_s: float) -> None:
        assert self.intruder is not None
        p = self.intruder.position(t_s)
        lat, lon, alt = ORIGIN.to_geodetic(p[None, :])
        v = self.intruder.vel_enu_mps
        now = time.time_ns()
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
        report = TrackReport(sensor_id=INTRUDER_SENSOR_ID, stamp_ns=now, tracks=(track,))
        bus.publish(encoder.encode(report), category=Category.TRACK, entity_id=INTRUDER_SENSOR_ID)
        self.rec.intruder_t.append(t_s)
        self.rec.intruder_pos.append((float(p[0]), float(p[1]), float(p[2])))

    def _record(self, samples: Sequence[object]) -> None:
        for s in samples:
            key = parse_key(s.key, fleet=FLEET)  # type: ignore[attr-defined]
            if key is None:
                continue
            try:
                msg = decode(s.payload, category=key.category, key_id=key.entity_id)  # type: ignore[attr-defined]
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
            elif isinstance(msg, Intent) and msg.in_conflict:
                self.rec.conflict_t.setdefault(msg.vehicle_id, []).append(t)
                self.rec.sense.setdefault(msg.vehicle_id, []).append(msg.sense)

    def _progress(self, t_s: float) -> str:
        avoiding = sorted(v for v, ts in self.rec.conflict_t.items() if ts and t_s - ts[-1] < 1.0)
        closest = _closest_so_far(self.rec)
        return (
            f"t = {t_s:5.1f} s: states from {len(self.rec.pos)} aircraft; in conflict now: "
            f"{avoiding or 'none'}; closest so far {closest}"
        )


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
    if vid == "intruder":
        return np.array(rec.intruder_t), np.array(rec.intruder_pos)
    t = np.array(rec.t_s.get(int(vid), []))
    p = np.array(rec.pos.get(int(vid), []))
    order = np.argsort(t)
    return t[order], p[order].reshape(-1, 3)


def _pair_metrics(rec: Recording) -> dict[tuple[str, str], tuple[float, float, float, float]]:
    """(min lateral, min slant, CPA time, dz at CPA) of every pair that came within 400 m."""
    names: list[int | str] = sorted(rec.pos)
    if rec.intruder_t:
        names.append("intruder")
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
    """The per-pair table (Markdown), also written to ``out/table.md``."""
    rec = demo.rec
    legs = {leg.vehicle_id: leg for leg in demo.legs}
    lines = [
        "| pair | group | min lateral [m] | min slant [m] | CPA [s] | dz at CPA [m] | "
        "time in avoidance [s] (each) | max deviation from route [m] (each) | separation kept |",
        "|---|---|---:|---:|---:|---:|---|---|---|",
    ]
    all_kept = True
    for (a, b), (rh, r, t_cpa, dz) in sorted(_pair_metrics(rec).items()):
        group = legs[int(a)].group if a.isdigit() else "intruder"
        avoid = []
        dev = []
        for v in (a, b):
            if v.isdigit():
                avoid.append(f"{_duration_s(rec.avoiding_t.get(int(v), [])):.1f}")
                dev.append(f"{_deviation_m(rec, legs[int(v)]):.0f}")
            else:
                avoid.append("–")
                dev.append("–")
        kept = rh >= 30.0 or abs(dz) >= 10.0
        kept &= _kept_always(rec, a, b)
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
    return "\n".join(lines) + "\n"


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
        if group == "intruder" and rec.intruder_pos:
            p = np.array(rec.intruder_pos)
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
    names: list[int | str] = sorted(rec.pos)
    if rec.intruder_t:
        names.append("intruder")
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
    ap.add_argument("--duration-s", type=float, default=60.0, help="trial length (default 60)")
    ap.add_argument(
        "--preset",
        choices=("ideal", "realistic"),
        default="ideal",
        help="simulated vehicles' plant (default ideal)",
    )
    ap.add_argument("--out", type=Path, default=Path("out/demo"))
    a = ap.parse_args(list(argv))
    a.out.mkdir(parents=True, exist_ok=True)
    demo = Demo(a.out, duration_s=a.duration_s, preset=a.preset)
    print(
        f"starting a router, {len(demo.legs)} simulated copters and {len(demo.legs)} agents "
        f"on loopback (logs in {a.out}/logs)",
        flush=True,
    )
    try:
        demo.start()
        asyncio.run(demo.watch())
    except KeyboardInterrupt:
        print("interrupted: stopping every process", file=sys.stderr)
        return 130
    except RuntimeError as exc:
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
    print(
        f"Wrote {a.out}/table.md, {', '.join(p.name for p in paths)}, {rrd.name}; "
        f"tick logs in {a.out}/logs (swarm-ca replay LOG)."
    )
    return 0 if "Separation kept in every pair: yes" in table else 1
