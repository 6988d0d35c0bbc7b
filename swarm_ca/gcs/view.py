"""The operator's view: the fleet as a rerun recording, for a browser on loopback and/or in a file.

Frames: positions in the fleet's local ENU frame (metres about its origin, x east, y north,
z up); time on the ``"time"`` timeline, UTC, from each frame's ``now_ns``.

Entities (module rule 2 keeps their number independent of the fleet size, commands aside):

==========================  ========================================================
``world/aircraft``          every aircraft, one :class:`rerun.Points3D`, labelled
                            ``"{id} {mode}"``, coloured normal / in conflict / in avoidance
``world/tracks``            non-cooperative tracks, one :class:`rerun.Points3D`
``world/velocity``          velocity vectors (``velocity_lead_s`` of flight), Arrows3D
``world/trails``            one strip per aircraft (and per labelled track), bounded
``world/conflicts``         one line per conflicting pair
``world/cones``             the active cone bounds, two rays per plane and own-ship: the
                            horizontal ones yellow, the vertical ones (in the plane of the
                            course) cyan
``commands/{id}/...``       ``course_rate_radps``, ``fpa_rate_radps``, ``speed_cmd_mps``
``events``                  :class:`rerun.TextLog`
==========================  ========================================================

Rules
-----
1. The web viewer binds 127.0.0.1 only and is released on :meth:`OperatorView.close`. rerun
   0.41's ``rr.serve_grpc`` / ``rr.serve_web_viewer`` bind every interface, and the web-viewer
   server they start lives until the process ends; so the recording is served by a
   ``rr.GrpcServerSink`` bound to 127.0.0.1, and the web viewer by the ``rerun`` CLI shipped in
   the rerun-sdk wheel as a child process (``--serve-web --bind 127.0.0.1``), which ``close``
   stops. The child runs with a private configuration with rerun's usage analytics off: a
   ground station talks to loopback only.
2. A frame is a fixed handful of batched entities whatever the number of aircraft (one
   ``Points3D`` for all aircraft, one ``LineStrips3D`` for all conflicts, ...). Commands are one
   entity per vehicle and series (separate plots with their own units), and each entity costs
   rerun a chunk: samples are buffered and sent ``command_batch`` frames at a time, vehicles
   staggered over the frames so that each frame pays for about ``1 / command_batch`` of them
   (they reach the viewer up to ``command_batch`` logged frames late), and by default only the
   vehicles in conflict or in avoidance are plotted, with one last sample when they leave
   (``command_scope="active"``; ``"all"`` plots every vehicle given).
3. Memory is bounded over any session: a trail holds at most ``trail_s / trail_sample_s``
   points and an aircraft unseen for ``trail_s`` is forgotten; at most ``command_batch``
   samples per vehicle are buffered; the gRPC server keeps at most ``server_memory_limit`` for
   late viewers (the oldest data is dropped); the file sink writes no footer (its manifest
   grows with the session), which the viewer and ``rerun.chunk.RrdReader`` read all the same.
4. Trails are sampled every ``trail_sample_s`` of frame time and logged when sampled, not every
   frame: a trail costs N x trail points only once per sample.
5. An entity that can become empty (tracks, conflicts, cones) is logged empty once when it
   empties, so the viewer never keeps showing a conflict that is over.
6. ``decimate = k`` logs every k-th call of :meth:`~OperatorView.log_frame` (the first one
   included); events are always logged.
7. :meth:`OperatorView.close` is idempotent: send the buffered commands, flush and disconnect
   the stream (closing the file and the gRPC server), stop the web-viewer child.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import logging
import math
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.parse
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Final, Literal, NamedTuple, Self

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import ArrayLike, NDArray

from swarm_ca.core import FleetDecision, Snapshot, Traffic
from swarm_ca.core.display import ActiveCones
from swarm_ca.io.world import TrackTable

_LOG: Final = logging.getLogger("swarm_ca.gcs.view")

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

TIMELINE: Final = "time"
WORLD: Final = "world"
AIRCRAFT: Final = "world/aircraft"
TRACKS: Final = "world/tracks"
VELOCITY: Final = "world/velocity"
TRAILS: Final = "world/trails"
CONFLICTS: Final = "world/conflicts"
CONES: Final = "world/cones"
COMMANDS: Final = "commands"
EVENTS: Final = "events"
COMMAND_SERIES: Final = ("course_rate_radps", "fpa_rate_radps", "speed_cmd_mps")
COMMAND_SCOPES: Final = ("all", "active")
CommandScope = Literal["all", "active"]
LOOPBACK: Final = "127.0.0.1"

# RGBA.
NORMAL_RGBA: Final = (90, 160, 255, 255)
CONFLICT_RGBA: Final = (255, 170, 0, 255)
AVOIDANCE_RGBA: Final = (235, 40, 40, 255)
TRACK_RGBA: Final = (190, 90, 255, 255)
CONFLICT_LINE_RGBA: Final = (255, 120, 0, 255)
CONE_H_RGBA: Final = (255, 225, 0, 255)
CONE_V_RGBA: Final = (0, 220, 220, 255)

_WEB_START_TIMEOUT_S: Final = 15.0
_WEB_STOP_TIMEOUT_S: Final = 5.0


class CommandSample(NamedTuple):
    """One vehicle's command: course rate (ccw +), flight-path-angle rate (rad/s), speed (m/s)."""

    course_rate_radps: float
    fpa_rate_radps: float
    speed_cmd_mps: float


@dataclass(frozen=True, slots=True)
class ViewOptions:
    """How much the view draws and keeps (module rules 2-6).

    Attributes
    ----------
    trail_s : float
        Length of a trail, seconds of flight.
    trail_sample_s : float
        Time between two trail points, seconds (trails are logged when sampled).
    ray_length_m : float
        Length of the cone-bound rays, metres (DMAX of the default parameters).
    velocity_lead_s : float
        Velocity arrows show this many seconds of flight.
    point_radius_m : float
        Radius of the aircraft and track points, metres.
    decimate : int
        Log every k-th frame.
    command_batch : int
        Command samples per vehicle sent at once.
    command_scope : {"all", "active"}
        Plot the commands of every vehicle given, or only of those in conflict or in
        avoidance (and one last sample when they leave), which is what a large fleet affords.
    server_memory_limit : str
        What the gRPC server keeps for late viewers, e.g. ``"1GiB"`` or ``"25%"``.
    """

    trail_s: float = 60.0
    trail_sample_s: float = 1.0
    ray_length_m: float = 400.0
    velocity_lead_s: float = 5.0
    point_radius_m: float = 4.0
    decimate: int = 1
    command_batch: int = 10
    command_scope: CommandScope = "active"
    server_memory_limit: str = "1GiB"

    def __post_init__(self) -> None:
        for name in (
            "trail_s",
            "trail_sample_s",
            "ray_length_m",
            "velocity_lead_s",
            "point_radius_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if self.command_scope not in COMMAND_SCOPES:
            raise ValueError(
                f"command_scope must be one of {COMMAND_SCOPES}, got {self.command_scope!r}"
            )
        for name in ("decimate", "command_batch"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")

    @property
    def trail_points(self) -> int:
        """Most points a trail holds."""
        return max(2, math.ceil(self.trail_s / self.trail_sample_s))


# --------------------------------------------------------------------------- helpers for callers
def conflicts_of(decision: FleetDecision) -> list[tuple[int, int, int]]:
    """(vehicle id, partner id, partner kind) rows of a fleet decision's conflicts."""
    owners = decision.ids[decision.partner_owner]
    return [
        (int(a), int(b), int(k))
        for a, b, k in zip(owners, decision.partner_id, decision.partner_kind, strict=True)
    ]


def conflicts_of_cones(cones: ActiveCones) -> list[tuple[int, int, int]]:
    """(vehicle id, partner id, partner kind) rows of an ``active_cone_bounds`` result."""
    owners = cones.ids[cones.partner_owner]
    return [
        (int(a), int(b), int(k))
        for a, b, k in zip(owners, cones.partner_id, cones.partner_kind, strict=True)
    ]


def commands_of(decision: FleetDecision) -> dict[int, CommandSample]:
    """Every vehicle's commanded course rate, flight-path-angle rate and (Kestrel) speed."""
    return {
        int(vid): CommandSample(float(c), float(f), float(s))
        for vid, c, f, s in zip(
            decision.ids,
            decision.course_rate_radps,
            decision.fpa_rate_radps,
            decision.kestrel[:, 2],
            strict=True,
        )
    }


def track_labels(table: TrackTable) -> list[str]:
    """Stable labels ``"T{sensor}/{track}"`` of a snapshot's tracks, in core-id order."""
    return [f"T{s}/{t}" for s, t in zip(table.sensor_ids, table.track_ids, strict=True)]


def free_tcp_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


def _velocity_enu(traffic: Traffic) -> FloatArray:
    cos_g = np.cos(traffic.fpa_rad)
    return np.column_stack(
        (
            traffic.speed_mps * cos_g * np.cos(traffic.course_rad),
            traffic.speed_mps * cos_g * np.sin(traffic.course_rad),
            traffic.speed_mps * np.sin(traffic.fpa_rad),
        )
    )


# ------------------------------------------------------------------------------------ trails
class _Trails:
    """Bounded trails keyed by aircraft id or track label (rule 3): one ring buffer per key."""

    def __init__(self, *, points: int, forget_after_ns: int) -> None:
        self._k = points
        self._forget_after_ns = forget_after_ns
        self._slots: dict[int | str, int] = {}
        self._free: list[int] = []
        self._buf = np.zeros((0, points, 3), dtype=np.float32)
        self._count = np.zeros(0, dtype=np.int64)
        self._head = np.zeros(0, dtype=np.int64)
        self._seen_ns = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return len(self._slots)

    @property
    def points_held(self) -> int:
        """Trail points currently held, over every key."""
        return int(self._count.sum())

    def append(self, now_ns: int, keys: Sequence[int | str], pos_enu_m: FloatArray) -> None:
        """Add one point per key, forget keys unseen for ``forget_after_ns``."""
        slots = np.array([self._slot(k) for k in keys], dtype=np.int64)
        if slots.size:
            head = self._head[slots]
            self._buf[slots, head] = pos_enu_m
            self._head[slots] = (head + 1) % self._k
            self._count[slots] = np.minimum(self._count[slots] + 1, self._k)
            self._seen_ns[slots] = now_ns
        for key, slot in list(self._slots.items()):
            if now_ns - int(self._seen_ns[slot]) > self._forget_after_ns:
                del self._slots[key]
                self._count[slot] = 0
                self._free.append(slot)

    def strips(self, keys: Sequence[int | str]) -> tuple[NDArray[np.float32], list[int]]:
        """Trails of ``keys`` with at least 2 points, as one array (S, points, 3), oldest first.

        Shorter trails are padded at the front with their oldest point (zero-length segments,
        invisible), so that every strip has the same length and rerun takes them as one array.
        Also returns the positions in ``keys`` of the strips.
        """
        found = [(i, self._slots[k]) for i, k in enumerate(keys) if k in self._slots]
        picked = [(i, s) for i, s in found if self._count[s] >= 2]
        if not picked:
            return np.zeros((0, self._k, 3), dtype=np.float32), []
        where = [i for i, _ in picked]
        slots = np.array([s for _, s in picked], dtype=np.int64)
        count = self._count[slots][:, None]
        j = np.arange(self._k)[None, :]
        idx = (self._head[slots][:, None] - count + np.maximum(j - (self._k - count), 0)) % self._k
        return self._buf[slots[:, None], idx], where

    def _slot(self, key: int | str) -> int:
        slot = self._slots.get(key)
        if slot is not None:
            return slot
        if not self._free:
            self._grow()
        slot = self._free.pop()
        self._slots[key] = slot
        self._count[slot] = 0
        self._head[slot] = 0
        return slot

    def _grow(self) -> None:
        old = self._buf.shape[0]
        new = max(8, 2 * old)
        buf = np.zeros((new, self._k, 3), dtype=np.float32)
        buf[:old] = self._buf
        self._buf = buf
        self._count = np.concatenate((self._count, np.zeros(new - old, dtype=np.int64)))
        self._head = np.concatenate((self._head, np.zeros(new - old, dtype=np.int64)))
        self._seen_ns = np.concatenate((self._seen_ns, np.zeros(new - old, dtype=np.int64)))
        self._free.extend(range(new - 1, old - 1, -1))


# ---------------------------------------------------------------------------------- commands
class _CommandSeries:
    """Command samples buffered per vehicle and sent in staggered batches (rules 2, 3)."""

    def __init__(self, *, batch: int) -> None:
        self._batch = batch
        self._rows: dict[int, list[tuple[int, float, float, float]]] = {}
        self._phase: dict[int, int] = {}
        self._next_phase = 0
        self._frame = 0

    @property
    def samples_held(self) -> int:
        """Samples buffered and not yet sent."""
        return sum(len(r) for r in self._rows.values())

    def add(self, now_ns: int, commands: Mapping[int, tuple[float, float, float]]) -> None:
        for vid, (course_rate, fpa_rate, speed) in commands.items():
            key = int(vid)
            rows = self._rows.get(key)
            if rows is None:
                rows = self._rows[key] = []
                self._phase[key] = self._next_phase
                self._next_phase = (self._next_phase + 1) % self._batch
            rows.append((now_ns, float(course_rate), float(fpa_rate), float(speed)))

    def due(self) -> list[rr.chunk.Chunk]:
        """Chunks of the vehicles whose turn it is this frame; advances the frame."""
        phase = self._frame % self._batch
        self._frame += 1
        return self._take([vid for vid, p in self._phase.items() if p == phase])

    def all(self) -> list[rr.chunk.Chunk]:
        """Chunks of everything buffered."""
        return self._take(list(self._rows))

    def _take(self, vids: list[int]) -> list[rr.chunk.Chunk]:
        chunks = []
        for vid in vids:
            rows = self._rows.pop(vid, None)
            self._phase.pop(vid, None)
            if not rows:
                continue
            data = np.array([r[1:] for r in rows], dtype=np.float64)
            stamps = np.array([r[0] for r in rows], dtype="datetime64[ns]")
            index = rr.TimeColumn(TIMELINE, timestamp=stamps)
            for k, name in enumerate(COMMAND_SERIES):
                chunks.append(
                    rr.chunk.Chunk.from_columns(
                        f"{COMMANDS}/{vid}/{name}",
                        [index],
                        rr.Scalars.columns(scalars=data[:, k]),
                    )
                )
        return chunks


# ------------------------------------------------------------------------------ web viewer
def _web_viewer_command(*, web_port: int, grpc_url: str) -> list[str]:
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise RuntimeError("the rerun CLI (package rerun_cli, part of rerun-sdk) is not installed")
    exe = Path(spec.origin).with_name("rerun")
    if not exe.exists():
        raise RuntimeError(f"the rerun CLI is not where rerun-sdk installs it: {exe}")
    return [
        str(exe),
        "--serve-web",
        "--bind",
        LOOPBACK,
        "--web-viewer-port",
        str(web_port),
        grpc_url,
    ]


def _private_rerun_env(root: Path) -> dict[str, str]:
    """The child's environment: its own rerun configuration, usage analytics off (rule 1)."""
    config_home = root / "config"
    data_home = root / "data"
    (config_home / "rerun").mkdir(parents=True)
    settings = {
        "analytics_enabled": False,
        "analytics_id": "0" * 32,
        "metadata": {},
        "config_file_path": str(config_home / "rerun" / "analytics.json"),
        "data_dir_path": str(data_home / "rerun" / "analytics"),
    }
    (config_home / "rerun" / "analytics.json").write_text(json.dumps(settings))
    env = dict(os.environ)
    env["XDG_CONFIG_HOME"] = str(config_home)
    env["XDG_DATA_HOME"] = str(data_home)
    return env


def _wait_for_port(port: int, *, child: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if child.poll() is not None:
            raise RuntimeError(f"the web-viewer server exited with status {child.returncode}")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.2)
            if s.connect_ex((LOOPBACK, port)) == 0:
                return
        time.sleep(0.05)
    raise RuntimeError(f"the web-viewer server did not listen on {LOOPBACK}:{port}")


def _blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=f"/{WORLD}", name="fleet (ENU m)"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin=f"/{COMMANDS}", name="commands"),
                rrb.TextLogView(origin=f"/{EVENTS}", name="events"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


# ------------------------------------------------------------------------------------- view
class OperatorView:
    """The operator's rerun view (module rules 1-7); create it with :meth:`open`.

    One view per process thread: ``log_frame`` and ``event`` are called from one thread (the
    ground station's tick, or a watcher's loop).
    """

    def __init__(
        self,
        stream: rr.RecordingStream,
        *,
        options: ViewOptions,
        save_path: Path | None,
        grpc_url: str | None,
        url: str | None,
        child: subprocess.Popen[bytes] | None,
        child_dir: Path | None,
        child_log: IO[bytes] | None,
    ) -> None:
        self._rec = stream
        self._options = options
        self._save_path = save_path
        self._grpc_url = grpc_url
        self._url = url
        self._child = child
        self._child_dir = child_dir
        self._child_log = child_log
        self._closed = False
        self._calls = 0
        self._frames_logged = 0
        self._trails = _Trails(
            points=options.trail_points, forget_after_ns=int(options.trail_s * 1e9)
        )
        self._last_trail_ns: int | None = None
        self._commands = _CommandSeries(batch=options.command_batch)
        self._nonempty: set[str] = set()
        self._active: set[int] = set()

    @classmethod
    def open(
        cls,
        *,
        web_port: int | None,
        save_path: Path | None,
        application_id: str = "swarm_ca",
        grpc_port: int | None = None,
        options: ViewOptions | None = None,
    ) -> OperatorView:
        """Open a view served to a browser on 127.0.0.1, saved to a file, or both.

        Parameters
        ----------
        web_port : int or None
            Port of the web viewer on 127.0.0.1 (0: any free port); None serves nothing.
        save_path : Path or None
            Where to write the recording (``.rrd``, overwritten); None writes nothing.
        application_id : str
            The recording's application id (the viewer groups recordings by it).
        grpc_port : int, optional
            Port of the recording's gRPC server on 127.0.0.1 (with ``web_port``); a free one
            by default.
        options : ViewOptions, optional
            Trails, rays, decimation, batching; the defaults otherwise.

        Raises
        ------
        ValueError
            When neither ``web_port`` nor ``save_path`` is given.
        RuntimeError
            When the web-viewer server does not start.
        """
        if web_port is None and save_path is None:
            raise ValueError("give a web port, a save path, or both")
        opts = ViewOptions() if options is None else options
        stream = rr.RecordingStream(application_id, send_properties=True)
        sinks: list[Any] = []
        grpc_url: str | None = None
        if web_port is not None:
            port = free_tcp_port() if grpc_port in (None, 0) else grpc_port
            server = rr.GrpcServerSink(
                bind_ip=LOOPBACK, port=port, server_memory_limit=opts.server_memory_limit
            )
            grpc_url = server.uri
            sinks.append(server)
        if save_path is not None:
            save_path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(save_path, write_footer=False))
        stream.set_sinks(*sinks, default_blueprint=_blueprint())
        child = None
        child_dir = None
        child_log = None
        url = None
        if web_port is not None and grpc_url is not None:
            http_port = free_tcp_port() if web_port == 0 else web_port
            child_dir = Path(tempfile.mkdtemp(prefix="swarm_ca_view_"))
            child_log = (child_dir / "web_viewer.log").open("wb")
            try:
                child = subprocess.Popen(
                    _web_viewer_command(web_port=http_port, grpc_url=grpc_url),
                    stdin=subprocess.DEVNULL,
                    stdout=child_log,
                    stderr=subprocess.STDOUT,
                    env=_private_rerun_env(child_dir),
                )
                _wait_for_port(http_port, child=child, timeout_s=_WEB_START_TIMEOUT_S)
            except BaseException:
                _stop_child(child)
                child_log.close()
                shutil.rmtree(child_dir, ignore_errors=True)
                stream.disconnect()
                raise
            url = f"http://{LOOPBACK}:{http_port}/?url={urllib.parse.quote(grpc_url, safe='')}"
            _LOG.info("operator view: web viewer at %s", url)
        view = cls(
            stream,
            options=opts,
            save_path=save_path,
            grpc_url=grpc_url,
            url=url,
            child=child,
            child_dir=child_dir,
            child_log=child_log,
        )
        stream.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if save_path is not None:
            _LOG.info("operator view: recording to %s", save_path)
        return view

    # ---------------------------------------------------------------------------- properties
    @property
    def url(self) -> str | None:
        """The web viewer's URL (``http://127.0.0.1:{web port}/?url=...``), if served."""
        return self._url

    @property
    def grpc_url(self) -> str | None:
        """The recording's gRPC URL (``rerun+http://127.0.0.1:{port}/proxy``), if served."""
        return self._grpc_url

    @property
    def save_path(self) -> Path | None:
        """Where the recording is written, if anywhere."""
        return self._save_path

    @property
    def options(self) -> ViewOptions:
        """The view's options."""
        return self._options

    @property
    def frames_logged(self) -> int:
        """Frames logged so far (after decimation)."""
        return self._frames_logged

    @property
    def trail_count(self) -> int:
        """Trails currently held."""
        return len(self._trails)

    @property
    def trail_points_held(self) -> int:
        """Trail points currently held, over every trail (rule 3)."""
        return self._trails.points_held

    @property
    def command_samples_held(self) -> int:
        """Command samples buffered and not yet sent (rule 3)."""
        return self._commands.samples_held

    # ---------------------------------------------------------------------------- logging
    def event(self, now_ns: int, text: str, *, level: str = "INFO") -> None:
        """Log one event line at ``now_ns`` under ``events`` (always, whatever ``decimate``)."""
        self._check_open()
        self._set_time(now_ns)
        self._rec.log(EVENTS, rr.TextLog(text, level=level))

    def log_frame(
        self,
        now_ns: int,
        *,
        snapshot: Snapshot,
        in_avoidance: Mapping[int, bool] | ArrayLike | None = None,
        conflicts: Iterable[tuple[int, int, int]] = (),
        cone_bounds: ActiveCones | None = None,
        commands: Mapping[int, tuple[float, float, float]] | None = None,
        modes: Mapping[int, str] | None = None,
        track_labels: Sequence[str] | None = None,
    ) -> bool:
        """Log one frame of the fleet at ``now_ns`` (UTC ns); whether it was logged (rule 6).

        Parameters
        ----------
        now_ns : int
            The frame's time, UTC ns.
        snapshot : Snapshot
            Aircraft (n) and tracks (m) in the local ENU frame, metres.
        in_avoidance : mapping of vehicle id to bool, or array of bool of shape (n,), optional
            Which aircraft fly an avoidance manoeuvre (an array is aligned with
            ``snapshot.aircraft.ids``).
        conflicts : iterable of (vehicle id, partner id, partner kind)
            Conflicting pairs; kind 0 a fleet aircraft, 1 a track (its id in ``snapshot.tracks``).
        cone_bounds : ActiveCones, optional
            :func:`swarm_ca.core.display.active_cone_bounds` of the own-ships to draw.
        commands : mapping of vehicle id to (course rate rad/s, fpa rate rad/s, speed m/s)
            The commands to plot (:class:`CommandSample` or any 3-tuple).
        modes : mapping of vehicle id to str, optional
            Autopilot modes, shown in the labels.
        track_labels : sequence of str of length m, optional
            Stable names of the tracks (:func:`track_labels`); labelled tracks get trails.
        """
        self._check_open()
        self._calls += 1
        if (self._calls - 1) % self._options.decimate != 0:
            return False
        self._frames_logged += 1
        self._set_time(now_ns)
        ac, tr = snapshot.aircraft, snapshot.tracks
        ids = [int(v) for v in ac.ids]
        avoiding = _aligned(in_avoidance, ids)
        conflict_rows = list(conflicts)
        involved = {int(a) for a, _, _ in conflict_rows}
        involved |= {int(b) for _, b, k in conflict_rows if int(k) == 0}
        in_conflict = np.array([vid in involved for vid in ids], dtype=np.bool_)
        colors = np.empty((len(ids), 4), dtype=np.uint8)
        colors[:] = NORMAL_RGBA
        colors[in_conflict] = CONFLICT_RGBA
        colors[avoiding] = AVOIDANCE_RGBA
        mode_of = {} if modes is None else modes
        labels = [f"{vid} {mode_of[vid]}" if mode_of.get(vid) else str(vid) for vid in ids]
        radius = self._options.point_radius_m
        self._rec.log(
            AIRCRAFT, rr.Points3D(ac.pos_enu_m, colors=colors, labels=labels, radii=radius)
        )
        self._rec.log(
            VELOCITY,
            rr.Arrows3D(
                origins=ac.pos_enu_m,
                vectors=_velocity_enu(ac) * self._options.velocity_lead_s,
                colors=colors,
            ),
        )
        names = list(track_labels) if track_labels is not None else [f"T{int(v)}" for v in tr.ids]
        if len(names) != len(tr):
            raise ValueError(f"track_labels has {len(names)} names for {len(tr)} tracks")
        self._maybe_empty(
            TRACKS,
            len(tr),
            lambda: rr.Points3D(tr.pos_enu_m, colors=TRACK_RGBA, labels=names, radii=radius),
            _no_points,
        )
        self._log_conflicts(snapshot, conflict_rows)
        self._log_cones(snapshot, cone_bounds)
        self._log_trails(now_ns, snapshot, ids, colors, track_labels)
        active = {vid for vid, a, c in zip(ids, avoiding, in_conflict, strict=True) if a or c}
        if commands and self._options.command_scope == "active":
            # Those active now, and those that just stopped (their last sample).
            shown = active | (self._active - active)
            commands = {vid: commands[vid] for vid in shown if vid in commands}
        self._active = active
        if commands:
            self._commands.add(now_ns, commands)
        chunks = self._commands.due()
        if chunks:
            rr.send_chunks(chunks, recording=self._rec)
        return True

    def flush(self) -> None:
        """Send the buffered commands and flush the stream to its sinks."""
        self._check_open()
        chunks = self._commands.all()
        if chunks:
            rr.send_chunks(chunks, recording=self._rec)
        self._rec.flush()

    def close(self) -> None:
        """Flush and release everything (rule 7); idempotent."""
        if self._closed:
            return
        try:
            chunks = self._commands.all()
            if chunks:
                rr.send_chunks(chunks, recording=self._rec)
            self._rec.flush()
        finally:
            self._closed = True
            self._rec.disconnect()
            _stop_child(self._child)
            if self._child_log is not None:
                self._child_log.close()
            if self._child_dir is not None:
                shutil.rmtree(self._child_dir, ignore_errors=True)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ---------------------------------------------------------------------------- internals
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the operator view is closed")

    def _set_time(self, now_ns: int) -> None:
        self._rec.set_time(TIMELINE, timestamp=np.datetime64(int(now_ns), "ns"))

    def _maybe_empty(
        self, path: str, count: int, full: Callable[[], Any], empty: Callable[[], Any]
    ) -> None:
        """Log ``full()`` when there is something, ``empty()`` once when it empties (rule 5)."""
        if count:
            self._rec.log(path, full())
            self._nonempty.add(path)
        elif path in self._nonempty:
            self._rec.log(path, empty())
            self._nonempty.discard(path)

    def _log_conflicts(self, snapshot: Snapshot, rows: list[tuple[int, int, int]]) -> None:
        ac, tr = snapshot.aircraft, snapshot.tracks
        seen: set[tuple[int, int, int]] = set()
        strips = []
        for a, b, kind in rows:
            low, high = sorted((int(a), int(b)))
            key = (0, low, high) if int(kind) == 0 else (1, int(a), int(b))
            if key in seen:
                continue
            seen.add(key)
            p = _position(ac, int(a))
            q = _position(ac if int(kind) == 0 else tr, int(b))
            if p is not None and q is not None:
                strips.append(np.stack((p, q)))
        self._maybe_empty(
            CONFLICTS,
            len(strips),
            lambda: rr.LineStrips3D(np.array(strips), colors=CONFLICT_LINE_RGBA, radii=0.8),
            _no_strips,
        )

    def _log_cones(self, snapshot: Snapshot, cones: ActiveCones | None) -> None:
        rays, colors = cone_rays(snapshot, cones, length_m=self._options.ray_length_m)
        self._maybe_empty(
            CONES,
            rays.shape[0],
            lambda: rr.LineStrips3D(rays, colors=colors, radii=0.5),
            _no_strips,
        )

    def _log_trails(
        self,
        now_ns: int,
        snapshot: Snapshot,
        ids: list[int],
        colors: NDArray[np.uint8],
        track_names: Sequence[str] | None,
    ) -> None:
        sample_ns = int(self._options.trail_sample_s * 1e9)
        if self._last_trail_ns is not None and now_ns - self._last_trail_ns < sample_ns:
            return
        self._last_trail_ns = now_ns
        keys: list[int | str] = list(ids)
        pos = snapshot.aircraft.pos_enu_m
        if track_names is not None and len(snapshot.tracks):
            keys.extend(track_names)
            pos = np.concatenate((pos, snapshot.tracks.pos_enu_m))
        self._trails.append(now_ns, keys, pos)
        strips, where = self._trails.strips(keys)
        strip_colors = np.empty((len(where), 4), dtype=np.uint8)
        strip_colors[:] = TRACK_RGBA
        of_aircraft = np.array(where, dtype=np.int64) < len(ids)
        strip_colors[of_aircraft] = colors[np.array(where, dtype=np.int64)[of_aircraft]]
        self._maybe_empty(
            TRAILS,
            len(where),
            lambda: rr.LineStrips3D(strips, colors=strip_colors, radii=0.4),
            _no_strips,
        )


def cone_rays(
    snapshot: Snapshot, cones: ActiveCones | None, *, length_m: float
) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
    """The active cone bounds as rays from each own-ship, and their colours.

    Parameters
    ----------
    snapshot : Snapshot
        Where the own-ships are (ENU m) and their courses.
    cones : ActiveCones or None
        :func:`swarm_ca.core.display.active_cone_bounds`; own-ships not in ``snapshot`` are
        skipped.
    length_m : float
        Length of every ray, metres.

    Returns
    -------
    rays : ndarray of float32, shape (S, 2, 3)
        Start (the own-ship) and end of each ray, ENU m: horizontal bounds first (dn, up per
        own-ship), then vertical ones (dn, up per own-ship, in the vertical plane of its course).
    colors : ndarray of uint8, shape (S, 4)
        :data:`CONE_H_RGBA` or :data:`CONE_V_RGBA`.
    """
    empty = (np.zeros((0, 2, 3), dtype=np.float32), np.zeros((0, 4), dtype=np.uint8))
    ac = snapshot.aircraft
    if cones is None or len(cones) == 0 or len(ac) == 0:
        return empty
    k = np.minimum(np.searchsorted(ac.ids, cones.ids), len(ac) - 1)
    present = ac.ids[k] == cones.ids
    parts: list[FloatArray] = []
    colors: list[NDArray[np.uint8]] = []
    h = present & cones.has_horizontal
    if h.any():
        bounds = np.stack((cones.course_dn_rad[h], cones.course_up_rad[h]), axis=1).reshape(-1)
        d = np.column_stack((np.cos(bounds), np.sin(bounds), np.zeros(bounds.shape[0])))
        parts.append(_rays(np.repeat(ac.pos_enu_m[k[h]], 2, axis=0), d, length_m))
        colors.append(np.tile(np.array(CONE_H_RGBA, dtype=np.uint8), (bounds.shape[0], 1)))
    v = present & cones.has_vertical
    if v.any():
        bounds = np.stack((cones.fpa_dn_rad[v], cones.fpa_up_rad[v]), axis=1).reshape(-1)
        course = np.repeat(ac.course_rad[k[v]], 2)
        c = np.cos(bounds)
        d = np.column_stack((c * np.cos(course), c * np.sin(course), np.sin(bounds)))
        parts.append(_rays(np.repeat(ac.pos_enu_m[k[v]], 2, axis=0), d, length_m))
        colors.append(np.tile(np.array(CONE_V_RGBA, dtype=np.uint8), (bounds.shape[0], 1)))
    if not parts:
        return empty
    return np.concatenate(parts).astype(np.float32), np.concatenate(colors)


def _rays(start_m: FloatArray, direction: FloatArray, length_m: float) -> FloatArray:
    return np.stack((start_m, start_m + length_m * direction), axis=1)


def _no_strips() -> rr.LineStrips3D:
    return rr.LineStrips3D(np.zeros((0, 2, 3), dtype=np.float32))


def _no_points() -> rr.Points3D:
    return rr.Points3D(np.zeros((0, 3), dtype=np.float32))


def _aligned(values: Mapping[int, bool] | ArrayLike | None, ids: list[int]) -> BoolArray:
    if values is None:
        return np.zeros(len(ids), dtype=np.bool_)
    if isinstance(values, Mapping):
        return np.array([bool(values.get(vid, False)) for vid in ids], dtype=np.bool_)
    arr = np.asarray(values, dtype=np.bool_).reshape(-1)
    if arr.shape[0] != len(ids):
        raise ValueError(f"in_avoidance has {arr.shape[0]} entries for {len(ids)} aircraft")
    return arr


def _position(traffic: Traffic, entity_id: int) -> FloatArray | None:
    k = int(np.searchsorted(traffic.ids, entity_id))
    if k >= len(traffic) or int(traffic.ids[k]) != entity_id:
        return None
    return np.asarray(traffic.pos_enu_m[k], dtype=np.float64)


def _stop_child(child: subprocess.Popen[bytes] | None) -> None:
    """Stop the web-viewer child: SIGINT (it exits at once), then SIGKILL if it lingers."""
    if child is None or child.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        child.send_signal(signal.SIGINT)
    try:
        child.wait(timeout=_WEB_STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait(timeout=_WEB_STOP_TIMEOUT_S)
