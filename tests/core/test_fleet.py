"""The production entry points: fleet_step and decide_own agree, degenerate and bad input.

Frames as in the core: x east, y north, z up; courses counter-clockwise from east; SI units.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from typing import TypedDict

import numpy as np
import pytest

import swarm_ca.core.fleet as fleet_module
from sim.scenarios import thesis_scenario
from swarm_ca.core import (
    AircraftMemory,
    AvoidanceFlags,
    AvoidanceParams,
    CommandLimits,
    Decision,
    FleetDecision,
    FleetMemory,
    Snapshot,
    Traffic,
    decide_own,
    evaluate,
    fleet_step,
)

DEFAULT = AvoidanceParams()
DT_S = 0.1


# ----------------------------------------------------------------------------------- helpers
def random_snapshot(
    rng: np.random.Generator, n_aircraft: int, n_tracks: int, *, meet_in_s: float | None = None
) -> Snapshot:
    """Aircraft and tracks within a few hundred metres, most aimed near a common point.

    With ``meet_in_s`` every vehicle starts on a course that reaches the common point after that
    time (plus noise): an encounter.
    """
    aim = rng.uniform(-60.0, 60.0, 2)

    def traffic(n: int, id_pool: np.ndarray) -> Traffic:
        ids = rng.choice(id_pool, size=n, replace=False)
        speed = rng.uniform(8.0, 22.0, n)
        if meet_in_s is None:
            pos = np.column_stack((rng.uniform(-350.0, 350.0, (n, 2)), rng.uniform(-12.0, 12.0, n)))
            course = np.arctan2(aim[1] - pos[:, 1], aim[0] - pos[:, 0]) + rng.normal(0.0, 0.15, n)
            wild = rng.random(n) < 0.25
            course[wild] = rng.uniform(-math.pi, math.pi, int(wild.sum()))
        else:
            course = rng.uniform(-math.pi, math.pi, n)
            run = (speed * meet_in_s)[:, None] * np.column_stack((np.cos(course), np.sin(course)))
            pos = np.column_stack(
                (aim - run + rng.normal(0.0, 10.0, (n, 2)), rng.uniform(-5.0, 5.0, n))
            )
        return Traffic.create(
            ids,
            pos,
            speed,
            course,
            rng.uniform(-0.06, 0.06, n) if meet_in_s is None else 0.0,
            rng.normal(0.0, 0.2, n) if meet_in_s is None else 0.0,
            rng.normal(0.0, 0.03, n) * (rng.random(n) < 0.5) if meet_in_s is None else 0.0,
            rng.normal(0.0, 0.02, n) * (rng.random(n) < 0.5) if meet_in_s is None else 0.0,
        )

    # Ids are arbitrary uint32 values, in no particular order.
    pool = np.concatenate((np.arange(1, 40), [2**31, 2**32 - 1, 123456789]))
    return Snapshot(traffic(n_aircraft, pool), traffic(n_tracks, pool))


def random_memory(rng: np.random.Generator, ids: np.ndarray) -> FleetMemory:
    """Arbitrary flags (latched senses included) and Kestrel integrators for ``ids``."""
    n = ids.shape[0]
    flags = np.column_stack(
        (
            rng.random(n) < 0.1,
            rng.integers(0, 2, n),
            rng.integers(0, 2, n),
            rng.integers(0, 3, n),
            rng.integers(0, 3, n),
            rng.integers(-1, 2, n),
        )
    ).astype(np.int64)
    kestrel = np.column_stack(
        (rng.normal(0.0, 0.05, n), rng.normal(0.0, 0.05, n), rng.uniform(10.0, 20.0, n))
    )
    kestrel[rng.random(n) < 0.3] = np.nan
    order = np.argsort(ids)
    return FleetMemory(ids[order].astype(np.int64), flags[order], kestrel[order])


def propagate(snap: Snapshot, fd: FleetDecision | None, dt_s: float) -> Snapshot:
    """Explicit Euler as the ideal simulation: aircraft track their commands, tracks fly on."""

    def step(t: Traffic, rates: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> Traffic:
        cos_g = np.cos(t.fpa_rad)
        vel = np.column_stack(
            (
                t.speed_mps * cos_g * np.cos(t.course_rad),
                t.speed_mps * cos_g * np.sin(t.course_rad),
                t.speed_mps * np.sin(t.fpa_rad),
            )
        )
        course_rate, fpa_rate, accel = rates if rates is not None else (0.0, 0.0, 0.0)
        return Traffic.create(
            t.ids,
            t.pos_enu_m + dt_s * vel,
            np.maximum(t.speed_mps + dt_s * np.asarray(accel), 0.0),
            t.course_rad + dt_s * np.asarray(course_rate),
            t.fpa_rad + dt_s * np.asarray(fpa_rate),
        )

    rates = None if fd is None else (fd.course_rate_radps, fd.fpa_rate_radps, fd.accel_mps2)
    return Snapshot(step(snap.aircraft, rates), step(snap.tracks, None))


def scenario_snapshot(name: str, *, rot_deg: float, distance_m: float | None = None) -> Snapshot:
    sc = thesis_scenario(name, rot_rad=math.radians(rot_deg), distance_m=distance_m)
    ac = Traffic.create(
        [a.vehicle_id for a in sc.aircraft],
        [a.pos_enu_m for a in sc.aircraft],
        [a.speed_mps for a in sc.aircraft],
        [a.course_rad for a in sc.aircraft],
    )
    return Snapshot.of(ac)


def assert_same_decision(own: Decision, fleet: Decision) -> None:
    assert own.vehicle_id == fleet.vehicle_id
    assert own.in_conflict == fleet.in_conflict
    assert own.violation == fleet.violation
    assert own.flags == fleet.flags
    assert own.conflict_vehicle_ids == fleet.conflict_vehicle_ids
    assert own.conflict_track_ids == fleet.conflict_track_ids
    for name in (
        "course_rate_radps",
        "fpa_rate_radps",
        "accel_mps2",
        "heading_rate_cmd_radps",
        "pitch_cmd_rad",
        "speed_cmd_mps",
    ):
        assert abs(getattr(own, name) - getattr(fleet, name)) <= 1e-12, name
    np.testing.assert_allclose(
        own.velocity_setpoint_enu_mps, fleet.velocity_setpoint_enu_mps, rtol=0.0, atol=1e-12
    )


def check_agreement(
    memory: FleetMemory, snap: Snapshot, params: AvoidanceParams, *, give_neighbours: bool = True
) -> tuple[FleetMemory, FleetDecision]:
    """fleet_step against decide_own for every aircraft; returns the fleet's step."""
    new_memory, fd = fleet_step(memory, snap, params)
    assert fd.degenerate == 0
    ids = [int(v) for v in snap.aircraft.ids]
    for vid in ids:
        neighbours: dict[int, AvoidanceFlags | None] = (
            {j: memory.get(j).flags for j in ids if j != vid} if give_neighbours else {}
        )
        if give_neighbours:
            # An aircraft not in the snapshot, and the own-ship itself (whose memory is what
            # counts), are ignored.
            neighbours[max(ids) + 7] = AvoidanceFlags(1, 1, 1, 2, 2, -1)
            neighbours[vid] = AvoidanceFlags(1, 1, 1, 2, 2, -1)
        mem_i, own = decide_own(memory.get(vid), snap, vid, neighbours=neighbours, params=params)
        assert_same_decision(own, fd.for_vehicle(vid))
        assert mem_i == new_memory.get(vid)
    return new_memory, fd


# ------------------------------------------------------------------------ (a) agreement
@pytest.mark.parametrize("seed", range(40))
def test_decide_own_agrees_with_fleet_step_on_random_snapshots(seed: int) -> None:
    rng = np.random.default_rng(seed)
    snap = random_snapshot(rng, int(rng.integers(2, 8)), int(rng.integers(0, 4)))
    memory = random_memory(rng, snap.aircraft.ids)
    check_agreement(memory, snap, DEFAULT)


@pytest.mark.parametrize("seed", range(40))
def test_decide_own_agrees_on_a_first_tick_without_neighbour_flags(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    snap = random_snapshot(rng, int(rng.integers(2, 8)), int(rng.integers(0, 4)))
    _, fd = check_agreement(FleetMemory.empty(), snap, DEFAULT, give_neighbours=False)
    # None entries are "unknown", the same as missing ones.
    for vid in snap.aircraft.ids.tolist():
        nb: dict[int, AvoidanceFlags | None] = {int(j): None for j in snap.aircraft.ids}
        _, own = decide_own(AircraftMemory(), snap, int(vid), neighbours=nb, params=DEFAULT)
        assert_same_decision(own, fd.for_vehicle(int(vid)))


def test_random_snapshots_exercise_conflicts_and_coordination() -> None:
    # The agreement tests above are only meaningful if the scenes have conflicts, clusters of
    # several aircraft and flipped vertical commands.
    in_conflict = flipped = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        snap = random_snapshot(rng, int(rng.integers(2, 8)), int(rng.integers(0, 4)))
        memory = random_memory(rng, snap.aircraft.ids)
        flags, _ = memory.aligned(snap.aircraft.ids)
        _, fd = fleet_step(memory, snap, DEFAULT)
        ev = evaluate(snap, np.arange(len(snap.aircraft)), flags, DEFAULT)
        in_conflict += int(fd.in_conflict.sum())
        flip = fd.in_conflict & (ev.fpa_rate != 0.0) & (fd.fpa_rate_radps == -ev.fpa_rate)
        flipped += int(flip.sum())
    assert in_conflict >= 25
    assert flipped >= 5


@pytest.mark.parametrize("seed", range(8))
def test_decide_own_agrees_with_fleet_step_over_an_encounter(seed: int) -> None:
    rng = np.random.default_rng(2000 + seed)
    snap = random_snapshot(
        rng, int(rng.integers(2, 6)), int(rng.integers(0, 3)), meet_in_s=float(rng.uniform(12, 20))
    )
    memory = FleetMemory.empty()
    latched = 0
    for _ in range(100):
        memory, fd = check_agreement(memory, snap, DEFAULT)
        latched += int(np.count_nonzero(memory.flags[:, 5]))
        snap = propagate(snap, fd, 2 * DT_S)
    assert latched > 0


@pytest.mark.parametrize(
    ("name", "rot_deg", "distance_m"),
    [("headon", 0.0, 180.0), ("threeship", 33.0, 250.0), ("abeam", 200.0, 200.0)],
)
def test_decide_own_agrees_with_fleet_step_on_thesis_scenarios(
    name: str, rot_deg: float, distance_m: float
) -> None:
    snap = scenario_snapshot(name, rot_deg=rot_deg, distance_m=distance_m)
    memory = FleetMemory.empty()
    commanded = 0
    for _ in range(120):
        memory, fd = check_agreement(memory, snap, DEFAULT)
        commanded += int(fd.in_conflict.sum())
        snap = propagate(snap, fd, DT_S)
    assert commanded > 0


def _noisy(snap: Snapshot, rng: np.random.Generator) -> Snapshot:
    """The snapshot with its tracks seen by a noisy sensor: 5 m and 3 deg of error, R 40 m."""
    t = snap.tracks
    n = len(t)
    noisy = Traffic.create(
        t.ids,
        t.pos_enu_m + rng.normal(0.0, 5.0, (n, 3)),
        t.speed_mps + rng.normal(0.0, 1.0, n),
        t.course_rad + rng.normal(0.0, 0.05, n),
        t.fpa_rad,
        r_lat_m=np.full(n, 40.0),
        vo_m=np.full(n, 26.0),
    )
    return Snapshot(snap.aircraft, noisy)


def test_decide_own_agrees_with_fleet_step_through_escapes_and_holds() -> None:
    # Encounters with noisy, widened tracks exercise the safeguards (rules 8-10): escapes inside
    # a volume and latches held through gaps, which decide_own must reproduce from the flags.
    escapes = holds = 0
    for seed in range(8):
        rng = np.random.default_rng(3000 + seed)
        truth = random_snapshot(
            rng,
            int(rng.integers(2, 4)),
            int(rng.integers(1, 3)),
            meet_in_s=float(rng.uniform(8, 12)),
        )
        memory = FleetMemory.empty()
        for _ in range(100):
            memory, fd = check_agreement(memory, _noisy(truth, rng), DEFAULT)
            escapes += int((fd.violation & fd.in_conflict).sum())
            holds += int((~fd.in_conflict & (fd.flags[:, 5] != 0)).sum())
            truth = propagate(truth, fd, DT_S)
    assert escapes > 0
    assert holds > 0


def _unscreened(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make fleet_step decide every own-ship in full (no clear screen)."""
    guidance = fleet_module._guidance
    monkeypatch.setattr(fleet_module, "_guidance", lambda p: replace(guidance(p), skip_clear=False))


def _assert_same_fleet_decision(a: FleetDecision, b: FleetDecision) -> None:
    for name in (
        "in_conflict",
        "violation",
        "flags",
        "course_rate_radps",
        "fpa_rate_radps",
        "accel_mps2",
        "kestrel",
        "velocity_setpoint_enu_mps",
        "partner_owner",
        "partner_id",
        "partner_kind",
    ):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("seed", range(4))
def test_the_clear_screen_decides_as_the_full_decision(
    monkeypatch: pytest.MonkeyPatch, seed: int
) -> None:
    # The screen skips own-ships that no single intruder within DMAX threatens in both planes
    # (GuidanceOptions.screen_range_m). Bit for bit the same fleet decisions as deciding every
    # own-ship in full: random scenes with arbitrary memories, and encounters flown tick by tick
    # (latched bounds and senses, noisy widened tracks, equal speeds as in a formation).
    rng = np.random.default_rng(100 + seed)
    runs: list[tuple[FleetMemory, Snapshot]] = []
    for _ in range(30):
        snap = random_snapshot(rng, int(rng.integers(2, 25)), int(rng.integers(0, 6)))
        runs.append((random_memory(rng, snap.aircraft.ids), snap))
    screened = [fleet_step(m, s, DEFAULT) for m, s in runs]
    encounters = []
    for k in range(4):
        truth = random_snapshot(rng, 12, 3, meet_in_s=float(rng.uniform(8.0, 25.0)))
        if k % 2:
            ac = truth.aircraft
            truth = Snapshot(
                Traffic.create(ac.ids, ac.pos_enu_m, np.full(len(ac), 14.0), ac.course_rad),
                truth.tracks,
            )
        encounters.append((truth, np.random.default_rng(seed * 10 + k)))

    def fly(truth: Snapshot, noise: np.random.Generator) -> list[tuple[Snapshot, FleetDecision]]:
        memory, out = FleetMemory.empty(), []
        for _ in range(100):
            snap = _noisy(truth, noise)
            memory, fd = fleet_step(memory, snap, DEFAULT)
            out.append((snap, fd))
            truth = propagate(truth, fd, DT_S)
        return out

    flown = [fly(t, np.random.default_rng(seed * 10 + k)) for k, (t, _) in enumerate(encounters)]
    _unscreened(monkeypatch)
    conflicts = 0
    for (m, s), (_, a) in zip(runs, screened, strict=True):
        _, b = fleet_step(m, s, DEFAULT)
        _assert_same_fleet_decision(a, b)
        conflicts += int(a.in_conflict.sum())
    escapes = holds = 0
    for ticks in flown:
        # Replay each encounter's inputs unscreened from the same memory chain.
        memory = FleetMemory.empty()
        for snap, a in ticks:
            memory, b = fleet_step(memory, snap, DEFAULT)
            _assert_same_fleet_decision(a, b)
            conflicts += int(a.in_conflict.sum())
            escapes += int((a.violation & a.in_conflict).sum())
            holds += int((~a.in_conflict & (a.flags[:, 5] != 0)).sum())
    assert conflicts > 0
    assert escapes > 0  # rule 8 and rule 9 ran on screened and full decisions alike
    assert holds > 0


def test_the_gate_screen_is_a_switch_that_only_changes_the_decisions_before_the_gate() -> None:
    # Random scenes with arbitrary memories (latched evasions among them): screened, some
    # own-ships' decisions before the gate read "clear" where in full they are in conflict
    # (the gate then clears them); every output after the gate agrees.
    assert AvoidanceParams.options_off().gate_screen is False
    assert AvoidanceParams.from_mapping({"gate_screen": False}).gate_screen is False
    with pytest.raises(ValueError, match="gate_screen"):
        AvoidanceParams(gate_screen=1)  # type: ignore[arg-type]
    rng = np.random.default_rng(7)
    differs = 0
    for _ in range(40):
        snap = random_snapshot(rng, 16, 3)
        memory = random_memory(rng, snap.aircraft.ids)
        flags, _ = memory.aligned(snap.aircraft.ids)
        rows = np.arange(len(snap.aircraft))
        on = evaluate(snap, rows, flags, DEFAULT)
        off = evaluate(snap, rows, flags, replace(DEFAULT, gate_screen=False))
        for name in ("conflict", "course_rate", "fpa_rate", "accel", "flags", "listed"):
            np.testing.assert_array_equal(getattr(on, name), getattr(off, name), err_msg=name)
        differs += int((on.decisions.conflict != off.decisions.conflict).sum())
    assert differs > 0  # the screen did skip own-ships that the gate then cleared


def test_the_clear_screen_decides_as_the_full_decision_at_the_volume_boundary(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Intruders within a few ulps of R: the screen that skips clear own-ships must compute the
    # ranges, the circle and the violation exactly as the full decision does.
    rng = np.random.default_rng(1)
    params = replace(DEFAULT, r_lat_m=20.0)
    scenes = []
    for _ in range(400):
        ang = rng.uniform(0.0, 2.0 * math.pi)
        rr = 20.0 * (1.0 + int(rng.integers(-3, 4)) * 2.2e-16)
        pos = np.array([[0.0, 0.0, 0.0], [rr * math.cos(ang), rr * math.sin(ang), 0.0]])
        pos[1, 2] = rng.uniform(-5.0, 5.0)
        courses = rng.uniform(-3.0, 3.0, 2)
        scenes.append(Snapshot.of(Traffic.create([1, 2], pos, [14.0, 12.0], courses)))
    screened = [fleet_step(FleetMemory.empty(), s, params)[1] for s in scenes]
    _unscreened(monkeypatch)
    violations = 0
    for snap, a in zip(scenes, screened, strict=True):
        _, b = fleet_step(FleetMemory.empty(), snap, params)
        violations += int(a.violation.any())
        for name in ("violation", "flags", "course_rate_radps", "fpa_rate_radps", "accel_mps2"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert 0 < violations < len(scenes)  # both sides of the boundary were tried


# -------------------------------------------------------------------------- (b) degenerate
def _step(snap: Snapshot, memory: FleetMemory | None = None) -> FleetDecision:
    _, fd = fleet_step(FleetMemory.empty() if memory is None else memory, snap, DEFAULT)
    assert fd.degenerate == 0
    for arr in (fd.course_rate_radps, fd.fpa_rate_radps, fd.accel_mps2):
        assert np.all(np.isfinite(arr))
    assert np.all(np.isfinite(fd.kestrel))
    assert np.all(np.isfinite(fd.velocity_setpoint_enu_mps))
    return fd


def _commands(fd: FleetDecision, vid: int) -> tuple[object, ...]:
    d = fd.for_vehicle(vid)
    return (
        d.in_conflict,
        d.flags,
        d.course_rate_radps,
        d.fpa_rate_radps,
        d.accel_mps2,
        d.conflict_vehicle_ids,
        d.conflict_track_ids,
    )


@pytest.mark.parametrize("speed_mps", [0.0, 0.2, 0.999])
def test_hovering_own_ship_is_evaluated_at_the_minimum_speed(speed_mps: float) -> None:
    # An intruder flies at a hovering multirotor; the multirotor is evaluated as if it flew at
    # min_speed_mps along its course (its Kestrel speed command still starts from its speed).
    def scene(own_speed: float) -> Snapshot:
        return Snapshot.of(
            Traffic.create(
                [1, 2], [[0.0, 0.0, 0.0], [200.0, 5.0, 2.0]], [own_speed, 14.0], [0.3, math.pi]
            )
        )

    fd = _step(scene(speed_mps))
    at_min = _step(scene(DEFAULT.min_speed_mps))
    assert fd.for_vehicle(1).in_conflict
    assert _commands(fd, 1) == _commands(at_min, 1)
    d = fd.for_vehicle(1)
    # The integrated speed command never goes negative (a hovering aircraft told to brake).
    want = max(speed_mps + d.accel_mps2 * DEFAULT.dt_s, 0.0)
    assert d.speed_cmd_mps == pytest.approx(want, abs=1e-12)


def test_hovering_aircraft_is_a_static_obstacle_for_the_others() -> None:
    hover = Traffic.create(
        [1, 2], [[0.0, 0.0, 0.0], [200.0, 5.0, 2.0]], [0.0, 14.0], [0.3, math.pi]
    )
    as_track = Snapshot(
        Traffic.create([2], [[200.0, 5.0, 2.0]], [14.0], [math.pi]),
        Traffic.create([1], [[0.0, 0.0, 0.0]], [0.0], [0.3]),
    )
    fd, fd_track = _step(Snapshot.of(hover)), _step(as_track)
    a, b = fd.for_vehicle(2), fd_track.for_vehicle(2)
    assert a.in_conflict
    assert b.in_conflict
    assert (a.course_rate_radps, a.fpa_rate_radps, a.accel_mps2) == (
        b.course_rate_radps,
        b.fpa_rate_radps,
        b.accel_mps2,
    )


@pytest.mark.parametrize("speed_mps", [0.0, 0.01, 0.049])
def test_stationary_intruder_is_a_static_obstacle(speed_mps: float) -> None:
    # A balloon dead ahead: a conflict with finite commands; its reported rates are ignored.
    def scene(speed: float, course_rate: float, accel: float) -> Snapshot:
        return Snapshot(
            Traffic.create([1], [[0.0, 0.0, 0.0]], [14.0], [0.0]),
            Traffic.create([9], [[200.0, 3.0, 1.0]], [speed], [1.0], 0.0, accel, course_rate),
        )

    fd = _step(scene(speed_mps, 0.3, 0.5))
    d = fd.for_vehicle(1)
    assert d.in_conflict
    assert d.conflict_track_ids == (9,)
    assert _commands(fd, 1) == _commands(_step(scene(0.0, 0.0, 0.0)), 1)


def test_two_hovering_aircraft_near_each_other() -> None:
    fd = _step(
        Snapshot.of(Traffic.create([4, 5], [[0.0, 0.0, 0.0], [40.0, 0.0, 0.0]], 0.0, [0.0, 0.0]))
    )
    assert fd.ids.tolist() == [4, 5]


def _coincident(dz_m: float) -> Snapshot:
    return Snapshot(
        Traffic.create([1, 2], [[5.0, 5.0, 5.0], [5.0, 5.0, 5.0 + dz_m]], [14.0, 12.0], [0.0, 1.0]),
        Traffic.create([3], [[5.0, 5.0, 5.0]], [10.0], [2.0]),
    )


@pytest.mark.parametrize("dz_m", [0.0, 3.0])
def test_coincident_positions_are_a_loss_of_separation_without_command_in_the_thesis(
    dz_m: float,
) -> None:
    snap = _coincident(dz_m)
    _, fd = fleet_step(FleetMemory.empty(), snap, replace(DEFAULT, escape_rule=False))
    assert fd.degenerate == 0
    assert fd.violation.tolist() == [True, True]
    assert fd.in_conflict.tolist() == [False, False]
    assert np.all(fd.course_rate_radps == 0.0)
    assert np.all(fd.fpa_rate_radps == 0.0)
    assert np.all(fd.accel_mps2 == 0.0)
    # The Kestrel commands hold the current state.
    np.testing.assert_array_equal(fd.kestrel[:, 1], snap.aircraft.fpa_rad)
    np.testing.assert_array_equal(fd.kestrel[:, 2], snap.aircraft.speed_mps)


@pytest.mark.parametrize("dz_m", [0.0, 3.0])
def test_coincident_positions_escape_vertically_in_opposite_senses(dz_m: float) -> None:
    # Rule 8: straight above or below, no horizontal direction opens the range, so only the
    # vertical escape acts; the pair is one cluster and leaves in opposite senses, speed held.
    fd = _step(_coincident(dz_m))
    assert fd.violation.tolist() == [True, True]
    assert fd.in_conflict.tolist() == [True, True]
    one, two = fd.for_vehicle(1), fd.for_vehicle(2)
    assert one.conflict_vehicle_ids == (2,)
    assert one.conflict_track_ids == (3,)
    assert np.all(fd.accel_mps2 == 0.0)
    assert one.course_rate_radps == 0.0
    assert one.flags.sense == -two.flags.sense != 0
    assert _sign(one.fpa_rate_radps) == one.flags.sense
    assert _sign(two.fpa_rate_radps) == two.flags.sense


def test_a_pair_inside_each_others_volume_escapes_apart() -> None:
    # Rule 8: 12 m apart horizontally, aircraft 2 4 m above, crossing: each turns toward the
    # bearing away from the other and leaves vertically away from it, speed held.
    snap = Snapshot.of(
        Traffic.create([1, 2], [[0.0, 0.0, 0.0], [12.0, 0.0, 4.0]], 14.0, [math.pi / 2, 0.0])
    )
    fd = _step(snap)
    one, two = fd.for_vehicle(1), fd.for_vehicle(2)
    assert one.in_conflict
    assert two.in_conflict
    assert one.violation
    # Aircraft 1 flies north with aircraft 2 to its right (east): it turns left; aircraft 2 flies
    # east with aircraft 1 behind it: it turns on toward the east, a small correction at most.
    assert one.course_rate_radps > 0.0
    assert abs(two.course_rate_radps) < abs(one.course_rate_radps)
    assert (one.flags.sense, two.flags.sense) == (-1, 1)
    assert one.fpa_rate_radps < 0.0 < two.fpa_rate_radps
    assert one.accel_mps2 == two.accel_mps2 == 0.0
    assert one.conflict_vehicle_ids == (2,)


def _sign(x: float) -> int:
    return (x > 0.0) - (x < 0.0)


@pytest.mark.parametrize(
    "fpa_rad", [math.pi / 2, math.pi / 2 - 1e-9, 1.5, -math.pi / 2, -(math.pi / 2 - 1e-9), -1.5]
)
def test_near_vertical_flight_path_is_evaluated_within_the_bound(fpa_rad: float) -> None:
    # Own-ship climbing (or diving) almost vertically at an intruder on the same steep line.
    sgn = math.copysign(1.0, fpa_rad)

    def scene(own_fpa: float) -> Snapshot:
        return Snapshot.of(
            Traffic.create(
                [1, 2],
                [[0.0, 0.0, 0.0], [60.0, 3.0, sgn * 150.0]],
                14.0,
                [0.0, math.pi],
                [own_fpa, -sgn * 1.2],
            )
        )

    fd = _step(scene(fpa_rad))
    clipped = _step(scene(sgn * DEFAULT.max_abs_fpa_rad))
    assert fd.in_conflict.tolist() == [True, True]
    assert _commands(fd, 1) == _commands(clipped, 1)
    assert _commands(fd, 2) == _commands(clipped, 2)


@pytest.mark.parametrize("fpa_rad", [math.pi / 2, -math.pi / 2, 1.5707963])
def test_near_vertical_intruder_gives_finite_output(fpa_rad: float) -> None:
    snap = Snapshot(
        Traffic.create([1], [[0.0, 0.0, 0.0]], [14.0], [0.0]),
        Traffic.create(
            [2], [[100.0, 0.0, -50.0 * math.copysign(1.0, fpa_rad)]], [10.0], [math.pi], [fpa_rad]
        ),
    )
    _step(snap)


# ----------------------------------------------------------------------- (c) bad input
class _TrafficArgs(TypedDict):
    ids: list[int]
    pos_enu_m: list[list[float]]
    speed_mps: list[float]
    course_rad: list[float]


GOOD: _TrafficArgs = {
    "ids": [1, 2],
    "pos_enu_m": [[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]],
    "speed_mps": [14.0, 14.0],
    "course_rad": [0.0, math.pi],
}


def _bad_traffic() -> Iterator[tuple[str, dict[str, object]]]:
    yield "pos 2 columns", {"pos_enu_m": [[0.0, 0.0], [1.0, 1.0]]}
    yield "pos 3 rows", {"pos_enu_m": [[0.0, 0.0, 0.0]] * 3}
    yield "pos flat", {"pos_enu_m": [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]}
    yield "speed length", {"speed_mps": [14.0, 14.0, 14.0]}
    yield "course length", {"course_rad": [0.0]}
    yield "ids 2-D", {"ids": [[1, 2]]}
    yield "ids float", {"ids": [1.0, 2.0]}
    yield "pos NaN", {"pos_enu_m": [[0.0, math.nan, 0.0], [100.0, 0.0, 0.0]]}
    yield "pos inf", {"pos_enu_m": [[0.0, 0.0, math.inf], [100.0, 0.0, 0.0]]}
    yield "speed NaN", {"speed_mps": [math.nan, 14.0]}
    yield "course NaN", {"course_rad": [0.0, math.nan]}
    yield "fpa inf", {"fpa_rad": [0.0, -math.inf]}
    yield "rate NaN", {"course_rate_radps": [math.nan, 0.0]}
    yield "negative speed", {"speed_mps": [-0.1, 14.0]}
    yield "duplicate ids", {"ids": [3, 3]}
    yield "id 0", {"ids": [0, 1]}
    yield "id 2**32", {"ids": [1, 2**32]}
    yield "id negative", {"ids": [-5, 1]}
    yield "r_lat zero", {"r_lat_m": [30.0, 0.0]}
    yield "vo negative", {"vo_m": [-1.0, 10.0]}
    yield "vo NaN", {"vo_m": [math.nan, 10.0]}


@pytest.mark.parametrize(
    ("what", "change"), list(_bad_traffic()), ids=[w for w, _ in _bad_traffic()]
)
def test_traffic_create_rejects_bad_input(what: str, change: dict[str, object]) -> None:
    kw = {**GOOD, **change}
    with pytest.raises(ValueError):  # noqa: PT011 - the message names the field; any is fine
        Traffic.create(**kw)  # type: ignore[arg-type]


def test_traffic_create_accepts_the_extreme_ids_and_sorts() -> None:
    t = Traffic.create([2**32 - 1, 1], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], [0.0, 5.0], [1.0, 2.0])
    assert t.ids.tolist() == [1, 2**32 - 1]
    assert t.pos_enu_m.tolist() == [[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]
    assert t.speed_mps.tolist() == [5.0, 0.0]
    assert len(Traffic.empty()) == 0


@pytest.mark.parametrize(
    "kw",
    [
        {"dmax_m": -400.0},
        {"dmax_m": 0.0},
        {"dmax_m": math.nan},
        {"dmax_m": math.inf},
        {"r_lat_m": -30.0},
        {"vo_m": -10.0},
        {"vo_m": 0.0},
        {"nav_gain": -2.0},
        {"dt_s": 0.0},
        {"tie_rel_tol": -1e-9},
        {"hand_rel_tol": -0.1},
        {"hand_rel_tol": 1.0},
        {"hand_rel_tol": math.nan},
        {"hand_rel_tol": True},
        {"min_speed_mps": -1.0},
        {"stationary_speed_mps": -0.05},
        {"max_abs_fpa_rad": -1.2},
        {"max_abs_fpa_rad": math.pi / 2},
        {"setpoint_lead_s": -1.0},
        {"prune_radius_m": -600.0},
        {"prune_radius_m": 399.0},
        {"r_lat_m": 400.0},
        {"dmax_m": "400"},
    ],
    ids=str,
)
def test_avoidance_params_reject_bad_values(kw: dict[str, object]) -> None:
    with pytest.raises(ValueError):  # noqa: PT011
        AvoidanceParams(**kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kw",
    [{"turn_rate_max_radps": -0.5}, {"fpa_rate_max_radps": 0.0}, {"accel_max_mps2": math.nan}],
    ids=str,
)
def test_command_limits_reject_bad_values(kw: dict[str, float]) -> None:
    with pytest.raises(ValueError):  # noqa: PT011
        CommandLimits(**kw)


@pytest.mark.parametrize(
    "data",
    [
        {"dmax": 400.0},
        {"dmax_m": 400.0, "unknown_key": 1},
        {"limits": {"turn_rate_max": 0.5}},
        {"limits": True},
        {"limits": 3.0},
        {"tie_rule": "yes"},
        {"min_speed_rule": 1},
        {"prune_radius_m": 100.0},
    ],
    ids=str,
)
def test_params_from_mapping_rejects_bad_tables(data: dict[str, object]) -> None:
    with pytest.raises(ValueError):  # noqa: PT011
        AvoidanceParams.from_mapping(data)


def test_params_from_mapping_reads_a_good_table() -> None:
    p = AvoidanceParams.from_mapping(
        {"dmax_m": 300.0, "limits": False, "prune_radius_m": False, "tie_rule": False}
    )
    assert (p.dmax_m, p.limits, p.prune_radius_m, p.tie_rule) == (300.0, None, None, False)
    assert AvoidanceParams.from_mapping({"hand_rel_tol": False}).hand_rel_tol is None
    assert AvoidanceParams.from_mapping({"hand_rel_tol": 0.05}).hand_rel_tol == 0.05
    q = AvoidanceParams.from_mapping({"limits": {"turn_rate_max_radps": 0.2}})
    assert q.limits == CommandLimits(turn_rate_max_radps=0.2)


def test_the_pruning_radius_follows_dmax_unless_given() -> None:
    assert AvoidanceParams().prune_radius_m == 600.0  # 1.5 x the thesis's DMAX of 400 m
    assert AvoidanceParams(dmax_m=800.0).prune_radius_m == 1200.0
    assert AvoidanceParams.from_mapping({"dmax_m": 1000.0}).prune_radius_m == 1500.0
    assert AvoidanceParams(dmax_m=800.0, prune_radius_m=900.0).prune_radius_m == 900.0
    assert AvoidanceParams(dmax_m=800.0, prune_radius_m=None).prune_radius_m is None
    assert type(AvoidanceParams().prune_radius_m) is float  # a plain value once built
    assert AvoidanceParams() == AvoidanceParams(prune_radius_m=600.0)
    # A replaced DMAX keeps the radius already resolved: the error says what to do.
    with pytest.raises(ValueError, match="leave it out to follow dmax_m"):
        replace(AvoidanceParams(), dmax_m=800.0)


def test_decide_own_rejects_an_unknown_own_id() -> None:
    snap = Snapshot.of(Traffic.create(**GOOD))
    with pytest.raises(ValueError, match="not in the traffic"):
        decide_own(AircraftMemory(), snap, 3, neighbours={}, params=DEFAULT)


# ------------------------------------------------------------------- (d) conflict partners
def test_conflict_partners_name_vehicles_and_tracks() -> None:
    # Aircraft 1 flies east; aircraft 12 comes head-on; track 7 crosses from the south and
    # would meet aircraft 1 too. Aircraft 30 is far away.
    snap = Snapshot(
        Traffic.create(
            [30, 12, 1],
            [[5000.0, 5000.0, 0.0], [150.0, 2.0, 1.0], [-150.0, 0.0, 0.0]],
            14.0,
            [0.0, math.pi, 0.0],
        ),
        Traffic.create([7], [[0.0, -150.0, 0.5]], [14.0], [math.pi / 2]),
    )
    _, fd = fleet_step(FleetMemory.empty(), snap, DEFAULT)
    d1, d12, d30 = fd.for_vehicle(1), fd.for_vehicle(12), fd.for_vehicle(30)
    assert d1.in_conflict
    assert d12.in_conflict
    assert not d30.in_conflict
    assert d1.conflict_vehicle_ids == (12,)
    assert d1.conflict_track_ids == (7,)
    assert d12.conflict_vehicle_ids == (1,)
    assert d30.conflict_vehicle_ids == ()
    assert d30.conflict_track_ids == ()
    for vid in (1, 12, 30):
        _, own = decide_own(AircraftMemory(), snap, vid, neighbours={}, params=DEFAULT)
        assert_same_decision(own, fd.for_vehicle(vid))


@pytest.mark.parametrize("z_m", [0.0, 2.0, -3.0])
def test_tracks_never_take_part_in_coordination(z_m: float) -> None:
    # Aircraft 1 and 2 fly in trail (same velocity: no conflict with each other); track 7 comes
    # head-on at both. Each keeps the sense of its own command, even when the two are equal.
    def scene(intruder_cooperative: bool) -> Snapshot:
        ac_pos = [[-50.0, 0.0, z_m], [-200.0, 1.0, z_m]]
        intruder = ([7], [[150.0, 2.0, 0.0]], [14.0], [math.pi])
        if intruder_cooperative:
            return Snapshot.of(
                Traffic.create([1, 2, 7], [*ac_pos, intruder[1][0]], 14.0, [0.0, 0.0, math.pi])
            )
        return Snapshot(Traffic.create([1, 2], ac_pos, 14.0, [0.0, 0.0]), Traffic.create(*intruder))

    snap = scene(intruder_cooperative=False)
    _, fd = fleet_step(FleetMemory.empty(), snap, DEFAULT)
    ev = evaluate(snap, np.arange(2), np.zeros((2, 6), dtype=np.int64), DEFAULT)
    assert fd.in_conflict.tolist() == [True, True]
    assert np.all(ev.fpa_rate != 0.0)
    assert np.sign(ev.fpa_rate[0]) == np.sign(ev.fpa_rate[1])
    np.testing.assert_array_equal(fd.fpa_rate_radps, ev.fpa_rate)
    np.testing.assert_array_equal(fd.flags[:, 5], np.sign(ev.fpa_rate).astype(int))
    for vid in (1, 2):
        d = fd.for_vehicle(vid)
        assert d.conflict_vehicle_ids == ()
        assert d.conflict_track_ids == (7,)
        _, own = decide_own(AircraftMemory(), snap, vid, neighbours={}, params=DEFAULT)
        assert_same_decision(own, d)
    # The same intruder as a cooperative aircraft joins both into one cluster: now aircraft 2,
    # whose own command has aircraft 1's sense, flips.
    _, fd_coop = fleet_step(FleetMemory.empty(), scene(intruder_cooperative=True), DEFAULT)
    assert fd_coop.in_conflict.tolist() == [True, True, True]
    s = fd_coop.flags[:, 5].tolist()
    assert s[0] == -s[1] != 0


def test_params_reject_non_boolean_switches_and_boolean_numbers() -> None:
    with pytest.raises(ValueError, match="tie_rule"):
        AvoidanceParams(tie_rule="yes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="nav_gain"):
        AvoidanceParams(nav_gain=True)
    with pytest.raises(ValueError, match="limits"):
        AvoidanceParams(limits={"turn_rate_max_radps": 1.0})  # type: ignore[arg-type]


def test_fleet_memory_rejects_unsorted_ids() -> None:
    with pytest.raises(ValueError, match="increasing"):
        FleetMemory(np.array([5, 2]), np.zeros((2, 6), np.int64), np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="flags"):
        FleetMemory(np.array([1, 2]), np.zeros((2, 5), np.int64), np.full((2, 3), np.nan))


def test_pitch_command_stays_within_the_evaluated_envelope() -> None:
    # A vertical flight-path angle is evaluated at max_abs_fpa_rad; the pitch command too.
    snap = Snapshot.of(
        Traffic.create(
            [1, 2],
            [[0.0, 0.0, 0.0], [150.0, 0.0, 0.0]],
            [14.0, 14.0],
            [0.0, math.pi],
            [math.pi / 2, 0.0],
        )
    )
    _, fd = fleet_step(FleetMemory.empty(), snap, DEFAULT)
    assert np.all(np.abs(fd.kestrel[:, 1]) <= DEFAULT.max_abs_fpa_rad + 1e-12)
