"""The production layer's safeguards for uncertain tracks: swarm_ca.core.fleet rules 8-12.

Frames as in the core: x east, y north, z up; courses counter-clockwise from east; SI units.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from swarm_ca.core import (
    AircraftMemory,
    AvoidanceFlags,
    AvoidanceParams,
    FleetDecision,
    FleetMemory,
    Snapshot,
    Traffic,
    decide_own,
    fleet_step,
)
from swarm_ca.core.safeguards import depth_inside, enters_cylinder, escape_rates

DEFAULT = AvoidanceParams()
NORTH = math.pi / 2
SOUTH = -math.pi / 2


def _one(
    rel_pos: tuple[float, float, float], rel_vel: tuple[float, float, float], r: float, vo: float
) -> bool:
    got = enters_cylinder(np.array([rel_pos]), np.array([rel_vel]), np.array([r]), np.array([vo]))
    return bool(got[0])


# ------------------------------------------------------------------- the cylinder predicate
@pytest.mark.parametrize(
    ("rel_pos", "rel_vel", "expected"),
    [
        ((0.0, 100.0, 0.0), (0.0, -10.0, 0.0), True),  # straight at it
        ((29.0, 100.0, 0.0), (0.0, -10.0, 0.0), True),  # passes 29 m beside
        ((31.0, 100.0, 0.0), (0.0, -10.0, 0.0), False),  # passes 31 m beside
        ((0.0, 100.0, 0.0), (0.0, 10.0, 0.0), False),  # receding
        ((0.0, 100.0, 12.0), (0.0, -10.0, 0.0), False),  # 12 m above: clear vertically
        ((0.0, 100.0, 12.0), (0.0, -10.0, -2.0), True),  # descends into the band in time
        ((0.0, 100.0, 30.0), (0.0, -10.0, -1.0), False),  # ... too late: past before it dips in
        ((5.0, 5.0, 5.0), (0.0, 0.0, 0.0), True),  # inside, at rest
        ((50.0, 0.0, 0.0), (0.0, 0.0, 0.0), False),  # outside, at rest
        ((5.0, 0.0, 0.0), (100.0, 0.0, 0.0), True),  # inside now, leaving
        ((0.0, 0.0, 50.0), (0.0, 0.0, -5.0), True),  # straight down onto it
        ((0.0, 0.0, 36.0), (0.0, 0.0, -0.125), True),  # ... however slowly (208 s)
    ],
)
def test_enters_cylinder_hand_computed(
    rel_pos: tuple[float, float, float], rel_vel: tuple[float, float, float], expected: bool
) -> None:
    assert _one(rel_pos, rel_vel, 30.0, 10.0) == expected


def _sampled(p: np.ndarray, w: np.ndarray, r: float, vo: float) -> tuple[bool, float]:
    """Brute force: inside at some sampled t >= 0; and the largest margin seen.

    The samples span [0, T], T the first time after which the point is outside for good: it
    has left the band |z| < vo once ``|w_z| t > |p_z| + vo`` and the circle once
    ``|w_h| t > |p_h| + r``. Over that span every sample step moves the point less than
    (|p_h| + r) / n horizontally and (|p_z| + vo) / n vertically, whatever the speeds.
    """
    w_h, w_z = np.hypot(w[0], w[1]), np.abs(w[2])
    with np.errstate(divide="ignore", over="ignore"):  # at rest, or subnormal speeds
        leave_h = (np.hypot(p[0], p[1]) + r) / w_h
        leave_v = (np.abs(p[2]) + vo) / w_z
    t_max = float(min(leave_h, leave_v))
    at_rest = w_h == 0.0 and w_z == 0.0
    # Moving so slowly that the span overflows (1e308 s): nothing to sample.
    assume(at_rest or math.isfinite(t_max))
    t = np.linspace(0.0, 0.0 if at_rest else t_max, 20001)
    q = p[None, :] + t[:, None] * w[None, :]
    margin = np.minimum(r - np.hypot(q[:, 0], q[:, 1]), vo - np.abs(q[:, 2]))
    return bool(np.any(margin > 0.0)), float(np.max(margin))


@settings(max_examples=200, deadline=None)
@given(
    p=st.tuples(*(st.floats(-300.0, 300.0) for _ in range(2)), st.floats(-60.0, 60.0)),
    w=st.tuples(*(st.floats(-30.0, 30.0) for _ in range(2)), st.floats(-6.0, 6.0)),
)
# Found by CI: a descent so slow (208 s to the band) that a fixed 200 s horizon missed it.
@example(p=(0.0, 0.0, 36.0), w=(0.0, 0.0, -0.125))
# Found by a random seed: |w_h|^2 underflowed to 0 and "at rest inside the circle" said True.
@example(p=(0.0, 0.0, -41.0), w=(0.0, 1.1064968373001933e-293, 1.1064968373001933e-293))
def test_enters_cylinder_agrees_with_sampled_trajectories(
    p: tuple[float, float, float], w: tuple[float, float, float]
) -> None:
    pa, wa = np.array(p), np.array(w)
    # Away from grazing contacts, where sampling cannot decide.
    inside, margin = _sampled(pa, wa, 30.0, 10.0)
    assume(abs(margin) > 0.05)
    assert _one(p, w, 30.0, 10.0) == inside


def test_depth_inside() -> None:
    rel = np.array([[0.0, 0.0, 0.0], [15.0, 0.0, 0.0], [0.0, 0.0, 8.0], [40.0, 0.0, 0.0]])
    got = depth_inside(rel, np.full(4, 30.0), np.full(4, 10.0))
    np.testing.assert_allclose(got, [1.0, 0.5, 0.2, 0.0])


# --------------------------------------------------------------------- the escape manoeuvre
def _escape(
    rel: tuple[float, float, float], course: float, fpa: float = 0.0, sense: int = 0
) -> tuple[float, float, int]:
    c, f, s = escape_rates(
        np.array([rel]),
        np.array([course]),
        np.array([fpa]),
        np.array([sense]),
        fpa_target_rad=0.35,
        time_constant_s=1.0,
    )
    return float(c[0]), float(f[0]), int(s[0])


@pytest.mark.parametrize("bearing", [0.0, 1.0, math.pi / 2, -2.5, math.pi, 3 * math.pi / 4])
def test_escape_straight_at_the_intruder_turns_right_whatever_the_rounding(bearing: float) -> None:
    # Flying straight at the intruder, left and right open the range alike: the escape turns
    # right (clockwise, negative) at every bearing, instead of by the last bit of the bearing.
    rel = (10.0 * math.cos(bearing), 10.0 * math.sin(bearing), 0.0)
    course, _, _ = _escape(rel, bearing)
    assert course == pytest.approx(-math.pi)


@pytest.mark.parametrize(
    ("rel", "course", "fpa_rate_sign"),
    [
        ((1e-228, 0.0, 0.0), 0.0, 1),  # coincident to rounding: no turn, climb
        ((0.0, 0.0, 1e-223), 0.0, 1),  # level to rounding: climb
        ((0.0, 0.0, 2e-3), 0.0, -1),  # 2 mm above: descend away
        ((2e-3, 0.0, 0.0), 0.0, 1),  # 2 mm east, own course east: turn around (right)
    ],
)
def test_escape_offsets_within_a_millimetre_are_none(
    rel: tuple[float, float, float], course: float, fpa_rate_sign: int
) -> None:
    c, f, _ = _escape(rel, course)
    assert c == (pytest.approx(-math.pi) if abs(rel[0]) > 1e-3 else 0.0)
    assert np.sign(f) == fpa_rate_sign


@pytest.mark.parametrize(
    ("rel", "turn"),
    [
        ((20.0, 20.0, 0.0), 1),  # ahead on the right: turn left (counter-clockwise)
        ((-20.0, 20.0, 0.0), -1),  # ahead on the left: turn right
        ((20.0, -20.0, 0.0), 1),  # behind on the right: turn left
        ((0.0, -20.0, 0.0), 0),  # dead astern: already flying away
    ],
)
def test_escape_turns_away_from_the_intruder(rel: tuple[float, float, float], turn: int) -> None:
    course_rate, _, _ = _escape(rel, NORTH)
    assert (course_rate > 1e-12) - (course_rate < -1e-12) == turn


def test_escape_turn_reaches_the_away_bearing_in_one_time_constant() -> None:
    # Intruder due east of an own-ship flying north: the away bearing (west) is 90 deg left.
    course_rate, _, _ = _escape((20.0, 0.0, 0.0), NORTH)
    assert course_rate == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    ("dz", "sense", "flown"),
    [(5.0, 0, -1), (-5.0, 0, 1), (0.0, 0, 1), (5.0, 1, 1), (-5.0, -1, -1)],
)
def test_escape_flies_the_latched_sense_else_away_vertically(
    dz: float, sense: int, flown: int
) -> None:
    _, fpa_rate, s = _escape((10.0, 10.0, dz), NORTH, sense=sense)
    assert s == flown
    assert fpa_rate == pytest.approx(flown * 0.35)


def test_escape_never_pitches_against_its_sense() -> None:
    # Already climbing steeper than the target: no command (not a push back down).
    _, fpa_rate, _ = _escape((10.0, 10.0, 0.0), NORTH, fpa=0.5, sense=1)
    assert fpa_rate == 0.0
    _, fpa_rate, _ = _escape((10.0, 10.0, 0.0), NORTH, fpa=0.2, sense=-1)
    assert fpa_rate == pytest.approx(-0.55)


def test_escape_straight_below_does_not_turn() -> None:
    course_rate, _, _ = _escape((0.0, 0.0, -5.0), NORTH)
    assert course_rate == 0.0


# ------------------------------------------------------------------------ rule 8, the fleet
def _own(speed_mps: float = 14.0, course_rad: float = NORTH) -> Traffic:
    return Traffic.create([1], [[0.0, 0.0, 50.0]], [speed_mps], [course_rad])


def _track(
    pos: tuple[float, float, float], speed_mps: float, course_rad: float, r: float, vo: float
) -> Traffic:
    return Traffic.create([4], [pos], [speed_mps], [course_rad], r_lat_m=[r], vo_m=[vo])


def _step(
    snap: Snapshot, params: AvoidanceParams = DEFAULT, flags: AvoidanceFlags | None = None
) -> FleetDecision:
    memory = FleetMemory.empty()
    if flags is not None:
        memory = FleetMemory(
            snap.aircraft.ids,
            np.array([[getattr(flags, f) for f in AvoidanceFlags.__dataclass_fields__]]),
            np.full((1, 3), np.nan),
        )
    _, fd = fleet_step(memory, snap, params)
    assert fd.degenerate == 0
    # The decentralised step agrees (its own flags given, no neighbours).
    _, own = decide_own(
        AircraftMemory() if flags is None else AircraftMemory(flags),
        snap,
        1,
        neighbours={},
        params=params,
    )
    assert own == fd.for_vehicle(1)
    return fd


def test_inside_a_widened_volume_the_own_ship_escapes() -> None:
    # An uncertain track (R 40 m, VO 26 m) 30 m to the east and 20 m ahead, head-on: the
    # estimate is inside the widened volume. The thesis commands nothing; rule 8 turns away
    # (left, to the west), climbs (the track is level: climb) and holds the speed.
    snap = Snapshot(_own(), _track((30.0, 20.0, 50.0), 14.0, SOUTH, 40.0, 26.0))
    d = _step(snap).for_vehicle(1)
    assert d.violation
    assert d.in_conflict
    assert d.conflict_track_ids == (4,)
    lim = DEFAULT.limits
    assert lim is not None
    assert d.course_rate_radps == pytest.approx(lim.turn_rate_max_radps)
    assert d.fpa_rate_radps == pytest.approx(lim.fpa_rate_max_radps)
    assert d.accel_mps2 == 0.0
    assert d.flags.sense == 1
    assert d.speed_cmd_mps == 14.0
    off = _step(snap, replace(DEFAULT, escape_rule=False)).for_vehicle(1)
    assert off.violation
    assert not off.in_conflict
    assert (off.course_rate_radps, off.fpa_rate_radps, off.accel_mps2) == (0.0, 0.0, 0.0)


def test_escape_flies_the_latched_sense() -> None:
    # The same, with a descent latched earlier in the encounter: it keeps descending.
    snap = Snapshot(_own(), _track((30.0, 20.0, 50.0), 14.0, SOUTH, 40.0, 26.0))
    d = _step(snap, flags=AvoidanceFlags(0, 1, 1, 1, 2, -1)).for_vehicle(1)
    assert d.in_conflict
    assert d.flags.sense == -1
    assert d.fpa_rate_radps < 0.0


@pytest.mark.parametrize("offset_m", [0.0, 10.0])
def test_a_collision_course_no_heading_escapes_is_still_a_conflict(offset_m: float) -> None:
    # 6.5 m/s against a 14 m/s track head-on at 58 m (R 40 m, VO 26 m): every heading collides
    # (the cone is the full circle in both planes, K7), so the thesis has no bound to steer on
    # and reads "clear". Rule 8 flies the escape instead.
    snap = Snapshot(_own(6.5), _track((offset_m, 58.0, 50.0), 14.0, SOUTH, 40.0, 26.0))
    off = _step(snap, replace(DEFAULT, escape_rule=False)).for_vehicle(1)
    assert not off.in_conflict
    assert not off.violation
    d = _step(snap).for_vehicle(1)
    assert d.in_conflict
    assert not d.violation
    assert d.conflict_track_ids == (4,)
    assert d.fpa_rate_radps > 0.0
    assert d.course_rate_radps != 0.0
    if offset_m > 0.0:
        # The track is ahead on the right: turn left.
        assert d.course_rate_radps > 0.0


def test_escape_is_off_in_options_off() -> None:
    snap = Snapshot(_own(), _track((30.0, 20.0, 50.0), 14.0, SOUTH, 40.0, 26.0))
    _, fd = fleet_step(FleetMemory.empty(), snap, AvoidanceParams.options_off())
    assert fd.violation[0]
    assert not fd.in_conflict[0]


# ------------------------------------------------------------------------ rule 9, the fleet
LATCHED = AvoidanceFlags(violation=0, evasion_h=1, evasion_v=1, bound_h=1, bound_v=2, sense=1)


@pytest.mark.parametrize(
    ("lateral_m", "held"),
    [
        (45.0, True),  # clear of R = 30 m, but within (1 + 1.0) R: the encounter goes on
        (55.0, True),
        (65.0, False),  # beyond 2 R: over
    ],
)
def test_latched_choices_outlast_a_gap_while_the_intruder_threatens(
    lateral_m: float, held: bool
) -> None:
    # A track passing lateral_m to the east, head-on: the heading is outside its cone (clear).
    snap = Snapshot(_own(), _track((lateral_m, 150.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    d = _step(snap, flags=LATCHED).for_vehicle(1)
    assert not d.in_conflict
    want = (0, 0, 0, 1, 2, 1) if held else (0, 0, 0, 0, 0, 0)
    assert tuple(getattr(d.flags, f) for f in AvoidanceFlags.__dataclass_fields__) == want
    assert (d.course_rate_radps, d.fpa_rate_radps, d.accel_mps2) == (0.0, 0.0, 0.0)
    off = _step(snap, replace(DEFAULT, latch_hold_margin=None), flags=LATCHED).for_vehicle(1)
    assert off.flags == AvoidanceFlags()


# ------------------------------------------------------------------ rule 11, the clear margin
@pytest.mark.parametrize(
    ("lateral_m", "engaged_conflict"),
    [
        (33.0, True),  # clear of R = 30 m, inside (1 + 0.2) R = 36 m
        (35.0, True),
        (38.0, False),  # clear of the grown volume too
    ],
)
def test_an_engaged_own_ship_stays_in_conflict_until_clear_of_the_grown_volume(
    lateral_m: float, engaged_conflict: bool
) -> None:
    # A cooperative-sized track head-on, passing lateral_m to the east 200 m ahead.
    snap = Snapshot(_own(), _track((lateral_m, 200.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    assert not _step(snap).for_vehicle(1).in_conflict  # a new encounter starts at R
    engaged = _step(snap, flags=LATCHED).for_vehicle(1)
    assert engaged.in_conflict == engaged_conflict
    if engaged_conflict:  # it steers on, to its latched bound
        assert engaged.course_rate_radps != 0.0
    no_margin = replace(DEFAULT, clear_margin=None)
    assert not _step(snap, no_margin, flags=LATCHED).for_vehicle(1).in_conflict
    assert not _step(snap, AvoidanceParams.options_off(), flags=LATCHED).for_vehicle(1).in_conflict


def test_the_clear_margin_grows_the_vertical_offset_alike() -> None:
    # Straight at the own-ship but 11 m above: clear of VO = 10 m, inside 1.2 VO = 12 m.
    snap = Snapshot(_own(), _track((0.0, 200.0, 61.0), 14.0, SOUTH, 30.0, 10.0))
    assert not _step(snap).for_vehicle(1).in_conflict
    assert _step(snap, flags=LATCHED).for_vehicle(1).in_conflict


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, True, "0.2"])
def test_a_bad_clear_margin_is_refused(bad: object) -> None:
    with pytest.raises(ValueError, match="clear_margin"):
        AvoidanceParams(clear_margin=bad)  # type: ignore[arg-type]


def test_a_passed_intruder_releases_the_latch() -> None:
    # The same track 45 m to the east but behind the own-ship and receding: over.
    snap = Snapshot(_own(), _track((45.0, -150.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    assert _step(snap, flags=LATCHED).for_vehicle(1).flags == AvoidanceFlags()


def test_the_vertical_separation_built_does_not_release_the_latch() -> None:
    # The track is on a collision course horizontally but already 30 m below: clear, and held.
    snap = Snapshot(_own(), _track((10.0, 150.0, 20.0), 14.0, SOUTH, 30.0, 10.0))
    d = _step(snap, flags=LATCHED).for_vehicle(1)
    assert not d.in_conflict
    assert (d.flags.bound_h, d.flags.bound_v, d.flags.sense) == (1, 2, 1)


def test_a_track_that_drops_out_does_not_release_the_latch() -> None:
    # Nothing in sight (a missed scan): no evidence that the encounter is over.
    snap = Snapshot.of(_own())
    d = _step(snap, flags=LATCHED).for_vehicle(1)
    assert (d.flags.bound_h, d.flags.bound_v, d.flags.sense) == (1, 2, 1)
    off = _step(snap, replace(DEFAULT, latch_hold_margin=None), flags=LATCHED).for_vehicle(1)
    assert off.flags == AvoidanceFlags()


def test_a_held_bound_is_used_when_the_conflict_resumes() -> None:
    # Back in conflict (the track now 10 m to the east): the held bounds and sense are the ones
    # flown, whatever the table would choose afresh.
    snap = Snapshot(_own(), _track((10.0, 150.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    fresh = _step(snap).for_vehicle(1)
    for flags in (
        AvoidanceFlags(0, 0, 0, 1, 2, 1),
        AvoidanceFlags(0, 0, 0, 2, 1, -1),
    ):
        d = _step(snap, flags=flags).for_vehicle(1)
        assert d.in_conflict
        assert (d.flags.bound_h, d.flags.bound_v, d.flags.sense) == (
            flags.bound_h,
            flags.bound_v,
            flags.sense,
        )
    assert fresh.in_conflict


# ---------------------------------------------------------------- rule 12, the integrator hold
HELD_PITCH_RAD = 0.05
HELD_SPEED_MPS = 13.0


def _held_memory(snap: Snapshot, flags: AvoidanceFlags) -> FleetMemory:
    """The own-ship's memory: ``flags`` and integrators at the held pitch and speed."""
    return FleetMemory(
        snap.aircraft.ids,
        np.array([flags.as_tuple()]),
        np.array([[0.0, HELD_PITCH_RAD, HELD_SPEED_MPS]]),
    )


def _step_from(
    snap: Snapshot, flags: AvoidanceFlags, params: AvoidanceParams = DEFAULT
) -> FleetDecision:
    """One step from latched ``flags`` and integrators at the held pitch and speed."""
    _, fd = fleet_step(_held_memory(snap, flags), snap, params)
    own_memory = AircraftMemory(flags, 0.0, HELD_PITCH_RAD, HELD_SPEED_MPS)
    _, own = decide_own(own_memory, snap, 1, neighbours={}, params=params)
    assert own == fd.for_vehicle(1)
    return fd


def _descending_own() -> Traffic:
    # Noisy telemetry: a momentary descent of 4 degrees and a gust's 15 m/s.
    return Traffic.create([1], [[0.0, 0.0, 50.0]], [15.0], [NORTH], [math.radians(-4.0)])


def test_a_gap_in_the_conflict_keeps_the_integrators_while_the_choices_are_latched() -> None:
    # The track passes 45 m to the east: clear of R, the choices held by rule 9.
    snap = Snapshot(_descending_own(), _track((45.0, 150.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    d = _step_from(snap, LATCHED).for_vehicle(1)
    assert not d.in_conflict
    assert (d.flags.bound_h, d.flags.bound_v, d.flags.sense) == (1, 2, 1)
    assert (d.pitch_cmd_rad, d.speed_cmd_mps) == (HELD_PITCH_RAD, HELD_SPEED_MPS)
    assert d.velocity_setpoint_enu_mps[2] == pytest.approx(
        HELD_SPEED_MPS * math.sin(HELD_PITCH_RAD), rel=1e-12
    )
    # Off, the thesis: the integrators restart from the reported descent and speed.
    off = _step_from(snap, LATCHED, replace(DEFAULT, integrator_hold=False)).for_vehicle(1)
    assert off.flags == d.flags
    assert (off.pitch_cmd_rad, off.speed_cmd_mps) == pytest.approx((math.radians(-4.0), 15.0))


@pytest.mark.parametrize("hold", [True, False])
def test_the_conflict_resumes_from_the_held_integrators(hold: bool) -> None:
    # A gap tick (the track 45 m to the east), then back in conflict (10 m to the east): the
    # pitch integrates on from the held value; off, from the descent reported in the gap.
    params = replace(DEFAULT, integrator_hold=hold)
    gap = Snapshot(_descending_own(), _track((45.0, 150.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    memory, fd = fleet_step(_held_memory(gap, LATCHED), gap, params)
    assert not fd.in_conflict[0]
    back = Snapshot(_descending_own(), _track((10.0, 150.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    own_memory = memory.get(1)
    memory, fd = fleet_step(memory, back, params)
    d = fd.for_vehicle(1)
    assert d.in_conflict
    assert d.fpa_rate_radps > 0.0  # the latched climb
    start = HELD_PITCH_RAD if hold else math.radians(-4.0)
    assert d.pitch_cmd_rad == pytest.approx(start + d.fpa_rate_radps * DEFAULT.dt_s)
    assert decide_own(own_memory, back, 1, neighbours={}, params=params)[1] == d


def test_an_encounter_that_is_over_releases_the_integrators() -> None:
    # The track passed and recedes: the latch is released, and the integrators follow the report.
    snap = Snapshot(_descending_own(), _track((45.0, -150.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    d = _step_from(snap, LATCHED).for_vehicle(1)
    assert d.flags == AvoidanceFlags()
    assert (d.pitch_cmd_rad, d.speed_cmd_mps) == pytest.approx((math.radians(-4.0), 15.0))


# ----------------------------------------------------------------------- rule 10, the fleet
def test_no_slowdown_against_an_intruder_whose_path_crosses_the_own_position() -> None:
    # Head-on: the track flies through where the own-ship is; slowing would only make the cone
    # the full circle sooner.
    snap = Snapshot(_own(), _track((0.0, 200.0, 50.0), 14.0, SOUTH, 30.0, 10.0))
    off = _step(snap, replace(DEFAULT, path_speed_rule=False)).for_vehicle(1)
    assert off.in_conflict
    assert off.accel_mps2 < 0.0
    d = _step(snap).for_vehicle(1)
    assert d.in_conflict
    assert d.accel_mps2 == 0.0
    assert d.course_rate_radps == off.course_rate_radps
    assert d.speed_cmd_mps == 14.0


def test_slowing_to_let_a_crossing_intruder_pass_ahead_is_kept() -> None:
    # A track crossing ahead from the right (200 m at 45 deg, flying west): its path passes
    # 141 m north of the own-ship, so slowing down is a legitimate resolution.
    a = math.radians(45.0)
    snap = Snapshot(
        _own(), _track((200.0 * math.cos(a), 200.0 * math.sin(a), 50.0), 14.0, math.pi, 30.0, 10.0)
    )
    off = _step(snap, replace(DEFAULT, path_speed_rule=False)).for_vehicle(1)
    d = _step(snap).for_vehicle(1)
    assert d.in_conflict
    assert d.accel_mps2 < 0.0
    assert d.accel_mps2 == off.accel_mps2


# ---------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    "kw",
    [
        {"escape_rule": 1},
        {"path_speed_rule": "yes"},
        {"escape_fpa_rad": 0.0},
        {"escape_fpa_rad": 1.3},  # above max_abs_fpa_rad
        {"latch_hold_margin": -0.1},
        {"latch_hold_margin": True},
        {"latch_hold_margin": math.inf},
    ],
    ids=str,
)
def test_safeguard_parameters_reject_bad_values(kw: dict[str, object]) -> None:
    with pytest.raises(ValueError):  # noqa: PT011
        AvoidanceParams(**kw)  # type: ignore[arg-type]


def test_safeguard_parameters_from_a_table() -> None:
    p = AvoidanceParams.from_mapping(
        {"escape_rule": False, "latch_hold_margin": False, "path_speed_rule": False}
    )
    assert (p.escape_rule, p.latch_hold_margin, p.path_speed_rule) == (False, None, False)
    assert AvoidanceParams.from_mapping({"latch_hold_margin": 0.5}).latch_hold_margin == 0.5
    with pytest.raises(ValueError):  # noqa: PT011
        AvoidanceParams.from_mapping({"escape_rule": 1})
    off = AvoidanceParams.options_off()
    assert (off.escape_rule, off.latch_hold_margin, off.path_speed_rule) == (False, None, False)
