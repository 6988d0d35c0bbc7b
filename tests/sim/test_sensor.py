"""The simulated sensor: what it sees, its noise, latency, ids and reports (ENU m, ns).

Statistical checks use fixed seeds and tolerances of several standard errors, so they state what
the model must satisfy rather than what one seed happened to give.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import replace
from typing import TypedDict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike

from sim.sensor import (
    CLUTTER_FIRST_TRACK_ID,
    IDEAL,
    PRESETS,
    REALISTIC,
    Mount,
    SensorParams,
    SimulatedSensor,
    in_view,
    observe,
    preset,
)
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Encoder, TrackReport, decode
from swarm_ca.io.world import Origin

ORIGIN = Origin(39.78, -84.08, 300.0)
T0_NS = 1_700_000_000_000_000_000
SENSOR_ID = 900
OMNI = Mount.ground((0.0, 0.0, 0.0), boresight_az_deg=0.0)


def sensor(
    params: SensorParams,
    *,
    seed: int = 0,
    mount: Mount | None = OMNI,
    cooperative_ids: Collection[int] = (),
) -> SimulatedSensor:
    return SimulatedSensor(
        params,
        encoder=Encoder(sender_id=SENSOR_ID, session=1),
        origin=ORIGIN,
        rng=np.random.default_rng(seed),
        start_ns=T0_NS,
        mount=mount,
        cooperative_ids=cooperative_ids,
    )


class ScanTruth(TypedDict):
    """The truth arguments of :meth:`SimulatedSensor.scan`."""

    target_ids: ArrayLike
    pos_enu_m: ArrayLike
    vel_enu_mps: ArrayLike


def ring(n: int, *, radius_m: float = 300.0, alt_m: float = 50.0) -> np.ndarray:
    """Positions of n targets on a horizontal circle about the origin (ENU m)."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack((radius_m * np.cos(a), radius_m * np.sin(a), np.full(n, alt_m)))


def decoded_enu(report: TrackReport) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (ENU) of a report's tracks, through the geodesy."""
    t = report.tracks
    pos = ORIGIN.to_enu(
        np.array([x.lat_deg for x in t]),
        np.array([x.lon_deg for x in t]),
        np.array([x.alt_msl_m for x in t]),
    )
    ned = np.array([x.vel_ned_mps for x in t])
    return pos, np.column_stack((ned[:, 1], ned[:, 0], -ned[:, 2]))


# ----------------------------------------------------------------------------------- params
def test_presets_are_named_and_documented_values() -> None:
    assert preset("ideal") is IDEAL
    assert preset("realistic") is REALISTIC
    assert set(PRESETS) == {"ideal", "realistic"}
    ideal_noise = (
        IDEAL.pos_sigma_h_m,
        IDEAL.pos_sigma_v_m,
        IDEAL.vel_sigma_h_mps,
        IDEAL.vel_sigma_v_mps,
    )
    assert ideal_noise == (0.0, 0.0, 0.0, 0.0)
    assert (IDEAL.p_detect, IDEAL.latency_s, IDEAL.false_tracks_per_scan) == (1.0, 0.0, 0.0)
    assert (IDEAL.fov_az_half_deg, IDEAL.fov_el_half_deg) == (180.0, 90.0)
    assert REALISTIC.latency_s == pytest.approx(0.3)
    assert 0.0 < REALISTIC.p_detect < 1.0
    assert REALISTIC.pos_sigma_v_m > REALISTIC.pos_sigma_h_m > 0.0
    with pytest.raises(ValueError, match="unknown sensor preset 'radar'"):
        preset("radar")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("range_m", 0.0, r"range_m must be in \(0.0, inf\]"),
        ("range_m", math.inf, "range_m must be a finite number"),
        ("fov_az_half_deg", 181.0, r"fov_az_half_deg must be in \(0.0, 180.0\]"),
        ("fov_el_half_deg", 0.0, r"fov_el_half_deg must be in \(0.0, 90.0\]"),
        ("fov_el_half_deg", 91.0, r"fov_el_half_deg must be in \(0.0, 90.0\]"),
        ("pos_sigma_h_m", -1.0, r"pos_sigma_h_m must be in \[0.0, 10000.0\]"),
        ("vel_sigma_v_mps", math.nan, "vel_sigma_v_mps must be a finite number"),
        ("p_detect", 1.5, r"p_detect must be in \[0.0, 1.0\]"),
        ("latency_s", -0.1, r"latency_s must be in \[0.0, inf\]"),
        ("scan_rate_hz", 0.0, r"scan_rate_hz must be in \(0.0, inf\]"),
        ("false_tracks_per_scan", -1.0, r"false_tracks_per_scan must be in \[0.0, inf\]"),
        ("p_detect", True, "p_detect must be a finite number, got True"),
    ],
)
def test_invalid_parameters_are_rejected_with_the_field_named(
    field: str, value: float, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        replace(REALISTIC, **{field: value})


def test_mounts() -> None:
    m = Mount.on_platform((1.0, 2.0, 3.0), (10.0, 0.0, 10.0))
    assert (m.boresight_az_deg, m.boresight_el_deg) == pytest.approx((90.0, 45.0))
    with pytest.raises(ValueError, match="non-zero velocity"):
        Mount.on_platform((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="boresight_el_deg"):
        Mount.ground((0.0, 0.0, 0.0), boresight_az_deg=0.0, boresight_el_deg=95.0)


# ----------------------------------------------------------------------------- field of view
def expected_visible(
    params: SensorParams, mount: Mount, pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Visibility written independently (yaw then pitch rotation matrices), and the margin.

    The margin is the smallest distance (in degrees or metres) to an edge, so that the property
    below can skip targets that sit on an edge to floating-point precision.
    """
    az = math.radians(mount.boresight_az_deg)
    el = math.radians(mount.boresight_el_deg)
    # ENU -> frame with x along the boresight's bearing: yaw by (90 deg - bearing) about up.
    yaw = math.pi / 2.0 - az
    rz = np.array(
        [[math.cos(yaw), math.sin(yaw), 0.0], [-math.sin(yaw), math.cos(yaw), 0.0], [0, 0, 1]]
    )
    ry = np.array([[math.cos(el), 0.0, math.sin(el)], [0, 1, 0], [-math.sin(el), 0, math.cos(el)]])
    los = pos - np.array(mount.pos_enu_m)
    b = los @ (ry @ rz).T
    off_az = np.degrees(np.arctan2(-b[:, 1], b[:, 0]))  # y here points left
    rng = np.linalg.norm(los, axis=1)
    off_el = np.degrees(np.arcsin(np.clip(b[:, 2] / np.maximum(rng, 1e-12), -1.0, 1.0)))
    margin = np.minimum.reduce(
        [
            np.abs(np.abs(off_az) - params.fov_az_half_deg),
            np.abs(np.abs(off_el) - params.fov_el_half_deg),
            np.abs(rng - params.range_m),
        ]
    )
    visible = (
        (np.abs(off_az) <= params.fov_az_half_deg)
        & (np.abs(off_el) <= params.fov_el_half_deg)
        & (rng <= params.range_m)
    )
    return visible, margin


coordinate = st.floats(min_value=-1500.0, max_value=1500.0)


@settings(max_examples=150, deadline=None)
@given(
    az=st.floats(min_value=-180.0, max_value=360.0),
    el=st.floats(min_value=-60.0, max_value=60.0),
    az_half=st.floats(min_value=1.0, max_value=180.0),
    el_half=st.floats(min_value=1.0, max_value=90.0),
    range_m=st.floats(min_value=50.0, max_value=1500.0),
    targets=st.lists(st.tuples(coordinate, coordinate, coordinate), min_size=1, max_size=12),
    seed=st.integers(min_value=0, max_value=2**32 - 1),
)
def test_exactly_the_targets_within_range_and_field_of_view_are_reported(
    az: float,
    el: float,
    az_half: float,
    el_half: float,
    range_m: float,
    targets: list[tuple[float, float, float]],
    seed: int,
) -> None:
    params = replace(
        IDEAL, range_m=range_m, fov_az_half_deg=az_half, fov_el_half_deg=el_half, p_detect=1.0
    )
    mount = Mount.ground((10.0, -20.0, 5.0), boresight_az_deg=az, boresight_el_deg=el)
    pos = np.array(targets)
    visible, margin = expected_visible(params, mount, pos)
    clear = margin > 1e-6
    obs = observe(
        params,
        mount=mount,
        t_ns=T0_NS,
        target_ids=np.arange(1, pos.shape[0] + 1),
        pos_enu_m=pos,
        vel_enu_mps=np.zeros_like(pos),
        origin=ORIGIN,
        rng=np.random.default_rng(seed),
    )
    reported = np.isin(np.arange(1, pos.shape[0] + 1), obs.target_ids)
    assert np.array_equal(reported[clear], visible[clear])
    assert np.array_equal(in_view(params, mount, pos)[clear], visible[clear])


def at_bearing(bearing_deg: float, range_m: float) -> tuple[float, float, float]:
    """A level target at a true bearing (clockwise from north) from the ENU origin."""
    b = math.radians(bearing_deg)
    return (range_m * math.sin(b), range_m * math.cos(b), 0.0)


def east_at_elevation(elevation_deg: float, range_m: float) -> tuple[float, float, float]:
    """A target due east of the ENU origin at an elevation."""
    e = math.radians(elevation_deg)
    return (range_m * math.cos(e), 0.0, range_m * math.sin(e))


NORTH = Mount.ground((0, 0, 0), boresight_az_deg=0.0)
EAST_UP_30 = Mount.ground((0, 0, 0), boresight_az_deg=90.0, boresight_el_deg=30.0)
CLIMBING_EAST = Mount.on_platform((0, 0, 0), (10.0, 0.0, 10.0 * math.tan(math.radians(20.0))))


@pytest.mark.parametrize(
    ("mount", "target", "visible"),
    [
        # Boresight north, 60 deg either side: bearings 59 in, 61 out; behind out.
        (NORTH, at_bearing(59.0, 500.0), True),
        (NORTH, at_bearing(-61.0, 500.0), False),
        (NORTH, at_bearing(180.0, 100.0), False),
        # Tilted up 30 deg, 40 either side: elevations 69 in, 71 out, -9 in, -11 out.
        (EAST_UP_30, east_at_elevation(69.0, 100.0), True),
        (EAST_UP_30, east_at_elevation(71.0, 100.0), False),
        (EAST_UP_30, east_at_elevation(-9.0, 100.0), True),
        (EAST_UP_30, east_at_elevation(-11.0, 100.0), False),
        # Range 1000 m: 999 in, 1001 out.
        (NORTH, at_bearing(0.0, 999.0), True),
        (NORTH, at_bearing(0.0, 1001.0), False),
        # On a platform flying east and climbing 20 deg: 25 deg up ahead in, behind out.
        (CLIMBING_EAST, east_at_elevation(25.0, 300.0), True),
        (CLIMBING_EAST, east_at_elevation(65.0, 300.0), False),
        (CLIMBING_EAST, at_bearing(270.0, 300.0), False),
    ],
)
def test_field_of_view_edges(
    mount: Mount, target: tuple[float, float, float], visible: bool
) -> None:
    params = replace(REALISTIC, p_detect=1.0, false_tracks_per_scan=0.0)
    assert bool(in_view(params, mount, np.array([target]))[0]) is visible
    obs = observe(
        params,
        mount=mount,
        t_ns=T0_NS,
        target_ids=[5],
        pos_enu_m=[target],
        vel_enu_mps=[(0.0, 0.0, 0.0)],
        origin=ORIGIN,
        rng=np.random.default_rng(1),
    )
    assert len(obs.tracks) == int(visible)


def test_omnidirectional_sees_all_round_and_overhead() -> None:
    pos = np.vstack((ring(36), [[0.0, 0.0, 500.0], [0.0, 0.0, -500.0], [0.0, 0.0, 0.0]]))
    assert in_view(IDEAL, OMNI, pos).all()


# --------------------------------------------------------------------------- detection, noise
def test_detection_rate_matches_p_detect_within_binomial_tolerance() -> None:
    p = 0.7
    params = replace(IDEAL, p_detect=p, fov_az_half_deg=90.0)
    pos = ring(100)  # half of them behind the sensor (north boresight, +-90 deg)
    ahead = pos[:, 1] > 1.0
    s = sensor(params, seed=11)
    detected = np.zeros(100, dtype=np.int64)
    n_scans = 100
    for k in range(n_scans):
        t = s.next_scan_ns
        obs = s.scan(t, target_ids=np.arange(1, 101), pos_enu_m=pos, vel_enu_mps=np.zeros((100, 3)))
        detected[obs.target_ids - 1] += 1
        assert k == 0 or t == T0_NS + k * params.scan_period_ns
    assert detected[~ahead & (np.abs(pos[:, 1]) > 1.0)].sum() == 0
    trials = int(ahead.sum()) * n_scans
    rate = detected[ahead].sum() / trials
    # 5 standard errors of a binomial proportion: a correct model fails this once in ~3.5e6.
    assert abs(rate - p) <= 5.0 * math.sqrt(p * (1.0 - p) / trials)


def test_noise_is_zero_mean_with_the_configured_sigmas_and_reported_as_uncertainty() -> None:
    params = replace(REALISTIC, p_detect=1.0, false_tracks_per_scan=0.0, fov_az_half_deg=180.0)
    params = replace(params, fov_el_half_deg=90.0)
    n_targets, n_scans = 100, 100
    pos = ring(n_targets)
    vel = np.tile([3.0, -14.0, 0.5], (n_targets, 1))
    s = sensor(params, seed=5, mount=OMNI)
    err_pos, err_vel = [], []
    for _ in range(n_scans):
        t = s.next_scan_ns
        obs = s.scan(t, target_ids=np.arange(1, n_targets + 1), pos_enu_m=pos, vel_enu_mps=vel)
        report = TrackReport(sensor_id=SENSOR_ID, stamp_ns=t, tracks=obs.tracks)
        p, v = decoded_enu(report)
        order = obs.target_ids - 1
        err_pos.append(p - pos[order])
        err_vel.append(v - vel[order])
        for tr in obs.tracks:
            sig = (tr.pos_sigma_h_m, tr.pos_sigma_v_m, tr.vel_sigma_h_mps, tr.vel_sigma_v_mps)
            assert sig == (5.0, 8.0, 1.0, 1.0)
    ep, ev = np.concatenate(err_pos), np.concatenate(err_vel)
    n = ep.shape[0]
    assert n == n_targets * n_scans
    for errors, sigmas in (
        (ep, (params.pos_sigma_h_m, params.pos_sigma_h_m, params.pos_sigma_v_m)),
        (ev, (params.vel_sigma_h_mps, params.vel_sigma_h_mps, params.vel_sigma_v_mps)),
    ):
        for axis, sigma in enumerate(sigmas):
            # Mean: 5 standard errors sigma/sqrt(n); standard deviation: 5 x sigma/sqrt(2n).
            assert abs(errors[:, axis].mean()) <= 5.0 * sigma / math.sqrt(n)
            assert errors[:, axis].std() == pytest.approx(sigma, rel=5.0 / math.sqrt(2.0 * n))
    # The axes are independent: east/north correlation within 5/sqrt(n).
    assert abs(np.corrcoef(ep[:, 0], ep[:, 1])[0, 1]) <= 5.0 / math.sqrt(n)


def test_ideal_preset_reports_the_truth_to_geodesy_precision() -> None:
    pos = np.vstack((ring(8, radius_m=2500.0, alt_m=120.0), [[-7000.0, 4000.0, 900.0]]))
    vel = np.column_stack((np.linspace(-20, 20, 9), np.linspace(15, -15, 9), np.linspace(-2, 2, 9)))
    s = sensor(IDEAL)
    obs = s.scan(T0_NS, target_ids=np.arange(1, 10), pos_enu_m=pos, vel_enu_mps=vel)
    (release,) = s.poll(T0_NS)
    report = release.report
    assert [t.track_id for t in report.tracks] == list(range(1, 10))
    p, v = decoded_enu(report)
    assert np.abs(p - pos).max() < 1e-6
    assert np.array_equal(v, vel)
    assert all(t.t_valid_ns == T0_NS for t in report.tracks)
    assert all(t.pos_sigma_h_m == t.pos_sigma_v_m == 0.0 for t in report.tracks)
    assert np.array_equal(obs.pos_enu_m, pos)


# ------------------------------------------------------------------------------ time, reports
def test_reports_are_released_exactly_latency_after_the_measurement() -> None:
    params = replace(REALISTIC, p_detect=1.0, false_tracks_per_scan=0.0)
    s = sensor(params, mount=Mount.ground((0, 0, 0), boresight_az_deg=0.0))
    latency_ns = 300_000_000
    assert params.latency_ns == latency_ns
    target: ScanTruth = {
        "target_ids": [7],
        "pos_enu_m": [(0.0, 400.0, 50.0)],
        "vel_enu_mps": [(0, -14, 0)],
    }
    t1 = T0_NS + 123
    s.scan(t1, **target)
    with pytest.raises(ValueError, match="before the next possible scan"):
        s.scan(t1 + params.scan_period_ns - 1, **target)
    t2 = t1 + params.scan_period_ns
    s.scan(t2, **target)
    assert s.pending == 2
    assert s.poll(t1 + latency_ns - 1) == []
    (first,) = s.poll(t1 + latency_ns)
    assert first.report.stamp_ns == t1
    assert [t.t_valid_ns for t in first.report.tracks] == [t1]
    assert s.poll(t1 + latency_ns) == []
    assert s.poll(t2 + latency_ns - 1) == []
    # A late poll gets every report due, oldest first.
    t3 = t2 + 5 * params.scan_period_ns
    s.scan(t3, **target)
    due = s.poll(t3 + latency_ns + 10**9)
    assert [r.report.stamp_ns for r in due] == [t2, t3]
    assert [r.report.seq for r in (first, *due)] == [0, 1, 2]
    assert s.pending == 0


def test_zero_latency_releases_at_the_scan_time() -> None:
    s = sensor(IDEAL)
    s.scan(T0_NS, target_ids=[1], pos_enu_m=[(1.0, 2.0, 3.0)], vel_enu_mps=[(0.0, 0.0, 0.0)])
    assert len(s.poll(T0_NS)) == 1


def test_reports_decode_and_validate_at_the_edge() -> None:
    params = replace(REALISTIC, false_tracks_per_scan=2.0, fov_az_half_deg=180.0)
    s = sensor(params, seed=3, cooperative_ids=(4,))
    pos = ring(6, radius_m=600.0)
    vel = np.tile([0.0, 30.0, 0.0], (6, 1))
    for k in range(20):
        t = s.next_scan_ns
        s.scan(t, target_ids=np.arange(1, 7), pos_enu_m=pos + k, vel_enu_mps=vel)
    releases = s.poll(T0_NS + 10**10)
    assert len(releases) == 20
    for r in releases:
        msg = decode(r.payload, category=Category.TRACK, key_id=SENSOR_ID)
        assert msg == r.report
        assert isinstance(msg, TrackReport)
        assert msg.sender_id == msg.sensor_id == SENSOR_ID
        assert all(t.source == "sim" for t in msg.tracks)


def test_track_ids_are_stable_and_numbered_by_first_detection() -> None:
    params = replace(IDEAL, p_detect=0.5)
    s = sensor(params, seed=2, cooperative_ids=(30,))
    ids = np.array([10, 20, 30])
    pos = ring(3)
    seen: dict[int, set[int]] = {10: set(), 20: set(), 30: set()}
    first_order: list[int] = []
    for _ in range(50):
        obs = s.scan(s.next_scan_ns, target_ids=ids, pos_enu_m=pos, vel_enu_mps=np.zeros((3, 3)))
        for truth, track in zip(obs.target_ids.tolist(), obs.tracks, strict=True):
            seen[truth].add(track.track_id)
            if truth not in first_order:
                first_order.append(truth)
            assert track.vehicle_id_hint == (30 if truth == 30 else None)
    assert all(len(v) == 1 for v in seen.values())
    assert [next(iter(seen[t])) for t in first_order] == [1, 2, 3]
    assert s.track_ids == {t: k + 1 for k, t in enumerate(first_order)}


def test_pure_model_uses_truth_ids_as_track_ids_by_default() -> None:
    obs = observe(
        IDEAL,
        mount=OMNI,
        t_ns=T0_NS,
        target_ids=[42, 7],
        pos_enu_m=ring(2),
        vel_enu_mps=np.zeros((2, 3)),
        origin=ORIGIN,
        rng=np.random.default_rng(0),
        cooperative_ids={7},
    )
    assert [(t.track_id, t.vehicle_id_hint) for t in obs.tracks] == [(42, None), (7, 7)]


def test_same_seed_same_scans() -> None:
    def run(seed: int) -> list[bytes]:
        s = sensor(REALISTIC, seed=seed, mount=Mount.ground((0, -500, 0), boresight_az_deg=0.0))
        for _ in range(10):
            s.scan(
                s.next_scan_ns, target_ids=[1, 2], pos_enu_m=ring(2), vel_enu_mps=np.ones((2, 3))
            )
        return [r.payload for r in s.poll(T0_NS + 10**10)]

    assert run(9) == run(9)
    assert run(9) != run(10)


def test_a_platform_sensor_needs_a_mount_per_scan() -> None:
    s = sensor(REALISTIC, mount=None)
    with pytest.raises(ValueError, match="no fixed mount"):
        s.scan(T0_NS, target_ids=[1], pos_enu_m=[(0, 100, 0)], vel_enu_mps=[(0, 0, 0)])
    with pytest.raises(ValueError, match="target ids must be unique"):
        s.scan(
            T0_NS,
            target_ids=[1, 1],
            pos_enu_m=ring(2),
            vel_enu_mps=np.zeros((2, 3)),
            mount=Mount.on_platform((0, 0, 0), (0, 14, 0)),
        )


# ------------------------------------------------------------------------------------ clutter
def test_false_tracks_are_poisson_inside_the_field_of_view_with_fresh_ids() -> None:
    lam = 2.5
    params = replace(REALISTIC, false_tracks_per_scan=lam)
    mount = Mount.ground((100.0, -50.0, 0.0), boresight_az_deg=30.0, boresight_el_deg=10.0)
    s = sensor(params, seed=8, mount=mount)
    counts, ids, clutter = [], [], []
    far = np.array([[0.0, -5000.0, 0.0]])  # one real target, never visible
    for _ in range(2000):
        obs = s.scan(s.next_scan_ns, target_ids=[1], pos_enu_m=far, vel_enu_mps=np.zeros((1, 3)))
        assert np.all(obs.target_ids == 0)
        assert in_view(params, mount, obs.pos_enu_m).all()
        counts.append(obs.false_tracks)
        ids += [t.track_id for t in obs.tracks]
        clutter.append(obs.pos_enu_m)
    c = np.array(counts, dtype=np.float64)
    n = c.shape[0]
    # Poisson: mean lam within 5 standard errors sqrt(lam/n); variance equal to the mean
    # (the variance estimate's standard error is about sqrt((2 lam^2 + lam) / n)).
    assert abs(c.mean() - lam) <= 5.0 * math.sqrt(lam / n)
    assert abs(c.var() - lam) <= 5.0 * math.sqrt((2.0 * lam**2 + lam) / n)
    assert len(set(ids)) == len(ids)
    assert min(ids) == CLUTTER_FIRST_TRACK_ID
    # Uniform in volume: the median range of points uniform in a cone sector is R / 2^(1/3);
    # for about 5000 points its standard error is 0.47 %, so 2.5 % is over 5 of them.
    r = np.linalg.norm(np.concatenate(clutter) - np.array(mount.pos_enu_m), axis=1)
    assert np.median(r) == pytest.approx(params.range_m / 2 ** (1 / 3), rel=0.025)


def test_a_missed_target_is_coasted_with_its_last_measurement_for_coast_s() -> None:
    """Rule 7: the tracker keeps a missed target for ``coast_s``, stamped at its last fix."""
    params = replace(IDEAL, coast_s=0.25, scan_rate_hz=10.0)
    s = sensor(params)
    ids = np.array([1])
    vel = np.array([[10.0, 0.0, 0.0]])
    s.scan(T0_NS, target_ids=ids, pos_enu_m=np.array([[100.0, 0.0, 50.0]]), vel_enu_mps=vel)
    first = s.poll(T0_NS)[0].report.tracks[0]
    # The target goes behind the sensor's range: missed from now on.
    far = np.array([[20_000.0, 0.0, 50.0]])
    reported = []
    for _ in range(5):
        t = s.next_scan_ns
        obs = s.scan(t, target_ids=ids, pos_enu_m=far, vel_enu_mps=vel)
        assert obs.tracks == ()
        reported.append(s.poll(t)[0].report.tracks)
    # Coasted at 0.1 s and 0.2 s after the last fix (<= 0.25 s), then dropped.
    assert [len(r) for r in reported] == [1, 1, 0, 0, 0]
    assert reported[0][0] == first
    assert reported[1][0].t_valid_ns == T0_NS


def test_clutter_is_never_coasted() -> None:
    params = replace(IDEAL, coast_s=10.0, false_tracks_per_scan=3.0)
    s = sensor(params, seed=4)
    none = np.zeros((0, 3))
    for _ in range(20):
        t = s.next_scan_ns
        obs = s.scan(t, target_ids=np.zeros(0, dtype=np.int64), pos_enu_m=none, vel_enu_mps=none)
        report = s.poll(t)[0].report
        assert obs.coasted == ()
        assert len(report.tracks) == obs.false_tracks
