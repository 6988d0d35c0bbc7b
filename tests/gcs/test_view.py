"""The operator's view: recordings read back, bounded trails, events, web serving, the watcher.

Frames as in the core (local ENU metres, courses counter-clockwise from east); times UTC ns.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import warnings
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun as rr
import zenoh

from swarm_ca.cli import COMMANDS
from swarm_ca.core import AvoidanceParams, FleetMemory, Snapshot, Traffic, fleet_step
from swarm_ca.core.display import active_cone_bounds
from swarm_ca.gcs.events import INFO, WARN, EventTracker
from swarm_ca.gcs.view import (
    AIRCRAFT,
    CONES,
    CONFLICTS,
    EVENTS,
    TIMELINE,
    TRACKS,
    TRAILS,
    VELOCITY,
    OperatorView,
    ViewOptions,
    commands_of,
    cone_rays,
    conflicts_of,
    free_tcp_port,
)
from swarm_ca.gcs.view_cli import Watcher, main
from swarm_ca.io.bus import InMemoryNetwork, Member, ZenohBus
from swarm_ca.io.bus_config import BusConfig, to_zenoh_config
from swarm_ca.io.inbox import Inbox
from swarm_ca.io.keys import Category, state_key
from swarm_ca.io.messages import Command, Encoder, Intent, Track, TrackReport, VehicleState
from swarm_ca.io.world import Origin

FLEET = "alpha"
T0_NS = 1_800_000_000_000_000_000
DT_NS = 100_000_000
PARAMS = AvoidanceParams()
ORIGIN = Origin(39.78, -84.08, 300.0)
GCS_ID = 900


# ----------------------------------------------------------------------------------- reading
def read_chunks(path: Path) -> list[Any]:
    """Every chunk of a recording (the view writes no footer: rerun warns, as it should)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer", category=Warning)
        return list(rr.chunk.RrdReader(path).stream().to_chunks())


def rows_per_entity(chunks: list[Any]) -> Counter[str]:
    counts: Counter[str] = Counter()
    for c in chunks:
        counts[c.entity_path] += c.num_rows
    return counts


def column(chunks: list[Any], entity: str, name: str) -> list[Any]:
    """One column of an entity over all its chunks, ordered by the ``time`` timeline."""
    rows: list[tuple[Any, Any]] = []
    for c in chunks:
        if c.entity_path != f"/{entity}":
            continue
        batch = c.to_record_batch()
        # As integers: a nanosecond timestamp does not convert to datetime without pandas.
        timeline = batch.column(batch.schema.get_field_index(TIMELINE))
        times = timeline.cast("int64").to_pylist()
        values = batch.column(batch.schema.get_field_index(name)).to_pylist()
        rows.extend(zip(times, values, strict=True))
    rows.sort(key=lambda r: r[0])
    return [v for _, v in rows]


def event_texts(chunks: list[Any]) -> list[str]:
    return [t for row in column(chunks, EVENTS, "TextLog:text") for t in row]


def times_ns(chunks: list[Any], entity: str) -> list[int]:
    out: list[int] = []
    for c in chunks:
        if c.entity_path == f"/{entity}":
            assert TIMELINE in c.timeline_names
            batch = c.to_record_batch()
            stamps = batch.column(batch.schema.get_field_index(TIMELINE))
            out.extend(int(v) for v in stamps.cast("int64").to_pylist())
    return sorted(out)


# ----------------------------------------------------------------------------------- scenes
def head_on(t_s: float, *, extra: int = 0) -> Traffic:
    """Vehicles 1 and 2 closing head-on along x (meeting at t = 7.5 s), plus far-away others."""
    x = -150.0 + 20.0 * t_s
    ids = [1, 2, *range(10, 10 + extra)]
    pos = [[x, 0.0, 100.0], [-x, 0.0, 100.0]] + [
        [0.0, 2000.0 + 100.0 * k, 100.0] for k in range(extra)
    ]
    course = [0.0, math.pi] + [math.pi / 2] * extra
    return Traffic.create(ids, pos, [20.0] * len(ids), course)


def log_session(view: OperatorView, frames: int, *, extra: int = 0) -> list[int]:
    """Fly the head-on pair through the view as the ground station would; the frame times."""
    memory = FleetMemory.empty()
    tracks = Traffic.create([1], [[300.0, -300.0, 120.0]], [15.0], [2.0])
    stamps = []
    for k in range(frames):
        now_ns = T0_NS + k * DT_NS
        snap = Snapshot.of(head_on(k * 0.1, extra=extra), tracks)
        previous = memory
        memory, decision = fleet_step(memory, snap, PARAMS)
        conflicted = [int(v) for v in decision.ids[decision.in_conflict]]
        cones = active_cone_bounds(
            snap, conflicted, flags={v: previous.get(v).flags for v in conflicted}, params=PARAMS
        )
        view.log_frame(
            now_ns,
            snapshot=snap,
            in_avoidance=decision.in_conflict,
            conflicts=conflicts_of(decision),
            cone_bounds=cones,
            commands=commands_of(decision),
            modes={1: "AUTO", 2: "GUIDED"},
            track_labels=["T100/7"],
        )
        stamps.append(now_ns)
    return stamps


# ------------------------------------------------------------------------------ recording
def test_a_saved_session_reads_back_with_every_entity_on_the_time_timeline(tmp_path: Path) -> None:
    path = tmp_path / "session.rrd"
    view = OperatorView.open(web_port=None, save_path=path, options=ViewOptions(command_batch=4))
    stamps = log_session(view, 30)
    view.event(stamps[3], "something happened", level=WARN)
    view.close()
    view.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        view.event(stamps[-1], "too late")

    chunks = read_chunks(path)
    rows = rows_per_entity(chunks)
    for entity in (AIRCRAFT, VELOCITY, TRACKS, CONFLICTS, CONES):
        assert rows[f"/{entity}"] == 30, entity
        assert times_ns(chunks, entity) == stamps, entity
    assert rows[f"/{EVENTS}"] == 1
    # Trails are sampled once per second of frame time: frames 0, 10, 20; the first has one
    # point per aircraft only, so nothing to draw yet.
    assert rows[f"/{TRAILS}"] == 2
    # Commands (scope "active"): both vehicles are in conflict throughout, 3 series each.
    for vid in (1, 2):
        for series in ("course_rate_radps", "fpa_rate_radps", "speed_cmd_mps"):
            assert rows[f"/commands/{vid}/{series}"] == 30
            assert times_ns(chunks, f"commands/{vid}/{series}") == stamps

    positions = column(chunks, AIRCRAFT, "Points3D:positions")
    assert np.allclose(positions[0], head_on(0.0).pos_enu_m, atol=1e-3)
    assert np.allclose(positions[-1], head_on(2.9).pos_enu_m, atol=1e-3)
    labels = column(chunks, AIRCRAFT, "Points3D:labels")
    assert labels[0] == ["1 AUTO", "2 GUIDED"]
    assert column(chunks, TRACKS, "Points3D:labels")[0] == ["T100/7"]
    # Two aircraft listing each other are one conflict line.
    assert all(len(strips) == 1 for strips in column(chunks, CONFLICTS, "LineStrips3D:strips"))
    # Two horizontal and two vertical rays per own-ship in conflict.
    assert all(len(strips) == 8 for strips in column(chunks, CONES, "LineStrips3D:strips"))
    assert event_texts(chunks) == ["something happened"]
    assert column(chunks, EVENTS, "TextLog:level") == [[WARN]]


def test_cone_rays_start_at_the_aircraft_and_point_along_the_bounds() -> None:
    snap = Snapshot.of(head_on(0.0))
    cones = active_cone_bounds(snap, [1, 2], params=PARAMS)
    rays, colors = cone_rays(snap, cones, length_m=400.0)
    assert rays.shape == (8, 2, 3)
    assert colors.shape == (8, 4)
    for k, vid in enumerate([1, 1, 2, 2]):
        start, end = rays[k]
        assert np.allclose(start, snap.aircraft.pos_enu_m[vid - 1])
        d = end - start
        assert np.linalg.norm(d) == pytest.approx(400.0, rel=1e-5)
        bound = [cones.course_dn_rad, cones.course_up_rad][k % 2][vid - 1]
        assert math.atan2(d[1], d[0]) == pytest.approx(math.remainder(bound, 2 * math.pi), abs=1e-5)
        assert d[2] == 0.0
    # Vertical rays lie in the vertical plane of the course (here along +-x).
    assert np.allclose(rays[4:, 1, 1] - rays[4:, 0, 1], 0.0, atol=1e-3)
    assert cone_rays(snap, None, length_m=400.0)[0].shape == (0, 2, 3)


def test_an_entity_that_empties_is_logged_empty_once(tmp_path: Path) -> None:
    path = tmp_path / "clear.rrd"
    view = OperatorView.open(web_port=None, save_path=path)
    snap = Snapshot.of(head_on(0.0))
    for k in range(20):
        view.log_frame(T0_NS + k * DT_NS, snapshot=snap, conflicts=[(1, 2, 0)] if k < 10 else [])
    view.close()
    chunks = read_chunks(path)
    strips = column(chunks, CONFLICTS, "LineStrips3D:strips")
    assert [len(s) for s in strips] == [1] * 10 + [0]
    assert rows_per_entity(chunks)[f"/{TRACKS}"] == 0


def test_decimate_logs_every_kth_frame_and_events_always(tmp_path: Path) -> None:
    path = tmp_path / "decimated.rrd"
    view = OperatorView.open(web_port=None, save_path=path, options=ViewOptions(decimate=3))
    snap = Snapshot.of(head_on(0.0))
    logged = []
    for k in range(10):
        logged.append(view.log_frame(T0_NS + k * DT_NS, snapshot=snap))
        view.event(T0_NS + k * DT_NS, f"event {k}")
    assert logged == [True, False, False, True, False, False, True, False, False, True]
    assert view.frames_logged == 4
    view.close()
    rows = rows_per_entity(read_chunks(path))
    assert rows[f"/{AIRCRAFT}"] == 4
    assert rows[f"/{EVENTS}"] == 10


def test_command_scope_all_plots_every_vehicle_active_only_those_avoiding(tmp_path: Path) -> None:
    counts = {}
    for scope in ("all", "active"):
        path = tmp_path / f"{scope}.rrd"
        view = OperatorView.open(
            web_port=None, save_path=path, options=ViewOptions(command_scope=scope, command_batch=3)
        )
        log_session(view, 12, extra=3)
        # Never more than one batch per vehicle is held back.
        assert view.command_samples_held <= 3 * 5
        view.close()
        counts[scope] = rows_per_entity(read_chunks(path))
    assert counts["all"]["/commands/10/course_rate_radps"] == 12
    assert counts["active"]["/commands/10/course_rate_radps"] == 0
    assert counts["active"]["/commands/1/course_rate_radps"] == 12


def test_trails_stay_bounded_over_a_long_session_with_aircraft_coming_and_going(
    tmp_path: Path,
) -> None:
    path = tmp_path / "long.rrd"
    options = ViewOptions(trail_s=2.0, trail_sample_s=0.5, command_batch=2)
    view = OperatorView.open(web_port=None, save_path=path, options=options)
    k_points = options.trail_points
    assert k_points == 4
    live = 5
    for k in range(400):  # 40 s; a new aircraft every second, each lives 5 s
        t_s = k * 0.1
        first = int(t_s) + 1
        ids = list(range(first, first + live))
        pos = np.array([[10.0 * t_s, 50.0 * vid, 100.0] for vid in ids])
        snap = Snapshot.of(Traffic.create(ids, pos, 10.0, 0.0))
        view.log_frame(
            T0_NS + k * DT_NS, snapshot=snap, commands=dict.fromkeys(ids, (0.0, 0.0, 10.0))
        )
        assert view.trail_points_held <= k_points * view.trail_count
        # Aircraft unseen for trail_s are forgotten: at most those alive in the last 2 s.
        assert view.trail_count <= live + 3
        assert view.command_samples_held <= 2 * (live + 1)
    view.close()
    trails = column(read_chunks(path), TRAILS, "LineStrips3D:strips")
    assert len(trails) == 79  # every 0.5 s but the first sample
    assert all(len(strips) <= live for strips in trails)
    assert all(len(strip) == k_points for strips in trails for strip in strips)


def test_open_needs_a_sink_and_options_are_validated() -> None:
    with pytest.raises(ValueError, match="web port, a save path"):
        OperatorView.open(web_port=None, save_path=None)
    for bad, message in (
        ({"decimate": 0}, "decimate"),
        ({"trail_s": -1.0}, "trail_s"),
        ({"command_scope": "some"}, "command_scope"),
    ):
        with pytest.raises(ValueError, match=message):
            ViewOptions(**bad)


# ------------------------------------------------------------------------------- web serving
def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net/tcp writes them) listening on ``port``."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(FileNotFoundError), open(table) as f:
            next(f)
            for line in f:
                fields = line.split()
                address, hex_port = fields[1].split(":")
                if fields[3] == "0A" and int(hex_port, 16) == port:
                    out.add(address)
    return out


def accepts(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.integration
def test_web_viewer_is_served_on_loopback_only_and_released_on_close(tmp_path: Path) -> None:
    web_port, grpc_port = free_tcp_port(), free_tcp_port()
    view = OperatorView.open(
        web_port=web_port, save_path=tmp_path / "both.rrd", grpc_port=grpc_port
    )
    try:
        assert view.url is not None
        assert view.url.startswith(
            f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"
        )
        assert view.grpc_url == f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=5) as reply:
            assert reply.status == 200
            assert b"<html" in reply.read().lower()
        assert accepts(grpc_port)
        if os.path.exists("/proc/net/tcp"):
            assert listening_addresses(web_port) == {"0100007F"}
            assert listening_addresses(grpc_port) == {"0100007F"}
        log_session(view, 3)
    finally:
        view.close()
    assert not accepts(web_port)
    assert not accepts(grpc_port)
    assert rows_per_entity(read_chunks(tmp_path / "both.rrd"))[f"/{AIRCRAFT}"] == 3


# ------------------------------------------------------------------------------ event tracker
def test_event_tracker_reports_a_scripted_encounter_once_each() -> None:
    tracker = EventTracker(conflict_end_hold_s=1.0, rejection_interval_s=10.0)
    s = 1_000_000_000

    def texts(events: list[Any]) -> list[tuple[str, str]]:
        return [(e.level, e.text) for e in events]

    agents = {Member("agent", 1), Member("agent", 2)}
    ev = tracker.update(
        T0_NS,
        presence=agents,
        modes={1: "AUTO", 2: "AUTO"},
        in_avoidance={1: False, 2: False},
        following_gcs={1: False, 2: False},
        conflicts=[],
    )
    assert texts(ev) == [
        (INFO, "agent 1 present"),
        (INFO, "agent 2 present"),
        (INFO, "vehicle 1 joined (mode AUTO)"),
        (INFO, "vehicle 2 joined (mode AUTO)"),
    ]
    assert all(e.stamp_ns == T0_NS for e in ev)
    # Both list each other: one conflict.
    ev = tracker.update(T0_NS + 1 * s, conflicts=[(1, 2, 0), (2, 1, 0)])
    assert texts(ev) == [(WARN, "conflict: vehicle 1 and vehicle 2")]
    ev = tracker.update(
        T0_NS + 2 * s,
        conflicts=[(2, 1, 0)],
        in_avoidance={1: True, 2: False},
        modes={1: "GUIDED", 2: "AUTO"},
    )
    assert texts(ev) == [
        (INFO, "vehicle 1 mode AUTO -> GUIDED"),
        (INFO, "vehicle 1 entered avoidance"),
    ]
    # The ground station appears and vehicle 1 follows it.
    ev = tracker.update(
        T0_NS + 3 * s,
        presence=agents | {Member("gcs", GCS_ID)},
        following_gcs={1: True, 2: False},
        conflicts=[(1, 2, 0), (1, "T100/3", 1)],
    )
    assert texts(ev) == [
        (INFO, f"gcs {GCS_ID} present"),
        (INFO, "vehicle 1 now flies the ground station's commands"),
        (WARN, "conflict: vehicle 1 and track T100/3"),
    ]
    # Unlisted for less than the hold, then listed again: still the same conflicts.
    assert tracker.update(T0_NS + 3 * s + s // 2, conflicts=[]) == []
    assert tracker.update(T0_NS + 4 * s, conflicts=[(1, 2, 0), (1, "T100/3", 1)]) == []
    # Inputs not observed (None) report nothing and keep their state.
    assert tracker.update(T0_NS + 4 * s + 1) == []
    # The ground station goes: failover, and the conflicts end one hold after last listed.
    ev = tracker.update(
        T0_NS + 5 * s,
        presence=agents,
        following_gcs={1: False, 2: False},
        in_avoidance={1: False, 2: False},
        modes={1: "AUTO"},
        conflicts=[],
    )
    assert texts(ev) == [
        (WARN, f"gcs {GCS_ID} gone (liveliness lost)"),
        (INFO, "vehicle 1 mode GUIDED -> AUTO"),
        (INFO, "vehicle 1 left avoidance"),
        (WARN, "vehicle 1 fell back to its own avoidance (ground station not used)"),
        (WARN, "vehicle 2 lost (no fresh state)"),
        (INFO, "conflict over: vehicle 1 and vehicle 2 (lasted 3.0 s)"),
        (INFO, "conflict over: vehicle 1 and track T100/3 (lasted 1.0 s)"),
    ]
    assert tracker.active_conflicts == frozenset()
    # A vehicle seen again after it was lost is a first sight: joined, no transitions.
    ev = tracker.update(T0_NS + 6 * s, modes={1: "AUTO", 2: "RTL"}, in_avoidance={2: True})
    assert texts(ev) == [(INFO, "vehicle 2 joined (mode RTL)")]


def test_event_tracker_summarises_rejections_rate_limited() -> None:
    inbox = Inbox(fleet=FLEET)
    tracker = EventTracker(rejection_interval_s=10.0)
    s = 1_000_000_000
    key = state_key(FLEET, 7)
    for _ in range(3):
        inbox.put(key, b"\xc1 not msgpack", recv_ns=T0_NS)
        inbox.poll(now_ns=T0_NS)
    (first,) = tracker.update(T0_NS, inbox_stats=inbox.stats())
    assert first.level == WARN
    assert "rejected 3 (malformed=3)" in first.text
    # More rejections within the interval: no new summary.
    inbox.put(key, b"\xc1", recv_ns=T0_NS + s)
    inbox.poll(now_ns=T0_NS + s)
    assert tracker.update(T0_NS + 2 * s, inbox_stats=inbox.stats()) == []
    # After the interval: one summary of what came since the last one.
    (summary,) = tracker.update(T0_NS + 12 * s, inbox_stats=inbox.stats())
    assert summary.level == WARN
    assert "rejected 1 (malformed=1)" in summary.text
    assert key in summary.text
    assert tracker.update(T0_NS + 30 * s, inbox_stats=inbox.stats()) == []


# ------------------------------------------------------------------------------- the watcher
def geodetic(pos_enu_m: list[float]) -> tuple[float, float, float]:
    lat, lon, alt = ORIGIN.to_geodetic(np.array([pos_enu_m]))
    return float(lat[0]), float(lon[0]), float(alt[0])


def vehicle_state(
    enc: Encoder,
    vid: int,
    pos: list[float],
    vel_ned: tuple[float, float, float],
    now_ns: int,
    **kw: Any,
) -> bytes:
    lat, lon, alt = geodetic(pos)
    return enc.encode(
        VehicleState(
            stamp_ns=now_ns,
            vehicle_id=vid,
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            vel_ned_mps=vel_ned,
            **kw,
        )
    )


def intent(enc: Encoder, vid: int, other: int, now_ns: int, *, following_gcs: bool) -> bytes:
    return enc.encode(
        Intent(
            stamp_ns=now_ns,
            vehicle_id=vid,
            in_conflict=True,
            conflict_vehicle_ids=(other,),
            conflict_track_ids=(),
            sense=0,
            bound_h=0,
            bound_v=0,
            violation=0,
            evasion_h=0,
            evasion_v=0,
            following_gcs=following_gcs,
        )
    )


def command(enc: Encoder, vid: int, now_ns: int) -> bytes:
    return enc.encode(
        Command(
            stamp_ns=now_ns,
            vehicle_id=vid,
            valid_until_ns=now_ns + 500_000_000,
            in_conflict=True,
            course_rate_radps=0.2,
            fpa_rate_radps=0.05,
            accel_mps2=0.0,
            heading_rate_cmd_radps=-0.2,
            pitch_cmd_rad=0.01,
            speed_cmd_mps=20.0,
            vel_setpoint_ned_mps=(0.0, 20.0, 0.0),
            sense=1,
            bound_h=1,
            bound_v=1,
            violation=0,
            evasion_h=1,
            evasion_v=1,
        )
    )


def test_watcher_on_the_in_memory_bus_draws_conflicts_cones_commands_and_events(
    tmp_path: Path,
) -> None:
    clock = {"now": T0_NS}
    net = InMemoryNetwork(clock_ns=lambda: clock["now"])
    path = tmp_path / "watch.rrd"
    view = OperatorView.open(web_port=None, save_path=path, options=ViewOptions(command_batch=2))
    watcher = Watcher(net.bus(fleet=FLEET), view, origin=ORIGIN, params=PARAMS)
    agents = {vid: net.bus(fleet=FLEET) for vid in (1, 2)}
    for vid, bus in agents.items():
        bus.declare_presence(role="agent", entity_id=vid)
    gcs = net.bus(fleet=FLEET)
    gcs.declare_presence(role="gcs", entity_id=GCS_ID)
    enc = {vid: Encoder(sender_id=vid) for vid in (1, 2)}
    enc_gcs, enc_sensor = Encoder(sender_id=GCS_ID), Encoder(sender_id=100)
    summaries = []
    for k in range(10):
        now = T0_NS + k * DT_NS
        clock["now"] = now
        x = -150.0 + 2.0 * k
        agents[1].publish(
            vehicle_state(
                enc[1], 1, [x, 0.0, 100.0], (0.0, 20.0, 0.0), now, mode="GUIDED", in_avoidance=True
            ),
            category=Category.STATE,
            entity_id=1,
        )
        agents[2].publish(
            vehicle_state(enc[2], 2, [-x, 0.0, 100.0], (0.0, -20.0, 0.0), now, mode="AUTO"),
            category=Category.STATE,
            entity_id=2,
        )
        agents[1].publish(
            intent(enc[1], 1, 2, now, following_gcs=True), category=Category.INTENT, entity_id=1
        )
        agents[2].publish(
            intent(enc[2], 2, 1, now, following_gcs=False), category=Category.INTENT, entity_id=2
        )
        gcs.publish(command(enc_gcs, 1, now), category=Category.CMD, entity_id=1)
        lat, lon, alt = geodetic([300.0, -300.0, 120.0])
        report = TrackReport(
            stamp_ns=now,
            sensor_id=100,
            tracks=(
                Track(
                    track_id=3,
                    lat_deg=lat,
                    lon_deg=lon,
                    alt_msl_m=alt,
                    vel_ned_mps=(0.0, 0.0, 0.0),
                    pos_sigma_h_m=5.0,
                    pos_sigma_v_m=5.0,
                    vel_sigma_h_mps=1.0,
                    vel_sigma_v_mps=1.0,
                    t_valid_ns=now,
                    source="radar",
                ),
            ),
        )
        gcs.publish(enc_sensor.encode(report), category=Category.TRACK, entity_id=100)
        if k == 4:
            net.inject(state_key(FLEET, 5), b"garbage")
        summaries.append(watcher.step(now))
    view.close()

    assert [s.aircraft for s in summaries] == [2] * 10
    assert [s.tracks for s in summaries] == [1] * 10
    assert summaries[-1].in_conflict == (1, 2)
    chunks = read_chunks(path)
    rows = rows_per_entity(chunks)
    assert rows[f"/{AIRCRAFT}"] == 10
    assert rows[f"/{CONES}"] == 10
    assert rows["/commands/1/speed_cmd_mps"] == 10
    assert "/commands/2/speed_cmd_mps" not in rows  # vehicle 2 flies its own: no Command
    assert column(chunks, AIRCRAFT, "Points3D:labels")[0] == ["1 GUIDED", "2 AUTO"]
    assert column(chunks, TRACKS, "Points3D:labels")[0] == ["T100/3"]
    assert all(len(s) >= 1 for s in column(chunks, CONFLICTS, "LineStrips3D:strips"))
    events = event_texts(chunks)
    assert "conflict: vehicle 1 and vehicle 2" in events
    assert "vehicle 1 joined (mode GUIDED)" in events
    assert f"gcs {GCS_ID} present" in events
    assert any("rejected 1 (malformed=1)" in e for e in events)
    assert len([e for e in events if e.startswith("conflict: vehicle 1 and vehicle 2")]) == 1


# ---------------------------------------------------------------------------- swarm-ca view
def test_view_is_a_registered_command_and_checks_its_options(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert "view" in COMMANDS
    assert main(["--fleet", FLEET, "--connect", "tcp/127.0.0.1:1"]) == 2
    assert "--web-port" in capsys.readouterr().err
    assert main(["--fleet", FLEET, "--save", "x.rrd"]) == 2
    assert "--connect" in capsys.readouterr().err
    assert (
        main(["--fleet", FLEET, "--save", "x.rrd", "--connect", "tcp/127.0.0.1:1", "--origin", "x"])
        == 2
    )


@pytest.fixture
def router_endpoint() -> Iterator[str]:
    """A Zenoh router session on tcp/127.0.0.1:<free port>, closed after the test."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    config = BusConfig(mode="router", listen=(endpoint,), overrides=(("scouting/delay", "0"),))
    session = zenoh.open(to_zenoh_config(config))
    try:
        yield endpoint
    finally:
        session.close()


async def publish_states(endpoint: str, *, until: asyncio.Event) -> None:
    bus = await ZenohBus.open(fleet=FLEET, config=BusConfig(mode="client", connect=(endpoint,)))
    try:
        bus.declare_presence(role="agent", entity_id=1)
        enc = {vid: Encoder(sender_id=vid) for vid in (1, 2)}
        k = 0
        while not until.is_set():
            now = time.time_ns()
            x = -150.0 + 2.0 * (k % 100)
            bus.publish(
                vehicle_state(enc[1], 1, [x, 0.0, 100.0], (0.0, 20.0, 0.0), now),
                category=Category.STATE,
                entity_id=1,
            )
            bus.publish(
                vehicle_state(enc[2], 2, [-x, 0.0, 100.0], (0.0, -20.0, 0.0), now),
                category=Category.STATE,
                entity_id=2,
            )
            k += 1
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(until.wait(), timeout=0.1)
    finally:
        await bus.close()


@pytest.mark.integration
def test_swarm_ca_view_watches_a_real_bus_serves_and_saves_and_stops_on_sigint(
    tmp_path: Path, router_endpoint: str
) -> None:
    path = tmp_path / "cli.rrd"
    web_port = free_tcp_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "swarm_ca",
            "view",
            "--fleet",
            FLEET,
            "--connect",
            router_endpoint,
            "--origin",
            f"{ORIGIN.lat_deg},{ORIGIN.lon_deg},{ORIGIN.alt_msl_m}",
            "--rate-hz",
            "10",
            "--web-port",
            str(web_port),
            "--save",
            str(path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout is not None
        head: list[str] = []
        while not (head and head[-1].startswith("swarm-ca view: web viewer at")):
            line = proc.stdout.readline()
            assert line, "".join(head)
            head.append(line)
        assert head[-1].startswith(
            f"swarm-ca view: web viewer at http://127.0.0.1:{web_port}/?url="
        ), head
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=5) as reply:
            assert reply.status == 200

        async def publish_for(seconds: float) -> None:
            until = asyncio.Event()
            task = asyncio.create_task(publish_states(router_endpoint, until=until))
            await asyncio.sleep(seconds)
            until.set()
            await task

        asyncio.run(publish_for(2.5))
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=15)
        out = "".join(head) + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out
    assert "vehicle 1 joined" in out
    assert not accepts(web_port)
    chunks = read_chunks(path)
    points = [p for p in column(chunks, AIRCRAFT, "Points3D:positions") if len(p) == 2]
    assert len(points) >= 5
    assert "/events" in rows_per_entity(chunks)
