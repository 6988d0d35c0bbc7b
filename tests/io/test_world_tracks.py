"""How sensor tracks enter the core (swarm_ca.io.world rules 1, 3, 4, 5), open and closed loop.

Frames: ENU metres about ``ORIGIN``; tracks travel as WGS-84/MSL/NED like on the bus.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from sim import closed_loop
from sim.closed_loop import HeadOn
from sim.sensor import IDEAL, REALISTIC, Mount, SensorParams, SimulatedSensor
from swarm_ca.core import AvoidanceParams, FleetMemory, Snapshot, Traffic, fleet_step
from swarm_ca.io.messages import Encoder, Track, TrackReport, VehicleState
from swarm_ca.io.world import (
    TrackPolicy,
    TrackTable,
    aircraft_traffic,
    build_snapshot,
    track_traffic,
)

ORIGIN = closed_loop.ORIGIN  # the frame vehicle_state uses
T0_NS = 1_700_000_000_000_000_000
SENSOR_ID = 900
R0_M, VO0_M = 30.0, 10.0
MAX_AGE_S = 1.0
PARAMS = AvoidanceParams()
Vec = Sequence[float] | NDArray[np.float64]


def geodetic(pos_enu_m: Vec) -> tuple[float, float, float]:
    lat, lon, alt = ORIGIN.to_geodetic(np.array([pos_enu_m], dtype=np.float64))
    return float(lat[0]), float(lon[0]), float(alt[0])


def ned(vel_enu_mps: Vec) -> tuple[float, float, float]:
    return (float(vel_enu_mps[1]), float(vel_enu_mps[0]), -float(vel_enu_mps[2]))


def state(vehicle_id: int, pos_enu_m: Vec, vel_enu_mps: Vec, stamp_ns: int) -> VehicleState:
    return closed_loop.vehicle_state(pos_enu_m, vel_enu_mps, stamp_ns, vehicle_id=vehicle_id)


def track(
    track_id: int,
    pos_enu_m: Vec,
    vel_enu_mps: Vec = (0.0, 0.0, 0.0),
    *,
    t_valid_ns: int = T0_NS,
    sigmas: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    hint: int | None = None,
) -> Track:
    lat, lon, alt = geodetic(pos_enu_m)
    return Track(
        track_id=track_id,
        lat_deg=lat,
        lon_deg=lon,
        alt_msl_m=alt,
        vel_ned_mps=ned(vel_enu_mps),
        pos_sigma_h_m=sigmas[0],
        pos_sigma_v_m=sigmas[1],
        vel_sigma_h_mps=sigmas[2],
        vel_sigma_v_mps=sigmas[3],
        t_valid_ns=t_valid_ns,
        source="radar",
        vehicle_id_hint=hint,
    )


def report(*tracks: Track, sensor_id: int = SENSOR_ID) -> TrackReport:
    return Encoder(sender_id=sensor_id, session=1).stamp(
        TrackReport(sensor_id=sensor_id, stamp_ns=T0_NS, tracks=tracks)
    )


def tracks_in(
    reports: Sequence[TrackReport],
    *,
    aircraft: Traffic | None = None,
    now_ns: int = T0_NS,
    policy: TrackPolicy | None = None,
) -> tuple[Traffic, TrackTable]:
    return track_traffic(
        reports,
        aircraft=Traffic.empty() if aircraft is None else aircraft,
        now_ns=now_ns,
        origin=ORIGIN,
        max_age_s=MAX_AGE_S,
        r_lat_m=R0_M,
        vo_m=VO0_M,
        policy=TrackPolicy() if policy is None else policy,
    )


def volume(
    sigmas: tuple[float, float, float, float], age_s: float, k_sigma: float = 2.0
) -> tuple[float, float]:
    """(R, VO) the world gives one track of these sigmas at this age."""
    t = track(1, (100.0, 200.0, 50.0), t_valid_ns=T0_NS - round(age_s * 1e9), sigmas=sigmas)
    traffic, _ = tracks_in([report(t)], policy=TrackPolicy(k_sigma=k_sigma))
    assert traffic.r_lat_m is not None
    assert traffic.vo_m is not None
    return float(traffic.r_lat_m[0]), float(traffic.vo_m[0])


# ------------------------------------------------------------------- rule 3: protected volume
@pytest.mark.parametrize(
    ("sigmas", "age_s", "k_sigma", "expected"),
    [
        ((0.0, 0.0, 0.0, 0.0), 0.0, 2.0, (30.0, 10.0)),
        ((0.0, 0.0, 0.0, 0.0), 0.9, 2.0, (30.0, 10.0)),
        ((5.0, 0.0, 0.0, 0.0), 0.0, 2.0, (40.0, 10.0)),
        # sqrt(3^2 + (8 * 0.5)^2) = 5 and sqrt(6^2 + (16 * 0.5)^2) = 10.
        ((3.0, 6.0, 8.0, 16.0), 0.5, 2.0, (40.0, 30.0)),
        ((3.0, 6.0, 8.0, 16.0), 0.5, 3.0, (45.0, 40.0)),
        ((3.0, 6.0, 8.0, 16.0), 0.5, 0.0, (30.0, 10.0)),
        # Velocity uncertainty alone grows with age: 2 * 2 m/s * 0.75 s and 2 * 1 m/s * 0.75 s.
        ((0.0, 0.0, 2.0, 1.0), 0.75, 2.0, (33.0, 11.5)),
    ],
)
def test_protected_volume_grows_with_uncertainty_and_age(
    sigmas: tuple[float, float, float, float],
    age_s: float,
    k_sigma: float,
    expected: tuple[float, float],
) -> None:
    assert volume(sigmas, age_s, k_sigma) == pytest.approx(expected, abs=1e-9)


sigma = st.floats(min_value=0.0, max_value=200.0)
increment = st.floats(min_value=0.0, max_value=50.0)
age = st.floats(min_value=0.0, max_value=MAX_AGE_S / 2.0)


@settings(max_examples=100, deadline=None)
@given(
    base=st.tuples(sigma, sigma, sigma, sigma),
    more=st.tuples(increment, increment, increment, increment),
    age_s=age,
    more_age_s=age,
)
def test_protected_volume_is_monotone_in_every_sigma_and_in_age(
    base: tuple[float, float, float, float],
    more: tuple[float, float, float, float],
    age_s: float,
    more_age_s: float,
) -> None:
    r, vo = volume(base, age_s)
    assert r >= R0_M
    assert vo >= VO0_M
    bigger = (base[0] + more[0], base[1] + more[1], base[2] + more[2], base[3] + more[3])
    r_more, vo_more = volume(bigger, age_s + more_age_s)
    # Ages are carried as integer ns: allow the rounding of one ns of velocity uncertainty.
    assert r_more >= r - 1e-6
    assert vo_more >= vo - 1e-6


@dataclass(frozen=True, slots=True)
class Coverage:
    horizontal: float
    vertical: float
    both: float
    samples: int
    independent: int


@functools.cache
def coverage(k_sigma: float) -> Coverage:
    """How often the widening covers the track's true error, realistic sensor, 10 Hz ticks.

    At every decision tick the latest released scan is propagated to the tick (rule 1); its
    horizontal error must not exceed ``R - R0`` and its vertical error ``VO - VO0`` for the
    truth's own R0 x VO0 cylinder to lie inside the widened one about the track.
    """
    params = replace(REALISTIC, p_detect=1.0, false_tracks_per_scan=0.0)
    params = replace(params, fov_az_half_deg=180.0, fov_el_half_deg=90.0)
    n = 60
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    pos0 = np.column_stack((400 * np.cos(a), 400 * np.sin(a), np.full(n, 60.0)))
    vel = np.column_stack((-14 * np.cos(a), -14 * np.sin(a), np.linspace(-2, 2, n)))
    ids = np.arange(1, n + 1)
    sensor = SimulatedSensor(
        params,
        encoder=Encoder(sender_id=SENSOR_ID, session=1),
        origin=ORIGIN,
        rng=np.random.default_rng(2024),
        start_ns=T0_NS,
        mount=Mount.ground((0.0, 0.0, 0.0), boresight_az_deg=0.0),
    )
    latest: TrackReport | None = None
    policy = TrackPolicy(k_sigma=k_sigma)
    ok_h, ok_v = [], []
    scans_used: set[int] = set()
    for tick in range(200):
        now = T0_NS + tick * 100_000_000
        while sensor.next_scan_ns <= now:
            t = sensor.next_scan_ns
            dt_s = (t - T0_NS) * 1e-9
            sensor.scan(t, target_ids=ids, pos_enu_m=pos0 + vel * dt_s, vel_enu_mps=vel)
        for release in sensor.poll(now):
            latest = release.report
        if latest is None:
            continue
        scans_used.add(latest.stamp_ns)
        traffic, table = tracks_in([latest], now_ns=now, policy=policy)
        truth_ids = np.array([table.source(int(i))[1] for i in traffic.ids])
        truth = pos0[truth_ids - 1] + vel[truth_ids - 1] * ((now - T0_NS) * 1e-9)
        err = traffic.pos_enu_m - truth
        assert traffic.r_lat_m is not None
        assert traffic.vo_m is not None
        ok_h.append(np.hypot(err[:, 0], err[:, 1]) <= traffic.r_lat_m - R0_M)
        ok_v.append(np.abs(err[:, 2]) <= traffic.vo_m - VO0_M)
    h, v = np.concatenate(ok_h), np.concatenate(ok_v)
    return Coverage(
        float(h.mean()), float(v.mean()), float((h & v).mean()), h.size, len(scans_used) * n
    )


def test_widened_volume_covers_the_truth_as_often_as_its_gaussian_quantiles_say() -> None:
    """With k = 2 a vertical (1-D) error is covered 95.4 % of the time, a horizontal one 86.5 %.

    The horizontal sigma is per axis (the sensor draws east and north errors independently, as
    a circular error), so the horizontal error is Rayleigh: P(|e| <= k s) = 1 - exp(-k^2/2),
    0.865 for k = 2, and 95 % needs k = sqrt(-2 ln 0.05) = 2.45. Both together (independent):
    0.825. Tolerance: 5 binomial standard errors over the *independent* samples (one per
    target and scan; the 2-3 ticks that reuse one scan are not independent).
    """
    cov = coverage(2.0)

    def tol(p: float) -> float:
        return 5.0 * math.sqrt(p * (1.0 - p) / cov.independent)

    p_v = math.erf(2.0 / math.sqrt(2.0))
    p_h = 1.0 - math.exp(-2.0)
    assert cov.vertical == pytest.approx(p_v, abs=tol(p_v))
    assert cov.vertical >= 0.95 - tol(0.95)
    assert cov.horizontal == pytest.approx(p_h, abs=tol(p_h))
    assert cov.both == pytest.approx(p_h * p_v, abs=tol(p_h * p_v))
    k95 = math.sqrt(-2.0 * math.log(0.05))
    assert coverage(k95).horizontal == pytest.approx(0.95, abs=tol(0.95))


# ------------------------------------------------------------------------------ rule 1: age
def test_stale_tracks_are_dropped_and_fresh_ones_propagated_by_their_age() -> None:
    pos, vel = (100.0, -200.0, 40.0), (3.0, -14.0, 1.0)
    ages_s = {1: 0.0, 2: 0.4, 3: MAX_AGE_S, 4: MAX_AGE_S + 0.001, 5: 5.0}
    tracks = [track(i, pos, vel, t_valid_ns=T0_NS - round(a * 1e9)) for i, a in ages_s.items()]
    traffic, table = tracks_in([report(*tracks)])
    assert table.track_ids == (1, 2, 3)
    expected = np.array([np.add(pos, np.multiply(vel, ages_s[i])) for i in (1, 2, 3)])
    assert np.abs(traffic.pos_enu_m - expected).max() < 1e-6
    assert traffic.speed_mps == pytest.approx([math.hypot(*vel)] * 3)
    # A stale aircraft state is dropped from the snapshot in the same way.
    states = {
        1: state(1, (0, 0, 50), (0, 14, 0), T0_NS - 500_000_000),
        2: state(2, (900, 0, 50), (0, 14, 0), T0_NS - 1_500_000_000),
    }
    snap, _ = build_snapshot(
        states,
        {},
        now_ns=T0_NS,
        origin=ORIGIN,
        max_age_s=MAX_AGE_S,
        r_lat_m=R0_M,
        vo_m=VO0_M,
        policy=TrackPolicy(),
    )
    assert snap.aircraft.ids.tolist() == [1]
    assert snap.aircraft.pos_enu_m[0] == pytest.approx([0.0, 7.0, 50.0], abs=1e-6)


# --------------------------------------------------------------------- rule 4: suppression
def fleet(*rows: tuple[int, Vec, Vec]) -> Traffic:
    return aircraft_traffic(
        [state(i, p, v, T0_NS) for i, p, v in rows], now_ns=T0_NS, origin=ORIGIN
    )


AIRCRAFT = fleet((1, (0.0, 0.0, 50.0), (0.0, 14.0, 0.0)), (2, (800.0, 0.0, 50.0), (14, 0, 0)))


def test_an_own_echo_named_by_its_hint_is_suppressed_wherever_it_is() -> None:
    echo = track(1, (300.0, 300.0, 90.0), (5.0, 5.0, 0.0), hint=1)  # far from aircraft 1
    stranger = track(2, (300.0, -300.0, 90.0), (5.0, 5.0, 0.0), hint=77)  # not a fleet id
    plain = track(3, (-300.0, 0.0, 50.0), (14.0, 0.0, 0.0))
    traffic, table = tracks_in([report(echo, stranger, plain)], aircraft=AIRCRAFT)
    assert table.suppressed == 1
    assert table.track_ids == (2, 3)
    # Rule 5: dense core ids map back to (sensor, track).
    assert traffic.ids.tolist() == [1, 2]
    assert [table.source(i) for i in (1, 2)] == [(SENSOR_ID, 2), (SENSOR_ID, 3)]


@pytest.mark.parametrize(
    ("offset_enu_m", "dvel_enu_mps", "suppressed"),
    [
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True),
        ((30.0, 20.0, 10.0), (3.0, -2.0, 1.0), True),  # 37.4 m, 3.7 m/s: inside both gates
        ((0.0, 45.0, 0.0), (0.0, 4.5, 0.0), True),
        ((0.0, 55.0, 0.0), (0.0, 0.0, 0.0), False),  # outside the position gate
        ((30.0, 30.0, 30.0), (0.0, 0.0, 0.0), False),  # 52 m in 3-D
        ((0.0, 0.0, 0.0), (0.0, 5.5, 0.0), False),  # outside the velocity gate
        ((5.0, 0.0, 0.0), (-4.0, 4.0, 0.0), False),  # 5.7 m/s
    ],
)
def test_a_duplicate_of_a_fleet_aircraft_is_suppressed_only_within_both_gates(
    offset_enu_m: Vec, dvel_enu_mps: Vec, suppressed: bool
) -> None:
    pos = np.add((0.0, 0.0, 50.0), offset_enu_m)
    vel = np.add((0.0, 14.0, 0.0), dvel_enu_mps)
    traffic, table = tracks_in([report(track(5, pos, vel))], aircraft=AIRCRAFT)
    assert table.suppressed == int(suppressed)
    assert len(traffic) == int(not suppressed)


def test_a_hint_naming_an_aircraft_missing_from_the_snapshot_keeps_the_track() -> None:
    # Aircraft 2's state is stale, so it is not in the snapshot: the sensor's track of it is the
    # only picture of it and must be kept.
    states = {
        1: state(1, (0, 0, 50), (0, 14, 0), T0_NS),
        2: state(2, (200, 0, 50), (0, 14, 0), T0_NS - 3_000_000_000),
    }
    seen = report(track(9, (200.0, 42.0, 50.0), (0.0, 14.0, 0.0), hint=2))
    snap, table = build_snapshot(
        states,
        {SENSOR_ID: seen},
        now_ns=T0_NS,
        origin=ORIGIN,
        max_age_s=MAX_AGE_S,
        r_lat_m=R0_M,
        vo_m=VO0_M,
        policy=TrackPolicy(),
    )
    assert snap.aircraft.ids.tolist() == [1]
    assert len(snap.tracks) == 1
    assert table.suppressed == 0


# ------------------------------------------------------------- coordination excludes tracks
def test_a_track_in_conflict_with_two_aircraft_does_not_couple_their_vertical_senses() -> None:
    """Two aircraft converge on one hovering, uncertain track from opposite sides.

    They are 700 m apart (beyond the pruning radius), so only the track could link them. Each
    one alone against the track climbs; with both, both still climb on every tick (the track
    takes no part in coordination), whereas the same intruder as fleet aircraft 3 joins them
    into one cluster and aircraft 2 flips to descend.
    """
    # sigma_h 15 and sigma_v 5 widen the track to R 60 m, VO 20 m (rule 3).
    hover = report(track(4, (0.0, 0.0, 50.0), sigmas=(15.0, 5.0, 0.0, 0.0)))
    pos = {1: np.array([-350.0, 0.0, 50.0]), 2: np.array([350.0, 0.0, 50.0])}
    vel = {1: np.array([14.0, 0.0, 0.0]), 2: np.array([-14.0, 0.0, 0.0])}

    def senses(ids: Sequence[int], ticks: int) -> list[list[int]]:
        memory = FleetMemory.empty()
        out = []
        for k in range(ticks):
            now = T0_NS + k * 100_000_000
            states = {i: state(i, pos[i] + vel[i] * k * 0.1, vel[i], now) for i in ids}
            snap, _ = build_snapshot(
                states,
                {SENSOR_ID: report(msgspec.structs.replace(hover.tracks[0], t_valid_ns=now))},
                now_ns=now,
                origin=ORIGIN,
                max_age_s=MAX_AGE_S,
                r_lat_m=R0_M,
                vo_m=VO0_M,
                policy=TrackPolicy(),
            )
            assert snap.tracks.r_lat_m is not None
            assert snap.tracks.r_lat_m[0] == pytest.approx(60.0)
            memory, dec = fleet_step(memory, snap, PARAMS)
            assert dec.in_conflict.all()
            # Each aircraft lists only the track (kind 1), never the other aircraft.
            assert sorted(
                zip(dec.partner_owner.tolist(), dec.partner_kind.tolist(), strict=True)
            ) == [(i, 1) for i in range(len(ids))]
            out.append(dec.flags[:, 5].tolist())
        return out

    assert senses([1], 5) == [[1]] * 5
    assert senses([2], 5) == [[1]] * 5
    assert senses([1, 2], 5) == [[1, 1]] * 5

    # Control: the same intruder as a cooperative aircraft couples them.
    ac = Traffic.create(
        [1, 2, 3],
        [pos[1], pos[2], np.array([0.0, 0.0, 50.0])],
        [14.0, 14.0, 0.0],
        [0.0, math.pi, 0.0],
        r_lat_m=[R0_M, R0_M, 60.0],
        vo_m=[VO0_M, VO0_M, 20.0],
    )
    _, dec = fleet_step(FleetMemory.empty(), Snapshot.of(ac), PARAMS)
    assert dec.flags[:2, 5].tolist() == [1, -1]


# ------------------------------------------------------------------------------ closed loop
@functools.cache
def fly_head_on(
    seed: int, sensor: SensorParams, *, k_sigma: float, params: AvoidanceParams = PARAMS
) -> HeadOn:
    """``sim.closed_loop``'s head-on through the world layer, cached per argument set."""
    return closed_loop.fly_head_on(seed, sensor, k_sigma=k_sigma, params=params)


SEEDS = range(8)
EXACT_LATE = closed_loop.LATE_ONLY


THESIS_EDGE = replace(PARAMS, clear_margin=None)
"""Without the clear margin (rule 11): the conflict ends at the cone's edge, as in the thesis."""

THESIS_EDGE_RESTART = replace(THESIS_EDGE, integrator_hold=False)
"""... and without the integrator hold (rule 12): each gap restarts pitch and speed, as in the
thesis."""


def test_closed_loop_perfect_track_keeps_the_clear_margin() -> None:
    """The core steers to the cone's edge; rule 11 makes that the grown cone's, (1 + m) R."""
    edge = fly_head_on(0, IDEAL, k_sigma=2.0, params=THESIS_EDGE)
    assert not edge.separation_lost
    assert edge.min_horizontal_m == pytest.approx(R0_M, abs=1.0)  # no margin at all
    e = fly_head_on(0, IDEAL, k_sigma=2.0)
    assert PARAMS.clear_margin is not None
    assert e.min_horizontal_m == pytest.approx((1.0 + PARAMS.clear_margin) * R0_M, abs=1.5)


def test_closed_loop_late_exact_track_is_propagated_to_the_decision_time() -> None:
    """0.3 s latency and 4 Hz scans cost nothing when the track is exact (rule 1)."""
    late = fly_head_on(0, EXACT_LATE, k_sigma=2.0)
    ideal = fly_head_on(0, IDEAL, k_sigma=2.0)
    assert not late.separation_lost
    assert late.min_horizontal_m == pytest.approx(ideal.min_horizontal_m, abs=0.5)
    assert late.suppressed_echoes > 0


@pytest.mark.parametrize(
    ("params", "fewer_losses"), [(THESIS_EDGE_RESTART, True), (THESIS_EDGE, False)]
)
def test_closed_loop_widening_is_what_keeps_separation_against_a_noisy_track(
    params: AvoidanceParams, fewer_losses: bool
) -> None:
    """Without rule 3 (k = 0) the same noisy encounters lose separation more often.

    Measured as the thesis flies them, at the cone's edge (no clear margin, whose miss is R
    alone) and with the Kestrel integrators restarted in every gap of the conflict: the margin
    of rule 11 and the integrator hold of rule 12 would hide what the widening does (with rule
    12 and k = 0, none of 40 seeds lost separation, vertically kept; without it 4 of 40). With
    rule 12 the widening still buys the lateral miss.
    """
    widened = [fly_head_on(s, REALISTIC, k_sigma=2.0, params=params) for s in SEEDS]
    bare = [fly_head_on(s, REALISTIC, k_sigma=0.0, params=params) for s in SEEDS]
    if fewer_losses:
        lost_widened = sum(e.separation_lost for e in widened)
        lost_bare = sum(e.separation_lost for e in bare)
        assert lost_widened < lost_bare
    assert np.median([e.min_horizontal_m for e in widened]) > np.median(
        [e.min_horizontal_m for e in bare]
    )


def test_closed_loop_realistic_track_keeps_separation_in_every_encounter() -> None:
    """Separation kept against a noisy, late intruder in every one of the encounters.

    The core's safeguards for uncertain tracks (``swarm_ca.core.fleet`` rules 8-10) are what
    does it: without them seed 2 loses separation (below).
    """
    runs = [fly_head_on(s, REALISTIC, k_sigma=2.0) for s in SEEDS]
    assert not any(e.separation_lost for e in runs), [round(e.min_horizontal_m, 1) for e in runs]
    assert min(e.min_horizontal_m for e in runs) > R0_M


WITHOUT_SAFEGUARDS = replace(
    PARAMS, escape_rule=False, latch_hold_margin=None, path_speed_rule=False, clear_margin=None
)


def test_closed_loop_without_the_safeguards_seed_2_loses_separation() -> None:
    """Without the safeguards (the thesis's behaviour) the same encounter loses separation.

    Inside the widened volume nothing is commanded, every gap in the conflict re-chooses the
    bound and the sense from noisy rates, and the own-ship slows down (figures over many seeds:
    ``benchmarks/study_noisy_tracks.py``).
    """
    assert fly_head_on(2, REALISTIC, k_sigma=2.0, params=WITHOUT_SAFEGUARDS).separation_lost
    assert not fly_head_on(2, REALISTIC, k_sigma=2.0).separation_lost


@settings(max_examples=24, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(min_value=len(SEEDS), max_value=2**32 - 1))
def test_closed_loop_realistic_track_keeps_separation_whatever_the_seed(seed: int) -> None:
    """A seeded property over more sensor seeds (derandomized: the same seeds on every run)."""
    e = fly_head_on(seed, REALISTIC, k_sigma=2.0)
    assert not e.separation_lost, (seed, round(e.min_horizontal_m, 1), round(e.min_slant_m, 1))
