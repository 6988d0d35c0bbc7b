"""From validated bus messages to the core's snapshot: geodesy, dead reckoning, track volumes.

Frames: messages carry WGS-84 latitude/longitude in degrees, altitude above mean sea level in
metres and NED velocities; the core works in a local east-north-up frame about a fleet origin
(pymap3d, no hand-written degree-to-metre constants). The geoid offset between MSL and
ellipsoidal height is constant over the few kilometres of an encounter, so it cancels in the
relative geometry the core uses.

Rules (shared by the agent and the ground station):

1. A state or track is used only while its time of validity is within ``max_age_s`` of the
   decision time, either way (a clock a little ahead is tolerated); it is propagated to the
   decision time at constant velocity.
2. The core is given zero accelerations and zero course and flight-path-angle rates: the
   constant-velocity assumption (``docs/rates.md``).
3. A non-cooperative track's protected volume grows with its uncertainty and age:
   ``R = R0 + k * sqrt(s_ph^2 + (s_vh * age)^2)`` laterally and
   ``VO = VO0 + k * sqrt(s_pv^2 + (s_vv * age)^2)`` vertically (1-sigma position and velocity
   uncertainty; the horizontal sigmas are per axis, east and north). k = 2 by default: the
   true position lies within the widening 95 % of the time vertically, but only
   1 - exp(-k^2 / 2) = 86 % horizontally (a circular error); 95 % there needs k = 2.45.
4. A track is suppressed when it is a fleet aircraft seen again: its ``vehicle_id_hint`` names
   a cooperative aircraft of the snapshot (an own ADS-B echo included), or it lies within
   ``echo_gate_m`` of one with a velocity within ``echo_gate_mps``. Non-cooperative tracks never
   take part in coordination (the core only coordinates cooperative aircraft).
5. Tracks get dense core ids in the snapshot; :class:`TrackTable` maps them back to
   (sensor id, track id).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pymap3d
from numpy.typing import NDArray

from swarm_ca.core import Snapshot, Traffic
from swarm_ca.core.safeguards import velocity_enu
from swarm_ca.io.messages import Track, TrackReport, VehicleState

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Origin:
    """The local ENU frame's origin (WGS-84 degrees, metres above MSL)."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float = 0.0

    def __post_init__(self) -> None:
        if not (-90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"origin out of range: {self.lat_deg}, {self.lon_deg}")
        if not math.isfinite(self.alt_msl_m):
            raise ValueError("origin altitude must be finite")

    def to_enu(self, lat_deg: FloatArray, lon_deg: FloatArray, alt_msl_m: FloatArray) -> FloatArray:
        """Positions (n, 3) in the local ENU frame, metres."""
        e, n, u = pymap3d.geodetic2enu(
            lat_deg, lon_deg, alt_msl_m, self.lat_deg, self.lon_deg, self.alt_msl_m
        )
        return np.column_stack((np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(u))).astype(
            np.float64
        )

    def to_geodetic(self, pos_enu_m: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """WGS-84 latitude, longitude (deg) and altitude (m) of ENU positions (n, 3)."""
        lat, lon, alt = pymap3d.enu2geodetic(
            pos_enu_m[:, 0],
            pos_enu_m[:, 1],
            pos_enu_m[:, 2],
            self.lat_deg,
            self.lon_deg,
            self.alt_msl_m,
        )
        return np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)


@dataclass(frozen=True, slots=True)
class TrackPolicy:
    """How non-cooperative tracks enter the core (rules 3 and 4)."""

    k_sigma: float = 2.0
    echo_gate_m: float = 50.0
    echo_gate_mps: float = 5.0

    def __post_init__(self) -> None:
        for name in ("k_sigma", "echo_gate_m", "echo_gate_mps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"track policy {name} must be >= 0, got {v}")


@dataclass(frozen=True, slots=True)
class TrackTable:
    """Core id -> (sensor id, track id) of the tracks in a snapshot (rule 5)."""

    sensor_ids: tuple[int, ...]
    track_ids: tuple[int, ...]
    suppressed: int
    """Tracks dropped as fleet aircraft seen again (rule 4)."""

    def source(self, core_id: int) -> tuple[int, int]:
        """(sensor id, track id) of a core track id."""
        return self.sensor_ids[core_id - 1], self.track_ids[core_id - 1]


def enu_velocity(vel_ned_mps: FloatArray) -> FloatArray:
    """NED velocities (n, 3) as ENU."""
    return np.column_stack((vel_ned_mps[:, 1], vel_ned_mps[:, 0], -vel_ned_mps[:, 2]))


def kinematics(vel_enu_mps: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Speed, course (counter-clockwise from east) and flight-path angle of ENU velocities."""
    horizontal = np.hypot(vel_enu_mps[:, 0], vel_enu_mps[:, 1])
    speed = np.hypot(horizontal, vel_enu_mps[:, 2])
    course = np.arctan2(vel_enu_mps[:, 1], vel_enu_mps[:, 0])
    fpa = np.arctan2(vel_enu_mps[:, 2], horizontal)
    return speed, course, fpa


def aircraft_traffic(states: Sequence[VehicleState], *, now_ns: int, origin: Origin) -> Traffic:
    """Cooperative aircraft propagated to ``now_ns`` at constant velocity (rules 1, 2)."""
    if not states:
        return Traffic.empty()
    lat = np.array([s.lat_deg for s in states])
    lon = np.array([s.lon_deg for s in states])
    alt = np.array([s.alt_msl_m for s in states])
    vel = enu_velocity(np.array([s.vel_ned_mps for s in states], dtype=np.float64))
    dt_s = (now_ns - np.array([s.stamp_ns for s in states], dtype=np.int64)) * 1e-9
    pos = origin.to_enu(lat, lon, alt) + vel * dt_s[:, None]
    speed, course, fpa = kinematics(vel)
    return Traffic.create([s.vehicle_id for s in states], pos, speed, course, fpa)


def with_vehicle(traffic: Traffic, one: Traffic) -> Traffic:
    """``traffic`` with the single vehicle of ``one`` replacing (or added to) its row."""
    vid = int(one.ids[0])
    keep = traffic.ids != vid
    return Traffic.create(
        np.concatenate((traffic.ids[keep], one.ids)),
        np.concatenate((traffic.pos_enu_m[keep], one.pos_enu_m)),
        np.concatenate((traffic.speed_mps[keep], one.speed_mps)),
        np.concatenate((traffic.course_rad[keep], one.course_rad)),
        np.concatenate((traffic.fpa_rad[keep], one.fpa_rad)),
    )


def fresh_states(
    states: Mapping[int, VehicleState], *, now_ns: int, max_age_s: float
) -> list[VehicleState]:
    """The states whose time of validity is within ``max_age_s`` of ``now_ns`` (rule 1)."""
    return [s for s in states.values() if abs(now_ns - s.stamp_ns) <= max_age_s * 1e9]


def track_traffic(
    reports: Sequence[TrackReport],
    *,
    aircraft: Traffic,
    now_ns: int,
    origin: Origin,
    max_age_s: float,
    r_lat_m: float,
    vo_m: float,
    policy: TrackPolicy,
) -> tuple[Traffic, TrackTable]:
    """Non-cooperative tracks propagated to ``now_ns``, widened and de-duplicated (rules 1-5)."""
    rows: list[tuple[int, Track]] = []
    for report in reports:
        for track in report.tracks:
            age_s = (now_ns - track.t_valid_ns) * 1e-9
            if -max_age_s <= age_s <= max_age_s:
                rows.append((report.sensor_id, track))
    if not rows:
        return Traffic.empty(), TrackTable((), (), 0)
    tr = [t for _, t in rows]
    age = (now_ns - np.array([t.t_valid_ns for t in tr], dtype=np.int64)) * 1e-9
    vel = enu_velocity(np.array([t.vel_ned_mps for t in tr], dtype=np.float64))
    pos = (
        origin.to_enu(
            np.array([t.lat_deg for t in tr]),
            np.array([t.lon_deg for t in tr]),
            np.array([t.alt_msl_m for t in tr]),
        )
        + vel * age[:, None]
    )
    keep = np.ones(len(tr), dtype=np.bool_)
    fleet_ids = set(aircraft.ids.tolist())
    for k, t in enumerate(tr):
        if t.vehicle_id_hint is not None and t.vehicle_id_hint in fleet_ids:
            keep[k] = False
    if len(aircraft) and policy.echo_gate_m > 0.0:
        ac_vel = velocity_enu(aircraft.speed_mps, aircraft.course_rad, aircraft.fpa_rad)
        d_pos = np.linalg.norm(pos[:, None, :] - aircraft.pos_enu_m[None, :, :], axis=2)
        d_vel = np.linalg.norm(vel[:, None, :] - ac_vel[None, :, :], axis=2)
        keep &= ~np.any((d_pos <= policy.echo_gate_m) & (d_vel <= policy.echo_gate_mps), axis=1)
    k_sigma = policy.k_sigma
    s_ph = np.array([t.pos_sigma_h_m for t in tr])
    s_pv = np.array([t.pos_sigma_v_m for t in tr])
    s_vh = np.array([t.vel_sigma_h_mps for t in tr])
    s_vv = np.array([t.vel_sigma_v_mps for t in tr])
    a = np.abs(age)
    r_lat = r_lat_m + k_sigma * np.sqrt(s_ph**2 + (s_vh * a) ** 2)
    vo = vo_m + k_sigma * np.sqrt(s_pv**2 + (s_vv * a) ** 2)
    speed, course, fpa = kinematics(vel)
    idx = np.flatnonzero(keep)
    traffic = Traffic.create(
        np.arange(1, idx.shape[0] + 1),
        pos[idx],
        speed[idx],
        course[idx],
        fpa[idx],
        r_lat_m=r_lat[idx],
        vo_m=vo[idx],
    )
    table = TrackTable(
        tuple(rows[i][0] for i in idx.tolist()),
        tuple(rows[i][1].track_id for i in idx.tolist()),
        int((~keep).sum()),
    )
    return traffic, table


def build_snapshot(
    states: Mapping[int, VehicleState],
    reports: Mapping[int, TrackReport],
    *,
    now_ns: int,
    origin: Origin,
    max_age_s: float,
    r_lat_m: float,
    vo_m: float,
    policy: TrackPolicy,
) -> tuple[Snapshot, TrackTable]:
    """The core's snapshot at ``now_ns`` from the latest validated messages."""
    fresh = fresh_states(states, now_ns=now_ns, max_age_s=max_age_s)
    aircraft = aircraft_traffic(fresh, now_ns=now_ns, origin=origin)
    tracks, table = track_traffic(
        list(reports.values()),
        aircraft=aircraft,
        now_ns=now_ns,
        origin=origin,
        max_age_s=max_age_s,
        r_lat_m=r_lat_m,
        vo_m=vo_m,
        policy=policy,
    )
    return Snapshot(aircraft, tracks), table
