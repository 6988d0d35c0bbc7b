"""A closed loop through the track path: own-ship against a non-cooperative intruder, head-on.

Own-ship 1 and an intruder fly head-on at 14 m/s each, same altitude, closest approach at
15 s. A ground radar (``RADAR``, :mod:`sim.sensor`) sees both (the own-ship as a cooperative
target, whose echo the world layer must suppress); its reports go through ``decode``, the
latest one per sensor (as the inbox keeps it) and the own state through ``build_snapshot``
(track volumes widened by ``k_sigma``), then ``fleet_step`` at 10 Hz. The own-ship flies its
velocity setpoint through a first-order lag equal to the setpoint's lead
(``setpoint_lead_s``), so that it turns at the commanded rate (the thesis's ideal kinematics
through the setpoint form; adopting the setpoint at once would turn ten times faster than
commanded at 10 Hz). Separation is measured on the true positions, exactly between steps.

Used by ``tests/io/test_world_tracks.py`` and ``benchmarks/study_noisy_tracks.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from sim.sensor import REALISTIC, Mount, SensorParams, SimulatedSensor
from swarm_ca.core import AvoidanceParams, FleetMemory, fleet_step
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Encoder, TrackReport, VehicleState, decode
from swarm_ca.io.world import Origin, TrackPolicy, build_snapshot

ORIGIN = Origin(39.78, -84.08, 300.0)
T0_NS = 1_700_000_000_000_000_000
SENSOR_ID = 900
DT_S = 0.1
MAX_AGE_S = 1.0
SPEED_MPS = 14.0
DURATION_S = 18.0
RADAR = Mount.ground((-600.0, 0.0, 0.0), boresight_az_deg=90.0)
LATE_ONLY = replace(
    REALISTIC,
    pos_sigma_h_m=0.0,
    pos_sigma_v_m=0.0,
    vel_sigma_h_mps=0.0,
    vel_sigma_v_mps=0.0,
    p_detect=1.0,
    false_tracks_per_scan=0.0,
)
"""The realistic sensor's latency and scan rate, without noise, misses or clutter."""


@dataclass(frozen=True, slots=True)
class HeadOn:
    """One closed-loop encounter, measured on the true positions (m, s, m/s)."""

    min_horizontal_m: float
    dz_at_min_horizontal_m: float
    min_slant_m: float
    separation_lost: bool
    """Some instant had horizontal < R and vertical < VO (exact between steps)."""
    suppressed_echoes: int
    in_conflict_s: float
    """Time with the own-ship in conflict (commanding)."""
    cross_track_m: float
    """Largest horizontal distance from the planned straight route."""
    height_change_m: float
    """Largest height change."""
    min_speed_mps: float


def separation(rel: np.ndarray, r_lat_m: float, vo_m: float) -> tuple[float, float, float, bool]:
    """Closest approach of relative positions (K, 3) that are linear between samples.

    Returns the minimum horizontal range and the height difference there, the minimum slant
    range, and whether the R x VO cylinder was entered at any instant.
    """
    a, b = rel[:-1], np.diff(rel, axis=0)
    bb = np.einsum("ij,ij->i", b[:, :2], b[:, :2])
    s = np.clip(-np.einsum("ij,ij->i", a[:, :2], b[:, :2]) / np.maximum(bb, 1e-12), 0.0, 1.0)
    closest = a + s[:, None] * b
    rh = np.hypot(closest[:, 0], closest[:, 1])
    k = int(np.argmin(rh))
    s3 = np.clip(
        -np.einsum("ij,ij->i", a, b) / np.maximum(np.einsum("ij,ij->i", b, b), 1e-12), 0, 1
    )
    slant = np.linalg.norm(a + s3[:, None] * b, axis=1).min()
    lost = False
    for ai, bi, bbi in zip(a, b, bb, strict=True):
        # Interval of s in [0, 1] with horizontal range < R (a quadratic in s) ...
        qb = 2.0 * (ai[0] * bi[0] + ai[1] * bi[1])
        qc = ai[0] ** 2 + ai[1] ** 2 - r_lat_m**2
        if bbi == 0.0:
            lo, hi = (0.0, 1.0) if qc < 0.0 else (1.0, 0.0)
        else:
            disc = qb * qb - 4.0 * bbi * qc
            if disc <= 0.0:
                continue
            root = math.sqrt(disc)
            lo, hi = (-qb - root) / (2.0 * bbi), (-qb + root) / (2.0 * bbi)
        lo, hi = max(lo, 0.0), min(hi, 1.0)
        if lo >= hi:
            continue
        # ... and within it, some height difference below VO (linear in s).
        z_lo, z_hi = ai[2] + lo * bi[2], ai[2] + hi * bi[2]
        min_dz = 0.0 if z_lo * z_hi <= 0.0 else min(abs(z_lo), abs(z_hi))
        lost |= min_dz < vo_m
    return float(rh[k]), float(abs(closest[k, 2])), float(slant), lost


def vehicle_state(
    pos_enu_m: ArrayLike, vel_enu_mps: ArrayLike, stamp_ns: int, *, vehicle_id: int = 1
) -> VehicleState:
    """A vehicle's ``VehicleState`` at ``pos_enu_m`` (about ``ORIGIN``), as its agent stamps it.

    ENU position and velocity (m, m/s); the message carries WGS-84/MSL and NED.
    """
    lat, lon, alt = ORIGIN.to_geodetic(np.array([pos_enu_m], dtype=np.float64))
    vel = np.asarray(vel_enu_mps, dtype=np.float64)
    return Encoder(sender_id=vehicle_id, session=1).stamp(
        VehicleState(
            vehicle_id=vehicle_id,
            lat_deg=float(lat[0]),
            lon_deg=float(lon[0]),
            alt_msl_m=float(alt[0]),
            vel_ned_mps=(float(vel[1]), float(vel[0]), -float(vel[2])),
            accel_mps2=0.0,
            course_rate_radps=0.0,
            fpa_rate_radps=0.0,
            mode="GUIDED",
            in_avoidance=False,
            stamp_ns=stamp_ns,
        )
    )


def fly_head_on(
    seed: int, sensor: SensorParams, *, k_sigma: float, params: AvoidanceParams
) -> HeadOn:
    """The encounter of the module docstring, the radar's noise drawn from ``seed``."""
    own_pos, own_vel = np.array([0.0, -210.0, 50.0]), np.array([0.0, SPEED_MPS, 0.0])
    intruder_pos0 = np.array([0.0, 210.0, 50.0])
    intruder_vel = np.array([0.0, -SPEED_MPS, 0.0])
    radar = SimulatedSensor(
        sensor,
        encoder=Encoder(sender_id=SENSOR_ID, session=1),
        origin=ORIGIN,
        rng=np.random.default_rng(seed),
        start_ns=T0_NS,
        mount=RADAR,
        cooperative_ids=(1,),
    )
    policy = TrackPolicy(k_sigma=k_sigma)
    memory = FleetMemory.empty()
    reports: dict[int, TrackReport] = {}
    rel, path = [], []
    suppressed = in_conflict = 0
    min_speed = SPEED_MPS
    gain = 1.0 - math.exp(-DT_S / params.setpoint_lead_s)
    step_vel = own_vel  # the velocity flown over the last step
    for k in range(round(DURATION_S / DT_S) + 1):
        now = T0_NS + k * 100_000_000
        while radar.next_scan_ns <= now:
            t = radar.next_scan_ns
            back_s = (now - t) * 1e-9  # the own-ship flew straight since the scan
            radar.scan(
                t,
                target_ids=[1, 7],
                pos_enu_m=[
                    own_pos - step_vel * back_s,
                    intruder_pos0 + intruder_vel * (t - T0_NS) * 1e-9,
                ],
                vel_enu_mps=[step_vel, intruder_vel],
            )
        for release in radar.poll(now):
            msg = decode(release.payload, category=Category.TRACK, key_id=SENSOR_ID)
            assert isinstance(msg, TrackReport)
            reports[SENSOR_ID] = msg
        snap, table = build_snapshot(
            {1: vehicle_state(own_pos, own_vel, now)},
            reports,
            now_ns=now,
            origin=ORIGIN,
            max_age_s=MAX_AGE_S,
            r_lat_m=params.r_lat_m,
            vo_m=params.vo_m,
            policy=policy,
        )
        suppressed += table.suppressed
        memory, dec = fleet_step(memory, snap, params)
        in_conflict += int(dec.in_conflict[0])
        rel.append(own_pos - (intruder_pos0 + intruder_vel * k * DT_S))
        path.append(own_pos.copy())
        min_speed = min(min_speed, float(np.linalg.norm(own_vel)))
        own_pos = own_pos + own_vel * DT_S
        step_vel = own_vel
        own_vel = own_vel + (dec.velocity_setpoint_enu_mps[0] - own_vel) * gain
    min_h, dz, slant, lost = separation(np.array(rel), params.r_lat_m, params.vo_m)
    flown = np.array(path)
    return HeadOn(
        min_horizontal_m=min_h,
        dz_at_min_horizontal_m=dz,
        min_slant_m=slant,
        separation_lost=lost,
        suppressed_echoes=suppressed,
        in_conflict_s=in_conflict * DT_S,
        cross_track_m=float(np.abs(flown[:, 0]).max()),
        height_change_m=float(np.abs(flown[:, 2] - 50.0).max()),
        min_speed_mps=min_speed,
    )
