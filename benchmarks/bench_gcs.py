"""Ground-station benchmark: one ``GcsShell`` tick for N aircraft at 10 Hz, beside BlueSky's CD&R.

Traffic is the core benchmark's generator (``benchmarks/traffic.py``: about five neighbours inside
DMAX per aircraft) flown straight, tick by tick. Each tick, every aircraft's ``VehicleState`` is
encoded as its agent would publish it and stored in the shell's bus capture, as the Zenoh
callback would -- both outside the timed region. Then one ``GcsShell.step`` runs, timed in
phases on one ``perf_counter`` (wall clock, ms):

- *decode*: the step's start until ``build_snapshot`` is called (capture drain, inbox put and
  poll: every sample decoded and validated);
- *snapshot*: ``build_snapshot`` (geodesy, propagation to the tick time);
- *fleet_step*: ``swarm_ca.core.fleet_step``;
- *core*: from ``build_snapshot``'s call to ``fleet_step``'s return (both, plus the memory
  adoption between them) -- the "core" of the target;
- *encode*: ``fleet_step``'s return until the first publish (a ``Command`` per aircraft, msgpack);
- *publish*: the first publish to the step's return (every command on a real ``ZenohBus``, and
  the shell's own bookkeeping);
- *tick*: the whole step.

The phases are marked by wrapping ``swarm_ca.gcs.tick``'s module globals ``build_snapshot`` and
``fleet_step`` and the shell's bus for the duration of the run; the script stops if a tick did
not go through them. The ground station's bus is a Zenoh client of a router started by this
script (``python -m swarm_ca router``, loopback, multicast off) or, with ``--bus peer``, a peer
listening on loopback; a separate subscriber process counts the commands that arrive. After
each N, ``fleet_step`` is timed again alone on the same snapshots (the same-run baseline: what
the shared machine's noise and the bus threads cost the loop).

BlueSky (``pip install -e '.[bench]'``, bluesky-simulator 1.1.1) runs in a subprocess on the
states of the first ``--bluesky-steps`` measured ticks, exactly as the ground station received
them: its state-based detection with MVP resolution, in numpy and in C++ (``CDMETHOD
STATEBASED`` / ``CSTATEBASED``, ``RESO MVP``), each step timed as ``cd.update`` + ``cr.update``.

    python benchmarks/bench_gcs.py                                # N = 100, 500, 1000, BlueSky
    python benchmarks/bench_gcs.py --with-2000                    # and N = 2000
    python benchmarks/bench_gcs.py --n 100 --ticks 20 --no-bluesky   # a few seconds
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import platform
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any
from unittest import mock

import msgspec
import numpy as np
from traffic import SPEED_MAX_MPS, traffic

import swarm_ca.gcs.tick as gcs_tick
from sim.vehicle import spawn
from sim.vehicle.spawn import read_line
from swarm_ca.core import AvoidanceParams, FleetMemory, Snapshot, fleet_step
from swarm_ca.core.spatial import pairs_within
from swarm_ca.gcs.config import GcsConfig
from swarm_ca.gcs.shell import GcsShell, tune_gc
from swarm_ca.io.bus import ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.capture import Capture
from swarm_ca.io.keys import Category, data_key
from swarm_ca.io.messages import Encoder, VehicleState
from swarm_ca.io.world import Origin, build_snapshot

FLEET = "bench"
ORIGIN = Origin(39.78, -84.08, 300.0)
GCS_ID = 60_000
RATE_HZ = 10.0
PERIOD_NS = round(1e9 / RATE_HZ)
STATE_AGE_NS = PERIOD_NS // 2
"""States are half a period old at the tick, the mean age ``bench_bus`` measures."""
RECV_DELAY_NS = 2_000_000
TARGET_CORE_MS = 10.0
TARGET_TICK_MS = 30.0
TARGET_N = 1000
FT_M = 0.3048
NM_M = 1852.0
BLUESKY_ACTYPE = "M600"
"""A DJI Matrice 600, one of BlueSky's OpenAP rotorcraft (its speed limits cap MVP's output)."""
PHASES = ("decode", "snapshot", "fleet_step", "core", "encode", "publish", "tick")


# ----------------------------------------------------------------------------- helpers


def free_port() -> int:
    return spawn.free_port(socket.SOCK_STREAM)


def stop_child(process: subprocess.Popen[str]) -> None:
    spawn.stop_process(process, timeout_s=10.0)


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


# ----------------------------------------------------------------------------- the traffic


@dataclass(frozen=True, slots=True)
class Tick:
    """One tick's inputs: the decision time and every aircraft's state as its agent sent it."""

    now_ns: int
    samples: list[tuple[str, bytes, int]]
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_msl_m: np.ndarray
    vel_ned_mps: np.ndarray
    """Shape (n, 3)."""


def flown_ticks(n: int, *, count: int, seed: int, t0_ns: int) -> list[Tick]:
    """``count`` ticks of ``n`` aircraft from the core benchmark's generator, flown straight."""
    start = traffic(n, seed=seed)
    ids = start.ids.tolist()
    cos_fpa = np.cos(start.fpa_rad)
    vel_enu = start.speed_mps[:, None] * np.column_stack(
        (
            cos_fpa * np.cos(start.course_rad),
            cos_fpa * np.sin(start.course_rad),
            np.sin(start.fpa_rad),
        )
    )
    vel_ned = np.column_stack((vel_enu[:, 1], vel_enu[:, 0], -vel_enu[:, 2]))
    encoders = {vid: Encoder(sender_id=vid, session=vid) for vid in ids}
    keys = {vid: data_key(FLEET, Category.STATE, vid) for vid in ids}
    ticks = []
    for k in range(count):
        now_ns = t0_ns + k * PERIOD_NS
        stamp_ns = now_ns - STATE_AGE_NS
        t_s = (stamp_ns - t0_ns) / 1e9
        lat, lon, alt = ORIGIN.to_geodetic(start.pos_enu_m + vel_enu * t_s)
        samples = []
        for row, vid in enumerate(ids):
            state = VehicleState(
                vehicle_id=vid,
                lat_deg=float(lat[row]),
                lon_deg=float(lon[row]),
                alt_msl_m=float(alt[row]),
                vel_ned_mps=(
                    float(vel_ned[row, 0]),
                    float(vel_ned[row, 1]),
                    float(vel_ned[row, 2]),
                ),
                stamp_ns=stamp_ns,
                mode="AUTO",
            )
            samples.append((keys[vid], encoders[vid].encode(state), stamp_ns + RECV_DELAY_NS))
        ticks.append(Tick(now_ns, samples, lat, lon, alt, vel_ned))
    return ticks


# ----------------------------------------------------------------------------- phase marks


@dataclass(slots=True)
class Marks:
    """``perf_counter`` marks of one step, set by the wrappers."""

    snapshot_in: float | None = None
    snapshot_out: float | None = None
    fleet_in: float | None = None
    fleet_out: float | None = None
    first_publish: float | None = None
    fleet_args: tuple[FleetMemory, Snapshot, AvoidanceParams] | None = None
    published: int = 0

    def clear(self) -> None:
        """Forget the last step's marks."""
        self.snapshot_in = self.snapshot_out = self.fleet_in = self.fleet_out = None
        self.first_publish = None
        self.fleet_args = None
        self.published = 0


@contextmanager
def marked_tick_module(marks: Marks) -> Iterator[None]:
    """Wrap ``swarm_ca.gcs.tick.build_snapshot`` and ``fleet_step`` to mark their calls.

    The wrapped functions are the ones the module imports (``swarm_ca.io.world.build_snapshot``,
    ``swarm_ca.core.fleet_step``); it does not re-export them, hence ``mock.patch.object``.
    """

    def marked_build_snapshot(*args: Any, **kwargs: Any) -> Any:
        marks.snapshot_in = time.perf_counter()
        try:
            return build_snapshot(*args, **kwargs)
        finally:
            marks.snapshot_out = time.perf_counter()

    def marked_fleet_step(memory: FleetMemory, snapshot: Snapshot, params: AvoidanceParams) -> Any:
        marks.fleet_args = (memory, snapshot, params)
        marks.fleet_in = time.perf_counter()
        try:
            return fleet_step(memory, snapshot, params)
        finally:
            marks.fleet_out = time.perf_counter()

    with (
        mock.patch.object(gcs_tick, "build_snapshot", marked_build_snapshot),
        mock.patch.object(gcs_tick, "fleet_step", marked_fleet_step),
    ):
        yield


class MarkedBus:
    """The shell's bus, marking each step's first publish and counting publications."""

    def __init__(self, bus: ZenohBus, marks: Marks) -> None:
        self._bus = bus
        self._marks = marks

    def publish(self, payload: bytes, *, category: Category, entity_id: int) -> None:
        """Publish through the real bus; the first call of a step marks the publish phase."""
        if self._marks.first_publish is None:
            self._marks.first_publish = time.perf_counter()
        self._bus.publish(payload, category=category, entity_id=entity_id)
        self._marks.published += 1

    def __getattr__(self, name: str) -> Any:
        return getattr(self._bus, name)


class VirtualClock:
    """The shell's UTC clock, set to each tick's scheduled decision time."""

    def __init__(self) -> None:
        self.now_ns = 0

    def utc_ns(self) -> int:
        """The tick's decision time."""
        return self.now_ns


# ----------------------------------------------------------------------------- our loop


@dataclass(slots=True)
class LoopResult:
    """One N's figures: phase times, the same-run baseline, traffic and delivery counts."""

    n: int
    phases_ms: dict[str, list[float]] = field(default_factory=lambda: {p: [] for p in PHASES})
    fleet_alone_ms: list[float] = field(default_factory=list)
    neighbours: list[float] = field(default_factory=list)
    conflict_fraction: list[float] = field(default_factory=list)
    overruns: int = 0
    published: int = 0
    delivered: int = 0
    aircraft_heard: int = 0
    fewest_per_aircraft: int = 0
    most_per_aircraft: int = 0
    short_ticks: int = 0
    """Measured ticks that commanded fewer than N aircraft (should stay 0)."""


class CommandCounter:
    """A bus sink that counts every command sample (the subscriber process's)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.received = 0
        self.per_key: dict[str, int] = {}

    def put(self, key: str, payload: bytes, *, recv_ns: int) -> None:
        """Count one sample (a Zenoh thread)."""
        with self._lock:
            self.received += 1
            self.per_key[key] = self.per_key.get(key, 0) + 1

    def take(self) -> tuple[int, int, int, int]:
        """Total so far; since the last take: keys heard, fewest and most samples of one key."""
        with self._lock:
            counts = list(self.per_key.values()) or [0]
            keys = len(self.per_key)
            self.per_key = {}
            return self.received, keys, min(counts), max(counts)


class Sink:
    """The subscriber process: counts the commands it receives, asked over its stdin."""

    def __init__(self, process: subprocess.Popen[str]) -> None:
        self.process = process

    def count(self) -> tuple[int, int, int, int]:
        """Commands received so far; since last asked: aircraft heard, fewest and most of one."""
        assert self.process.stdin is not None
        self.process.stdin.write("count\n")
        self.process.stdin.flush()
        fields = read_line(self.process, 10.0, "the subscriber process").split()
        total, keys, fewest, most = (int(f) for f in fields)
        return total, keys, fewest, most


async def run_n(
    n: int, *, args: argparse.Namespace, bus: ZenohBus, sink: Sink | None
) -> tuple[LoopResult, list[Tick]]:
    """Warm-up and measured ticks of one ground station for ``n`` aircraft, paced at 10 Hz."""
    total = args.warmup + args.ticks
    t0_ns = time.time_ns()
    ticks = flown_ticks(n, count=total, seed=args.seed, t0_ns=t0_ns)
    config = GcsConfig(fleet=FLEET, gcs_id=GCS_ID, origin=ORIGIN)
    marks = Marks()
    clock = VirtualClock()
    shell = GcsShell(config, MarkedBus(bus, marks), clock=clock)
    tune_gc()  # as run_gcs does
    capture: Capture = shell.capture
    dmax_m = config.avoidance.dmax_m
    result = LoopResult(n)
    before = sink.count()[0] if sink is not None else 0
    recorded: list[tuple[FleetMemory, Snapshot, AvoidanceParams]] = []
    next_s = time.monotonic()
    with marked_tick_module(marks):
        for k, tick in enumerate(ticks):
            await asyncio.sleep(max(0.0, next_s - time.monotonic()))
            next_s += 1.0 / RATE_HZ
            for key, payload, recv_ns in tick.samples:
                capture.put(key, payload, recv_ns=recv_ns)
            clock.now_ns = tick.now_ns
            marks.clear()
            started = time.perf_counter()
            out = shell.step()
            ended = time.perf_counter()
            if None in (marks.snapshot_in, marks.fleet_out, marks.first_publish):
                raise SystemExit(
                    "bench_gcs: a tick did not call swarm_ca.gcs.tick.build_snapshot/fleet_step "
                    "or publish through the shell's bus; update the phase marks"
                )
            assert marks.snapshot_in is not None
            assert marks.snapshot_out is not None
            assert marks.fleet_in is not None
            assert marks.fleet_out is not None
            assert marks.first_publish is not None
            assert marks.fleet_args is not None
            result.published += marks.published
            if k < args.warmup:
                continue
            phases = result.phases_ms
            phases["decode"].append((marks.snapshot_in - started) * 1e3)
            phases["snapshot"].append((marks.snapshot_out - marks.snapshot_in) * 1e3)
            phases["fleet_step"].append((marks.fleet_out - marks.fleet_in) * 1e3)
            phases["core"].append((marks.fleet_out - marks.snapshot_in) * 1e3)
            phases["encode"].append((marks.first_publish - marks.fleet_out) * 1e3)
            phases["publish"].append((ended - marks.first_publish) * 1e3)
            phases["tick"].append((ended - started) * 1e3)
            if ended - started > 1.0 / RATE_HZ:
                result.overruns += 1
            recorded.append(marks.fleet_args)
            pos = out.snapshot.aircraft.pos_enu_m
            i, _ = pairs_within(pos, pos, dmax_m)
            result.neighbours.append((i.shape[0] - pos.shape[0]) / pos.shape[0])
            assert out.decision is not None
            result.conflict_fraction.append(float(np.mean(out.decision.in_conflict)))
            if len(out.commands) != n:
                result.short_ticks += 1
    if sink is not None:
        await asyncio.sleep(0.5)
        total, result.aircraft_heard, result.fewest_per_aircraft, result.most_per_aircraft = (
            sink.count()
        )
        result.delivered = total - before
    # Same-run baseline: fleet_step alone on the same snapshots, the bus idle.
    for memory, snapshot, params in recorded:
        started = time.perf_counter()
        fleet_step(memory, snapshot, params)
        result.fleet_alone_ms.append((time.perf_counter() - started) * 1e3)
    return result, ticks[args.warmup : args.warmup + args.bluesky_steps]


async def run_loops(
    args: argparse.Namespace, sizes: list[int]
) -> tuple[list[LoopResult], dict[int, list[Tick]]]:
    """Router (client mode) and subscriber process up, every N's loop, everything down."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    children: list[subprocess.Popen[str]] = []
    sink: Sink | None = None
    bus: ZenohBus | None = None
    try:
        if args.bus == "client":
            router = subprocess.Popen(
                [sys.executable, "-m", "swarm_ca", "router", "--listen", endpoint],
                stdout=subprocess.PIPE,
                text=True,
            )
            children.append(router)
            read_line(router, 30.0, "the router")
            gcs_bus = BusConfig(mode="client", connect=(endpoint,))
        else:
            gcs_bus = BusConfig(mode="peer", listen=(endpoint,))
        bus = await ZenohBus.open(fleet=FLEET, config=gcs_bus)
        if not args.no_sink:
            process = subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    "--role=sink",
                    f"--bus={args.bus}",
                    f"--connect={endpoint}",
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
            children.append(process)
            read_line(process, 30.0, "the subscriber process")
            sink = Sink(process)
            # Let the subscription reach the ground station's session before the first tick.
            await asyncio.sleep(1.0)
        results = []
        states: dict[int, list[Tick]] = {}
        for n in sizes:
            result, kept = await run_n(n, args=args, bus=bus, sink=sink)
            results.append(result)
            states[n] = kept
        return results, states
    finally:
        if bus is not None:
            await bus.close()
        for child in reversed(children):
            stop_child(child)


async def run_sink(args: argparse.Namespace) -> int:
    """The subscriber process: count commands; answer ``count`` lines on stdin until EOF."""
    config = BusConfig(mode=args.bus, connect=(args.connect,))
    bus = await ZenohBus.open(fleet=FLEET, config=config)
    counter = CommandCounter()
    try:
        bus.subscribe(counter, category=Category.CMD)
        print("ready", flush=True)
        while True:
            line = await asyncio.to_thread(sys.stdin.readline)
            if not line:
                return 0
            print(*counter.take(), flush=True)
    finally:
        await bus.close()


# ----------------------------------------------------------------------------- BlueSky


def bluesky_states(states: dict[int, list[Tick]], path: Path) -> None:
    """Save the ticks' states in BlueSky's terms: deg, m, track deg, ground and vertical m/s."""
    arrays: dict[str, np.ndarray] = {}
    for n, ticks in states.items():
        vel = np.stack([t.vel_ned_mps for t in ticks])
        arrays[f"lat_{n}"] = np.stack([t.lat_deg for t in ticks])
        arrays[f"lon_{n}"] = np.stack([t.lon_deg for t in ticks])
        arrays[f"alt_{n}"] = np.stack([t.alt_msl_m for t in ticks])
        arrays[f"vn_{n}"] = vel[:, :, 0]
        arrays[f"ve_{n}"] = vel[:, :, 1]
        arrays[f"vs_{n}"] = -vel[:, :, 2]
    # numpy's stub: a **dict's values are checked against savez's keyword-only allow_pickle (bool).
    np.savez(path, sizes=np.array(sorted(states)), **arrays)  # type: ignore[arg-type]


def run_bluesky_child(args: argparse.Namespace) -> int:
    """BlueSky's CD&R on the saved states (a subprocess: BlueSky is one global simulation)."""
    # Imported here only: BlueSky is optional, and its import sets up a global simulation.
    import bluesky as bs
    from bluesky import stack
    from bluesky.traffic.asas import ConflictDetection, ConflictResolution

    workdir = tempfile.mkdtemp(prefix="bench_gcs_bluesky_")
    bs.init(mode="sim", detached=True, workdir=workdir)
    data = np.load(args.states)
    available = set(ConflictDetection.derived())
    out: dict[str, Any] = {
        "version": version("bluesky-simulator"),
        "methods": sorted(available),
        "results": [],
    }
    method_class = {"STATEBASED": "StateBased", "CSTATEBASED": "CStateBased"}
    zoner_nm = args.r_lat_m / NM_M
    zonedh_ft = args.vo_m / FT_M
    for n in data["sizes"].tolist():
        lat, lon, alt = data[f"lat_{n}"], data[f"lon_{n}"], data[f"alt_{n}"]
        vn, ve, vs = data[f"vn_{n}"], data[f"ve_{n}"], data[f"vs_{n}"]
        gs = np.hypot(vn, ve)
        trk = np.degrees(np.arctan2(ve, vn)) % 360.0
        for method in method_class:
            row: dict[str, Any] = {"n": n, "method": method}
            out["results"].append(row)
            if method not in available:
                row["error"] = f"{method} is not registered (its C++ extension is not built)"
                continue
            bs.traf.reset()
            bs.traf.cre(
                [f"UAS{i}" for i in range(1, n + 1)],
                actype=BLUESKY_ACTYPE,
                aclat=lat[0].copy(),
                aclon=lon[0].copy(),
                achdg=trk[0].copy(),
                acalt=alt[0].copy(),
                acspd=gs[0].copy(),
            )
            # The zone commands act on the selected detection instance: select it first.
            for command in (
                f"CDMETHOD {method}",
                "RESO MVP",
                f"ZONER {zoner_nm:.9f}",
                f"ZONEDH {zonedh_ft:.9f}",
                f"DTLOOK {args.lookahead_s:.6f}",
            ):
                stack.stack(command)
            stack.process()
            cd = bs.traf.cd
            row["selected"] = [
                ConflictDetection.selected().__name__,
                ConflictResolution.selected().__name__,
            ]
            checks = {
                "rpz_m": (cd.rpz, args.r_lat_m),
                "hpz_m": (cd.hpz, args.vo_m),
                "dtlookahead_s": (cd.dtlookahead, args.lookahead_s),
            }
            wrong = {
                name: float(values[0])
                for name, (values, want) in checks.items()
                if not np.allclose(values, want, rtol=1e-6)
            }
            if wrong or row["selected"] != [method_class[method], "MVP"]:
                row["error"] = f"configuration did not take: {wrong} {row['selected']}"
                continue
            cd_ms, cr_ms, inconf, pairs = [], [], [], []
            # Step 0 twice: the first call is a warm-up (allocations, caches), not timed.
            for warm, k in [(True, 0), *((False, k) for k in range(lat.shape[0]))]:
                t = bs.traf
                t.lat[:], t.lon[:], t.alt[:] = lat[k], lon[k], alt[k]
                t.hdg[:] = t.trk[:] = trk[k]
                t.tas[:] = t.gs[:] = gs[k]
                t.gsnorth[:], t.gseast[:], t.vs[:] = vn[k], ve[k], vs[k]
                t.coslat[:] = np.cos(np.radians(lat[k]))
                c0 = time.perf_counter()
                t.cd.update(t, t)
                c1 = time.perf_counter()
                t.cr.update(t.cd, t, t)
                c2 = time.perf_counter()
                if warm:
                    continue
                cd_ms.append((c1 - c0) * 1e3)
                cr_ms.append((c2 - c1) * 1e3)
                inconf.append(float(np.mean(t.cd.inconf)))
                pairs.append(len(t.cd.confpairs_unique))
            row.update(cd_ms=cd_ms, cr_ms=cr_ms, inconf=inconf, pairs=pairs)
    Path(args.out).write_text(json.dumps(out))
    return 0


def run_bluesky(
    args: argparse.Namespace, states: dict[int, list[Tick]], *, lookahead_s: float
) -> dict[str, Any] | str:
    """Run the BlueSky child on ``states``; its results, or why there are none."""
    try:
        version("bluesky-simulator")
    except PackageNotFoundError:
        return "bluesky-simulator is not installed (pip install -e '.[bench]')"
    params = AvoidanceParams()
    with tempfile.TemporaryDirectory(prefix="bench_gcs_") as tmp:
        states_path = Path(tmp) / "states.npz"
        out_path = Path(tmp) / "bluesky.json"
        log_path = Path(tmp) / "bluesky.log"
        bluesky_states(states, states_path)
        with log_path.open("w") as log:
            process = subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    "--role=bluesky",
                    f"--states={states_path}",
                    f"--out={out_path}",
                    f"--lookahead-s={lookahead_s}",
                    f"--r-lat-m={params.r_lat_m}",
                    f"--vo-m={params.vo_m}",
                ],
                stdout=log,
                stderr=subprocess.STDOUT,
                text=True,
            )
            try:
                process.wait(timeout=args.bluesky_timeout_s)
            except subprocess.TimeoutExpired:
                stop_child(process)
                return f"BlueSky did not finish within {args.bluesky_timeout_s:.0f} s"
        if process.returncode != 0 or not out_path.exists():
            tail = "\n".join(log_path.read_text().splitlines()[-15:])
            return f"BlueSky failed (exit {process.returncode}):\n{tail}"
        result: dict[str, Any] = json.loads(out_path.read_text())
        return result


# ----------------------------------------------------------------------------- report


def fmt(values: list[float]) -> str:
    return f"{pct(values, 50):.2f} / {pct(values, 95):.2f}"


def report_loops(results: list[LoopResult], args: argparse.Namespace) -> None:
    print(
        f"\n## Ground-station tick (GcsShell.step), {args.ticks} ticks at {RATE_HZ:.0f} Hz after"
        f" {args.warmup} warm-up ticks; median / p95 [ms]"
    )
    print("| N | " + " | ".join(PHASES) + " |")
    print("|---:|" + "---:|" * len(PHASES))
    for r in results:
        print(f"| {r.n} | " + " | ".join(fmt(r.phases_ms[p]) for p in PHASES) + " |")
    print(
        "\n| N | neighbours inside DMAX | aircraft in conflict | fleet_step alone, same"
        " snapshots (median / p95) [ms] | ticks over 100 ms | 10 Hz budget (p95 tick <= 100 ms)"
        " | target core <= 10 ms, tick <= 30 ms (median) | commands delivered |"
    )
    print("|---:|---:|---:|---:|---:|---|---|---:|")
    for r in results:
        core, tick = pct(r.phases_ms["core"], 50), pct(r.phases_ms["tick"], 50)
        budget = "met" if pct(r.phases_ms["tick"], 95) <= 1e3 / RATE_HZ else "MISSED"
        if r.n == TARGET_N:
            target = (
                f"core {'met' if core <= TARGET_CORE_MS else 'MISSED'}, "
                f"tick {'met' if tick <= TARGET_TICK_MS else 'MISSED'}"
            )
        else:
            target = "(set at N = 1000)"
        expected = r.n * (args.warmup + args.ticks)
        delivered = (
            "(no subscriber)"
            if args.no_sink
            else f"{r.delivered}/{expected} of {r.published}; {r.aircraft_heard} aircraft heard, "
            f"{r.fewest_per_aircraft}-{r.most_per_aircraft} of {args.warmup + args.ticks} each"
        )
        short = f"; {r.short_ticks} ticks commanded < N" if r.short_ticks else ""
        print(
            f"| {r.n} | {np.mean(r.neighbours):.2f} | {np.mean(r.conflict_fraction):.1%} |"
            f" {fmt(r.fleet_alone_ms)} | {r.overruns} | {budget} | {target} | {delivered}{short} |"
        )


def report_bluesky(
    bluesky: dict[str, Any] | str, results: list[LoopResult], *, lookahead_s: float
) -> None:
    print("\n## BlueSky conflict detection and resolution on the same states, same run")
    if isinstance(bluesky, str):
        print(f"(not run: {bluesky})")
        return
    params = AvoidanceParams()
    print(
        f"bluesky-simulator {bluesky['version']}, headless (mode='sim', detached=True);"
        f" detection methods registered: {', '.join(bluesky['methods'])}."
    )
    print(
        f"Zone: ZONER {params.r_lat_m / NM_M:.5f} NM = R {params.r_lat_m:.0f} m; ZONEDH"
        f" {params.vo_m / FT_M:.2f} ft = VO {params.vo_m:.0f} m (both half-heights: |dz| < VO);"
        f" DTLOOK {lookahead_s:.1f} s = DMAX {params.dmax_m:.0f} m / the largest closing speed"
        f" {2 * SPEED_MAX_MPS:.0f} m/s; RESO MVP; aircraft type {BLUESKY_ACTYPE}."
        " Time per step = cd.update + cr.update on the states, median over the steps."
    )
    ours = {r.n: r for r in results}
    print(
        "| N | method | steps | detection [ms] | MVP resolution [ms] | CD+CR [ms] |"
        " aircraft in conflict | conflict pairs | our fleet_step [ms] | our tick [ms] |"
        " CD+CR / our fleet_step | CD+CR / our tick |"
    )
    print("|---:|---|" + "---:|" * 10)
    for row in bluesky["results"]:
        label = "numpy" if row["method"] == "STATEBASED" else "C++"
        label = f"{row['method']} ({label})"
        if "error" in row:
            print(f"| {row['n']} | {label} | – | ({row['error']}) |" + " |" * 8)
            continue
        total = [a + b for a, b in zip(row["cd_ms"], row["cr_ms"], strict=True)]
        r = ours[row["n"]]
        step, tick = pct(r.phases_ms["fleet_step"], 50), pct(r.phases_ms["tick"], 50)
        cdcr = pct(total, 50)
        print(
            f"| {row['n']} | {label} | {len(total)} | {pct(row['cd_ms'], 50):.1f} |"
            f" {pct(row['cr_ms'], 50):.1f} | {cdcr:.1f} | {np.mean(row['inconf']):.1%} |"
            f" {np.mean(row['pairs']):.0f} | {step:.2f} | {tick:.2f} | {cdcr / step:.1f}x |"
            f" {cdcr / tick:.1f}x |"
        )


# ----------------------------------------------------------------------------- main


def parse_sizes(text: str) -> list[int]:
    sizes = [int(part) for part in text.split(",") if part.strip()]
    if not sizes or min(sizes) < 2:
        raise argparse.ArgumentTypeError("--n needs a comma-separated list of sizes >= 2")
    return sizes


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="examples:\n" + __doc__.rsplit("\n\n", 1)[1].rstrip(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--n", type=parse_sizes, default=[100, 500, 1000], help="fleet sizes")
    ap.add_argument("--with-2000", action="store_true", help="also N = 2000")
    ap.add_argument("--ticks", type=int, default=50, help="measured ticks per N (default 50)")
    ap.add_argument("--warmup", type=int, default=5, help="unmeasured ticks first (default 5)")
    ap.add_argument("--seed", type=int, default=0, help="the traffic generator's seed")
    ap.add_argument(
        "--bus",
        choices=("client", "peer"),
        default="client",
        help="client of a router started here (default), or a listening peer",
    )
    ap.add_argument(
        "--no-sink",
        action="store_true",
        help="no subscriber process (Zenoh may then not send the commands at all)",
    )
    ap.add_argument("--no-bluesky", action="store_true", help="skip the BlueSky baseline")
    ap.add_argument(
        "--bluesky-steps",
        type=int,
        default=5,
        help="measured ticks whose states BlueSky is timed on (default 5)",
    )
    ap.add_argument(
        "--bluesky-lookahead-s",
        type=float,
        default=None,
        help="BlueSky's DTLOOK (default DMAX / the largest closing speed)",
    )
    ap.add_argument("--bluesky-timeout-s", type=float, default=900.0)
    ap.add_argument(
        "--role", choices=("main", "sink", "bluesky"), default="main", help=argparse.SUPPRESS
    )
    ap.add_argument("--connect", help=argparse.SUPPRESS)
    ap.add_argument("--states", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--lookahead-s", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--r-lat-m", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--vo-m", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "sink":
        return asyncio.run(run_sink(args))
    if args.role == "bluesky":
        return run_bluesky_child(args)
    if args.ticks < 1 or args.warmup < 1:
        ap.error("--ticks and --warmup must be >= 1 (the first tick declares the publishers)")
    args.bluesky_steps = max(1, min(args.bluesky_steps, args.ticks))
    sizes = sorted(set(args.n) | ({2000} if args.with_2000 else set()))
    params = AvoidanceParams()
    lookahead_s = args.bluesky_lookahead_s or params.dmax_m / (2 * SPEED_MAX_MPS)
    load = os.getloadavg()
    print(
        f"# swarm_ca ground-station benchmark — {platform.processor() or platform.machine()},"
        f" {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__},"
        f" msgspec {msgspec.__version__}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    print(
        f"Traffic: benchmarks/traffic.py (seed {args.seed}), flown straight; states"
        f" {STATE_AGE_NS / 1e6:.0f} ms old at the tick; bus: ZenohBus {args.bus} on loopback"
        f"{' through a router' if args.bus == 'client' else ''}, multicast off,"
        f" {'no subscriber' if args.no_sink else 'one subscriber process counting commands'}."
    )
    results, states = asyncio.run(run_loops(args, sizes))
    report_loops(results, args)
    if not args.no_bluesky:
        bluesky = run_bluesky(args, states, lookahead_s=lookahead_s)
        report_bluesky(bluesky, results, lookahead_s=lookahead_s)
    load = os.getloadavg()
    print(f"\nload average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
