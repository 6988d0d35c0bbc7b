"""Properties of the production layer: finite output, invariance, listing order, ties.

Frames as in the core (x east, y north, z up; courses counter-clockwise from east); SI units.
"""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from sim.scenarios import thesis_scenario
from swarm_ca.core import (
    AvoidanceParams,
    FleetDecision,
    FleetMemory,
    Snapshot,
    Traffic,
    evaluate,
    fleet_step,
)
from swarm_ca.core.safeguards import COINCIDENT_M

DEFAULT = AvoidanceParams()
TIE_ONLY = replace(DEFAULT, hand_rel_tol=None)
"""The exact tie rule alone, without the common hand for near ties."""
NO_TIE_RULE = replace(TIE_ONLY, tie_rule=False)
DT_S = 0.1
PROPERTY = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much]
)


# ------------------------------------------------------------------------------ scenes
def _finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def traffic(
    draw: st.DrawFn, n: int, aim: tuple[float, float], spread_m: float, scatter_rad: float
) -> Traffic:
    """Vehicles within ``spread_m`` of the origin, aimed at ``aim`` within ``scatter_rad``."""
    ids = draw(st.lists(st.integers(1, 2**32 - 1), min_size=n, max_size=n, unique=True))
    pos = [
        (
            draw(_finite(-spread_m, spread_m)),
            draw(_finite(-spread_m, spread_m)),
            draw(_finite(-30, 30)),
        )
        for _ in range(n)
    ]
    # Aimed near a common point, so that conflicts are frequent (scatter pi: any course).
    course = [
        math.atan2(aim[1] - p[1], aim[0] - p[0]) + draw(_finite(-scatter_rad, scatter_rad))
        for p in pos
    ]
    return Traffic.create(
        ids,
        np.array(pos, dtype=np.float64).reshape(n, 3),
        [draw(_finite(0.0, 30.0)) for _ in range(n)],
        course,
        [draw(_finite(-0.3, 0.3)) for _ in range(n)],
        [draw(_finite(-2.0, 2.0)) for _ in range(n)],
        [draw(_finite(-0.2, 0.2)) for _ in range(n)],
        [draw(_finite(-0.1, 0.1)) for _ in range(n)],
    )


@st.composite
def scenes(draw: st.DrawFn) -> tuple[Snapshot, FleetMemory]:
    n = draw(st.integers(2, 8))
    m = draw(st.integers(0, 3))
    aim = draw(st.tuples(_finite(-100, 100), _finite(-100, 100)))
    spread = draw(st.sampled_from([200.0, 500.0]))
    scatter = draw(st.sampled_from([0.1, 0.3, math.pi]))
    aircraft = draw(traffic(n, aim, spread, scatter))
    tracks = draw(traffic(m, aim, spread, scatter))
    flags = np.array(
        [
            [
                draw(st.sampled_from([0, 0, 0, 1])),
                draw(st.integers(0, 1)),
                draw(st.integers(0, 1)),
                draw(st.integers(0, 2)),
                draw(st.integers(0, 2)),
                draw(st.integers(-1, 1)),
            ]
            for _ in range(n)
        ],
        dtype=np.int64,
    ).reshape(n, 6)
    kestrel = np.array(
        [
            [math.nan] * 3
            if draw(st.booleans())
            else [draw(_finite(-0.5, 0.5)), draw(_finite(-0.5, 0.5)), draw(_finite(0.0, 30.0))]
            for _ in range(n)
        ]
    ).reshape(n, 3)
    return Snapshot(aircraft, tracks), FleetMemory(aircraft.ids, flags, kestrel)


def _commands_finite(fd: FleetDecision) -> None:
    assert fd.degenerate == 0
    for arr in (
        fd.course_rate_radps,
        fd.fpa_rate_radps,
        fd.accel_mps2,
        fd.kestrel,
        fd.velocity_setpoint_enu_mps,
    ):
        assert np.all(np.isfinite(arr))


# ------------------------------------------------------------------------- (a) finite output
@PROPERTY
@given(scenes())
def test_finite_output_for_finite_input(scene: tuple[Snapshot, FleetMemory]) -> None:
    snap, memory = scene
    for params in (DEFAULT, AvoidanceParams.options_off()):
        new_memory, fd = fleet_step(memory, snap, params)
        _commands_finite(fd)
        assert np.all(np.isfinite(new_memory.kestrel))
        assert set(np.unique(fd.flags[:, 5]).tolist()) <= {-1, 0, 1}


# --------------------------------------------------------------------------- (b) invariance
def _transform(t: Traffic, theta: float, centre: np.ndarray, shift: np.ndarray) -> Traffic:
    """The traffic rotated by ``theta`` about ``centre`` (vertical axis), then shifted."""
    c, s = math.cos(theta), math.sin(theta)
    rel = t.pos_enu_m - centre
    pos = (
        np.column_stack((c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1], rel[:, 2]))
        + centre
        + shift
    )
    return Traffic.create(
        t.ids,
        pos,
        t.speed_mps,
        t.course_rad + theta,
        t.fpa_rad,
        t.accel_mps2,
        t.course_rate_radps,
        t.fpa_rate_radps,
    )


def _moved(snap: Snapshot, theta: float, centre: np.ndarray, shift: np.ndarray) -> Snapshot:
    return Snapshot(
        _transform(snap.aircraft, theta, centre, shift),
        _transform(snap.tracks, theta, centre, shift),
    )


def _discrete(fd: FleetDecision) -> tuple[object, ...]:
    partners = sorted(
        zip(
            fd.partner_owner.tolist(), fd.partner_id.tolist(), fd.partner_kind.tolist(), strict=True
        )
    )
    return (
        fd.ids.tolist(),
        fd.in_conflict.tolist(),
        fd.violation.tolist(),
        fd.flags.tolist(),
        partners,
    )


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(np.abs(a - b) <= 1e-6 * (1.0 + np.abs(b))))


def _same_commands(a: FleetDecision, b: FleetDecision, theta: float = 0.0) -> bool:
    """Commands of ``a`` equal those of ``b`` (whose scene is ``a``'s rotated by ``theta``)."""
    c, s = math.cos(theta), math.sin(theta)
    v = a.velocity_setpoint_enu_mps
    v_rot = np.column_stack((c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]))
    return (
        _close(a.course_rate_radps, b.course_rate_radps)
        and _close(a.fpa_rate_radps, b.fpa_rate_radps)
        and _close(a.accel_mps2, b.accel_mps2)
        and _close(a.kestrel, b.kestrel)
        and _close(v_rot, b.velocity_setpoint_enu_mps)
    )


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.asarray(np.remainder(a + math.pi, 2.0 * math.pi) - math.pi)


def _margins_ok(snap: Snapshot, memory: FleetMemory, params: AvoidanceParams) -> bool:
    """Away from the branch boundaries named by the core's intermediate values.

    Own heading (flight-path angle) at least 1e-6 rad from every aggregated cone bound, |A/nu|
    and |A~/nu| at least 1e-6 from 1, horizontal range at least 1e-3 R from R, horizontal and
    vertical offsets at least 1e-4 m from the escape's coincidence radius, and no intruder
    abeam outside the protected volume: the vertical plane's projected rectangle lies on the
    side of ``sign(along-track offset)`` (thesis construction), which jumps there (an intruder
    1e-9 m ahead or behind changes the along-track command by 1.3 m/s^2 in a scene hypothesis
    found), so a rotation's rounding of an exactly-abeam offset decides it.
    """
    ac = snap.aircraft
    flags, _ = memory.aligned(ac.ids)
    ev = evaluate(snap, np.arange(len(ac)), flags, params)
    d = ev.decisions
    own = ev.own[ev.pair_seg]
    target_pos = np.where(
        (ev.pair_kind == 0)[:, None],
        ac.pos_enu_m[np.where(ev.pair_kind == 0, ev.pair_target, 0)],
        snap.tracks.pos_enu_m[np.where(ev.pair_kind == 1, ev.pair_target, 0)]
        if len(snap.tracks)
        else 0.0,
    )
    rel = target_pos - ac.pos_enu_m[own]
    along = np.cos(ac.course_rad[own]) * rel[:, 0] + np.sin(ac.course_rad[own]) * rel[:, 1]
    rh = np.hypot(rel[:, 0], rel[:, 1])
    if np.any((np.abs(along) < 1e-6 * (1.0 + rh)) & ~d.geometry.violation):
        return False
    for trace, angle in (
        (d.horizontal, ac.course_rad),
        (d.vertical, np.clip(ac.fpa_rad, -params.max_abs_fpa_rad, params.max_abs_fpa_rad)),
    ):
        h = angle[trace.cones.seg]
        for bound in (trace.cones.up_rad, trace.cones.dn_rad):
            if np.any(np.abs(_wrap(bound - h)) < 1e-6):
                return False
    g = d.geometry
    with np.errstate(all="ignore"):
        root = np.sqrt(g.p**2 + 1.0)
        for a in (
            (g.p * np.cos(g.mu_rad) + np.sin(g.mu_rad)) / root * g.inv_nu,
            (g.p * np.cos(g.mu_rad) - np.sin(g.mu_rad)) / root * g.inv_nu,
        ):
            if np.any(np.abs(np.abs(a) - 1.0) < 1e-6):
                return False
        if np.any(np.abs(g.range_h_m - params.r_lat_m) < 1e-3 * params.r_lat_m):
            return False
        # The escape's "straight above or below" and "level" (safeguards.COINCIDENT_M).
        if np.any(np.abs(g.range_h_m - COINCIDENT_M) < 0.1 * COINCIDENT_M):
            return False
    z_all = np.concatenate((ac.pos_enu_m[:, 2], snap.tracks.pos_enu_m[:, 2]))
    dz = np.abs(z_all[None, :] - ac.pos_enu_m[:, 2:3])
    return not np.any(np.abs(dz - COINCIDENT_M) < 0.1 * COINCIDENT_M)


def _perturbed(t: Traffic, rng: np.random.Generator, rel: float) -> Traffic:
    def p(a: NDArray[np.float64]) -> NDArray[np.float64]:
        return a * (1.0 + rel * rng.standard_normal(a.shape)) + rel * rng.standard_normal(a.shape)

    return Traffic.create(
        t.ids,
        p(t.pos_enu_m),
        np.abs(p(t.speed_mps)),
        p(t.course_rad),
        p(t.fpa_rad),
        p(t.accel_mps2),
        p(t.course_rate_radps),
        p(t.fpa_rate_radps),
    )


def _robust(snap: Snapshot, memory: FleetMemory, params: AvoidanceParams) -> bool:
    """Away from every other branch boundary.

    DMAX and pruning radii, the minimum-speed rule, the width filter, touching cones, the tie
    tolerance ...: tiny perturbations of the inputs (1e-11, far above the rounding of a
    rotation) change no discrete output and no command.
    """
    _, ref = fleet_step(memory, snap, params)
    rng = np.random.default_rng(0)
    for _ in range(3):
        moved = Snapshot(_perturbed(snap.aircraft, rng, 1e-11), _perturbed(snap.tracks, rng, 1e-11))
        _, fd = fleet_step(memory, moved, params)
        if _discrete(fd) != _discrete(ref) or not _same_commands(fd, ref):
            return False
    return True


# Found by hypothesis: aircraft 2 hovers 1e-228 m beside a hovering track, inside its volume;
# the escape's bearing over that offset was lost by a 1 m translation (safeguards.COINCIDENT_M);
# and aircraft 1 1e-223 m below three others and three tracks, its escape side likewise.
_LEVEL_SCENE = (
    Snapshot(
        Traffic.create(
            [1, 2, 3, 4],
            [[0.0, 0.0, -1.4e-223], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
            np.zeros(4),
            np.zeros(4),
        ),
        Traffic.create([1, 2, 3], np.zeros((3, 3)), np.zeros(3), np.zeros(3)),
    ),
    FleetMemory(np.arange(1, 5), np.zeros((4, 6), np.int64), np.zeros((4, 3))),
)
_HEAD_ON_ESCAPE_SCENE = (
    Snapshot(
        Traffic.create(
            [1, 2, 3],
            [[0.0, 1.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
            np.zeros(3),
            [-1.5707963267948966, 0.0, 0.0],
        ),
        Traffic.create([1, 2], np.zeros((2, 3)), np.zeros(2), np.zeros(2)),
    ),
    FleetMemory(
        np.arange(1, 4),
        np.zeros((3, 6), np.int64),
        np.array([[np.nan] * 3, [np.nan] * 3, [0.0] * 3]),
    ),
)
_COINCIDENT_SCENE = (
    Snapshot(
        Traffic.create(
            [1, 2],
            [[0.0, 32.0, 0.0], [-1.25e-228, 0.0, 0.0]],
            [0.0, 0.0],
            [-math.pi / 2, math.pi / 2],
        ),
        Traffic.create([1, 2], [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [0.0, 0.0], [math.pi / 2, 0.0]),
    ),
    FleetMemory(np.array([1, 2]), np.zeros((2, 6), np.int64), np.full((2, 3), np.nan)),
)


@PROPERTY
@given(
    scenes(),
    _finite(-math.pi, math.pi),
    st.tuples(_finite(-2000, 2000), _finite(-2000, 2000)),
    st.tuples(_finite(-5000, 5000), _finite(-5000, 5000), _finite(-300, 300)),
)
@example(_COINCIDENT_SCENE, 0.0, (0.0, 0.0), (1.0, 0.0, 0.0))
@example(_LEVEL_SCENE, 0.0, (0.0, 0.0), (0.0, 0.0, 1.0))  # 1e-223 m below, lost likewise
# Aircraft 1 escapes heading straight at aircraft 2 (1 m away): left or right by rounding.
@example(_HEAD_ON_ESCAPE_SCENE, 1.0, (0.0, 39.0), (0.0, 0.0, 0.0))
def test_rotating_and_translating_the_scene_changes_nothing(
    scene: tuple[Snapshot, FleetMemory],
    theta: float,
    centre: tuple[float, float],
    shift: tuple[float, float, float],
) -> None:
    snap, memory = scene
    assume(_margins_ok(snap, memory, DEFAULT))
    assume(_robust(snap, memory, DEFAULT))
    moved = _moved(snap, theta, np.array([*centre, 0.0]), np.array(shift))
    _, a = fleet_step(memory, snap, DEFAULT)
    _, b = fleet_step(memory, moved, DEFAULT)
    assert _discrete(a) == _discrete(b)
    assert _same_commands(a, b, theta)


def test_an_exactly_abeam_intruder_is_a_branch_boundary() -> None:
    # Why the property leaves abeam intruders out (a scene hypothesis found): aircraft 3 flies
    # west at 2 m/s, 12 m above a track 2 m to its north; 1e-9 m ahead of or behind abeam, its
    # command differs by far more than rounding (the vertical plane's rectangle changes side),
    # and both are finite.
    def accel(track_x_m: float) -> float:
        pos = [[31.0, 0.0, 0.0], [0.0, 0.0, 4.0]] + [[0.0, 31.0, 0.0]] * 5
        course = [math.pi, math.pi] + [-1.60304321] * 5
        ac = Traffic.create([1, 3, 2, 4, 5, 6, 7], pos, [0.0, 2.0] + [0.0] * 5, course)
        tr = Traffic.create(
            [1, 2], [[track_x_m, 2.0, -8.0], [-31.0, 0.0, 0.0]], [3.0, 0.0], [-2.03444394, 0.0]
        )
        kestrel = np.zeros((7, 3))
        kestrel[2:6] = np.nan
        memory = FleetMemory(np.arange(1, 8), np.zeros((7, 6), np.int64), kestrel)
        _, fd = fleet_step(memory, Snapshot(ac, tr), DEFAULT)
        _commands_finite(fd)
        return float(fd.accel_mps2[2])

    ahead, behind = accel(-1e-9), accel(1e-9)
    assert abs(ahead - behind) > 0.5
    assert accel(-1e-3) == pytest.approx(ahead, abs=1e-3)
    assert accel(1e-3) == pytest.approx(behind, abs=1e-3)


def test_invariance_property_sees_conflicts() -> None:
    # The scenes of the property above must include aircraft in conflict, away from boundaries.
    seen = 0

    @settings(
        max_examples=60,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.filter_too_much],
    )
    @given(scenes())
    def count(scene: tuple[Snapshot, FleetMemory]) -> None:
        nonlocal seen
        snap, memory = scene
        if _margins_ok(snap, memory, DEFAULT) and _robust(snap, memory, DEFAULT):
            seen += int(fleet_step(memory, snap, DEFAULT)[1].in_conflict.sum())

    count()
    assert seen >= 10


ROTATIONS_DEG = [0.0, 17.3, 45.0, 123.4, 271.0]
SYMMETRIC = [("headon", 150.0), ("converging", 180.0), ("threeship", 200.0)]


def _scenario(
    name: str, distance_m: float, rot_deg: float, offset: tuple[float, float, float]
) -> Snapshot:
    sc = thesis_scenario(
        name, rot_rad=math.radians(rot_deg), distance_m=distance_m, offset_enu_m=offset
    )
    return Snapshot.of(
        Traffic.create(
            [a.vehicle_id for a in sc.aircraft],
            [a.pos_enu_m for a in sc.aircraft],
            [a.speed_mps for a in sc.aircraft],
            [a.course_rad for a in sc.aircraft],
        )
    )


def _fly(snap: Snapshot, params: AvoidanceParams, ticks: int) -> list[FleetDecision]:
    memory = FleetMemory.empty()
    out = []
    ac = snap.aircraft
    for _ in range(ticks):
        memory, fd = fleet_step(memory, Snapshot.of(ac), params)
        out.append(fd)
        cos_g = np.cos(ac.fpa_rad)
        vel = np.column_stack(
            (
                ac.speed_mps * cos_g * np.cos(ac.course_rad),
                ac.speed_mps * cos_g * np.sin(ac.course_rad),
                ac.speed_mps * np.sin(ac.fpa_rad),
            )
        )
        ac = Traffic.create(
            ac.ids,
            ac.pos_enu_m + DT_S * vel,
            ac.speed_mps + DT_S * fd.accel_mps2,
            ac.course_rad + DT_S * fd.course_rate_radps,
            ac.fpa_rad + DT_S * fd.fpa_rate_radps,
        )
    return out


@pytest.mark.parametrize(("name", "distance_m"), SYMMETRIC)
def test_symmetric_encounters_are_invariant_under_rotation(name: str, distance_m: float) -> None:
    # Exact ties by construction: the tie rule, not rounding, decides, so every orientation and
    # position of the scene flies the same encounter.
    ref = _fly(_scenario(name, distance_m, 0.0, (0.0, 0.0, 0.0)), DEFAULT, 60)
    assert any(fd.in_conflict.any() for fd in ref)
    for k, rot in enumerate(ROTATIONS_DEG[1:]):
        offset = (1234.5 * (k + 1), -987.6 * k, 55.5 * k)
        got = _fly(_scenario(name, distance_m, rot, offset), DEFAULT, 60)
        for tick, (a, b) in enumerate(zip(ref, got, strict=True)):
            assert _discrete(a) == _discrete(b), (rot, tick)
            assert _same_commands(a, b, math.radians(rot)), (rot, tick)


# ---------------------------------------------------------------------- (c) listing order
@PROPERTY
@given(scenes(), st.randoms(use_true_random=False))
def test_order_of_the_input_rows_does_not_matter(
    scene: tuple[Snapshot, FleetMemory], rnd: random.Random
) -> None:
    snap, memory = scene

    def shuffled(t: Traffic) -> Traffic:
        perm = list(range(len(t)))
        rnd.shuffle(perm)
        p = np.array(perm, dtype=np.int64)
        return Traffic.create(
            t.ids[p],
            t.pos_enu_m[p],
            t.speed_mps[p],
            t.course_rad[p],
            t.fpa_rad[p],
            t.accel_mps2[p],
            t.course_rate_radps[p],
            t.fpa_rate_radps[p],
        )

    m1, a = fleet_step(memory, snap, DEFAULT)
    m2, b = fleet_step(memory, Snapshot(shuffled(snap.aircraft), shuffled(snap.tracks)), DEFAULT)
    for name in FleetDecision.__dataclass_fields__:
        va, vb = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(va, vb, err_msg=name)
    np.testing.assert_array_equal(m1.flags, m2.flags)
    np.testing.assert_array_equal(m1.kestrel, m2.kestrel)


# ------------------------------------------------------------------------------- (d) ties
ALL_SYMMETRIC = [
    ("headon", 150.0),
    ("approaching", 180.0),
    ("abeam", 180.0),
    ("converging", 180.0),
    ("threeship", 200.0),
]


@pytest.mark.parametrize(("name", "distance_m"), ALL_SYMMETRIC)
@pytest.mark.parametrize("rot_deg", ROTATIONS_DEG)
def test_tie_rule_turns_everyone_right_and_senses_follow_ids(
    name: str, distance_m: float, rot_deg: float
) -> None:
    _, fd = fleet_step(
        FleetMemory.empty(), _scenario(name, distance_m, rot_deg, (0, 0, 0)), DEFAULT
    )
    assert fd.in_conflict.all()
    assert np.all(fd.course_rate_radps < 0.0)
    # One cluster, all climbing before coordination (the tie rule's vertical choice): by id
    # order the senses alternate, the lowest id keeping its climb.
    want = [1 if k % 2 == 0 else -1 for k in range(fd.ids.shape[0])]
    assert fd.flags[:, 5].tolist() == want
    assert np.sign(fd.fpa_rate_radps).astype(int).tolist() == want


@pytest.mark.parametrize(("name", "distance_m"), ALL_SYMMETRIC)
def test_without_the_tie_rule_rounding_decides(name: str, distance_m: float) -> None:
    # The geometries above are real ties: without the rule the hand or the senses depend on the
    # orientation of the scene.
    outcomes = set()
    for rot in [*ROTATIONS_DEG, 10.0, 30.0, 60.0, 90.0, 200.0]:
        _, fd = fleet_step(
            FleetMemory.empty(), _scenario(name, distance_m, rot, (0, 0, 0)), NO_TIE_RULE
        )
        outcomes.add(
            (tuple(np.sign(fd.course_rate_radps).tolist()), tuple(fd.flags[:, 5].tolist()))
        )
    assert len(outcomes) > 1


def _head_on(heading_offset_rad: float, dz_m: float, ids: tuple[int, int] = (1, 2)) -> Snapshot:
    return Snapshot.of(
        Traffic.create(
            list(ids),
            [[-150.0, 0.0, 0.0], [150.0, 0.0, dz_m]],
            14.0,
            [0.0, math.pi + heading_offset_rad],
        )
    )


@pytest.mark.parametrize("heading_offset_rad", [1e-6, -1e-6])
@pytest.mark.parametrize("dz_m", [0.0, 1e-3, -1e-3])
def test_a_tiny_asymmetry_leaves_the_tables_choice(heading_offset_rad: float, dz_m: float) -> None:
    snap = _head_on(heading_offset_rad, dz_m)
    _, with_rule = fleet_step(FleetMemory.empty(), snap, TIE_ONLY)
    _, without = fleet_step(FleetMemory.empty(), snap, NO_TIE_RULE)
    # The horizontal bound rates now differ by ~1e-5 (relative): the rule must not act there.
    np.testing.assert_array_equal(with_rule.flags[:, 3], without.flags[:, 3])
    np.testing.assert_array_equal(with_rule.course_rate_radps, without.course_rate_radps)
    if dz_m != 0.0:
        # A millimetre of height difference breaks the vertical tie as well.
        np.testing.assert_array_equal(with_rule.flags, without.flags)
        np.testing.assert_array_equal(with_rule.fpa_rate_radps, without.fpa_rate_radps)


def test_the_tables_choice_kept_under_a_tiny_asymmetry_can_be_a_left_turn() -> None:
    # Makes the test above sensitive: a +1e-6 rad offset makes the table turn both aircraft left,
    # which a tie rule acting at that asymmetry would have changed.
    _, fd = fleet_step(FleetMemory.empty(), _head_on(1e-6, 0.0), TIE_ONLY)
    assert np.all(fd.course_rate_radps > 0.0)
    _, fd = fleet_step(FleetMemory.empty(), _head_on(-1e-6, 0.0), TIE_ONLY)
    assert np.all(fd.course_rate_radps < 0.0)


# ---------------------------------------------------------------- the common hand (rule 12)
@pytest.mark.parametrize("heading_offset_rad", [1e-6, -1e-6, 1e-3, -1e-3])
def test_the_common_hand_turns_a_near_tie_right(heading_offset_rad: float) -> None:
    # The table turns both left or both right by the sign of a microradian (test above); the
    # common hand takes the tie's right turn while the bound rates are within 10 %.
    _, fd = fleet_step(FleetMemory.empty(), _head_on(heading_offset_rad, 0.0), DEFAULT)
    assert fd.in_conflict.all()
    assert np.all(fd.course_rate_radps < 0.0)


@pytest.mark.parametrize("aircraft", [0, 1, 2])
@pytest.mark.parametrize("course_offset_deg", [0.1, -0.1, 0.2, -0.2])
def test_the_common_hand_turns_a_nearly_symmetric_three_ship_one_way(
    aircraft: int, course_offset_deg: float
) -> None:
    # One aircraft a fifth of a degree off the symmetric three-ship (a tick of another's
    # turn, seen through a bus): the table turns all three by the sign of that offset; with the
    # common hand all three turn right whichever way it lies.
    snap = _scenario("threeship", 226.0, 0.0, (0, 0, 0))
    ac = snap.aircraft
    course = ac.course_rad.copy()
    course[aircraft] += math.radians(course_offset_deg)
    snap = Snapshot.of(Traffic.create(ac.ids, ac.pos_enu_m, ac.speed_mps, course))
    _, fd = fleet_step(FleetMemory.empty(), snap, DEFAULT)
    _, table = fleet_step(FleetMemory.empty(), snap, TIE_ONLY)
    assert fd.in_conflict.all()
    assert np.all(fd.course_rate_radps < 0.0)
    assert np.all(np.sign(table.course_rate_radps) == math.copysign(1.0, course_offset_deg))


def _offset_head_on(offset_m: float) -> Snapshot:
    return Snapshot.of(
        Traffic.create([1, 2], [[-150.0, 0.0, 0.0], [150.0, offset_m, 0.0]], 14.0, [0.0, math.pi])
    )


def test_the_common_hand_takes_a_right_turn_where_the_table_nearly_ties() -> None:
    # 1 m of lateral offset to the right: the table turns both away (left), its rates within 10 %.
    _, fd = fleet_step(FleetMemory.empty(), _offset_head_on(-1.0), DEFAULT)
    _, table = fleet_step(FleetMemory.empty(), _offset_head_on(-1.0), TIE_ONLY)
    assert np.all(fd.course_rate_radps < 0.0)
    assert np.all(table.course_rate_radps > 0.0)


@pytest.mark.parametrize("offset_m", [-3.0, -8.0, -15.0, -25.0])
def test_the_common_hand_leaves_a_clear_choice_to_the_table(offset_m: float) -> None:
    # Farther off, the rates differ by more than 10 %: both turn away (left), as without the rule.
    _, fd = fleet_step(FleetMemory.empty(), _offset_head_on(offset_m), DEFAULT)
    _, table = fleet_step(FleetMemory.empty(), _offset_head_on(offset_m), TIE_ONLY)
    assert fd.in_conflict.all()
    assert np.all(fd.course_rate_radps > 0.0)
    np.testing.assert_array_equal(fd.flags, table.flags)
    np.testing.assert_array_equal(fd.course_rate_radps, table.course_rate_radps)


@pytest.mark.parametrize("ids", [(1, 2), (2, 1), (40, 7)])
def test_exact_head_on_gives_mirror_image_commands(ids: tuple[int, int]) -> None:
    _, fd = fleet_step(FleetMemory.empty(), _head_on(0.0, 0.0, ids), DEFAULT)
    west, east = fd.for_vehicle(ids[0]), fd.for_vehicle(ids[1])
    assert west.in_conflict
    assert east.in_conflict
    # Both turn right by the same amount and slow down alike; vertically they split.
    assert west.course_rate_radps < 0.0
    assert west.course_rate_radps == pytest.approx(east.course_rate_radps, rel=1e-9)
    assert west.accel_mps2 == pytest.approx(east.accel_mps2, rel=1e-9, abs=1e-12)
    assert west.fpa_rate_radps == pytest.approx(-east.fpa_rate_radps, rel=1e-9)
    assert west.fpa_rate_radps != 0.0
    lower, higher = (west, east) if ids[0] < ids[1] else (east, west)
    assert lower.flags.sense == 1
    assert higher.flags.sense == -1
