"""The production layer against noisy, late tracks: before and after its safeguards (m, s).

Prints figures; nothing here asserts anything.

1. The closed loop of ``tests/io/test_world_tracks.py``: own-ship 1 and a non-cooperative
   intruder head-on at 14 m/s, a ground radar (``sim.sensor``) whose reports go through the world
   layer (``build_snapshot``, rule 3's widening by k sigma) into ``fleet_step`` at 10 Hz; the
   own-ship flies the velocity setpoint through a first-order lag equal to its lead. Perfect
   tracks (``IDEAL``), latency only (``REALISTIC`` without noise, misses or clutter) and the
   realistic sensor, over many seeds.
2. The thesis's five cooperative scenarios, production layer (``swarm-ca scenarios``).
3. The Monte-Carlo batch of ``benchmarks/bench_sim.py`` (random two-ship encounters).

Configurations: ``before`` is the production layer without the safeguards (escape rule, latch
hold, path speed rule: ``swarm_ca.core.fleet`` rules 8-10); ``after`` is today's defaults; the
others switch one safeguard on or off, or change the track policy's k.

    python benchmarks/study_noisy_tracks.py                    # everything, 40 seeds, 10 000 MC
    python benchmarks/study_noisy_tracks.py --seeds 100 --encounters 2000 --no-scenarios
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from sim.batch import fly_batch, random_two_ship
from sim.ideal import simulate
from sim.metrics import summarize
from sim.scenarios import THESIS_SCENARIOS, thesis_scenario
from sim.sensor import IDEAL, REALISTIC, Mount, SensorParams, SimulatedSensor
from swarm_ca.core import AvoidanceParams, FleetMemory, fleet_step
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Encoder, TrackReport, VehicleState, decode
from swarm_ca.io.world import Origin, TrackPolicy, build_snapshot

ORIGIN = Origin(39.78, -84.08, 300.0)
T0_NS = 1_700_000_000_000_000_000
SENSOR_ID = 900
DT_S = 0.1
RADAR = Mount.ground((-600.0, 0.0, 0.0), boresight_az_deg=90.0)
SPEED_MPS = 14.0
DURATION_S = 18.0
LATE_ONLY = replace(
    REALISTIC,
    pos_sigma_h_m=0.0,
    pos_sigma_v_m=0.0,
    vel_sigma_h_mps=0.0,
    vel_sigma_v_mps=0.0,
    p_detect=1.0,
    false_tracks_per_scan=0.0,
)
SENSORS = {"perfect": IDEAL, "latency only": LATE_ONLY, "realistic": REALISTIC}

AFTER = AvoidanceParams()
BEFORE = replace(AFTER, escape_rule=False, latch_hold_margin=None, path_speed_rule=False)
CONFIGS: dict[str, tuple[AvoidanceParams, float]] = {
    "before": (BEFORE, 2.0),
    "before + escape": (replace(BEFORE, escape_rule=True), 2.0),
    "before + hold": (replace(BEFORE, latch_hold_margin=AFTER.latch_hold_margin or 0.5), 2.0),
    "before + path speed": (replace(BEFORE, path_speed_rule=True), 2.0),
    "after - escape": (replace(AFTER, escape_rule=False), 2.0),
    "after - hold": (replace(AFTER, latch_hold_margin=None), 2.0),
    "after - path speed": (replace(AFTER, path_speed_rule=False), 2.0),
    "after": (AFTER, 2.0),
    "after k2.45": (AFTER, 2.45),
    "before k2.45": (BEFORE, 2.45),
}


# ------------------------------------------------------------------------------ closed loop
@dataclass(frozen=True, slots=True)
class Run:
    """One closed-loop encounter, measured on the true positions."""

    min_horizontal_m: float
    min_slant_m: float
    separation_lost: bool
    avoid_s: float
    """Time with the own-ship in conflict (commanding)."""
    cross_track_m: float
    """Largest horizontal distance from the planned straight route."""
    vertical_m: float
    """Largest height change."""
    min_speed_mps: float


def _state(pos_enu_m: np.ndarray, vel_enu_mps: np.ndarray, stamp_ns: int) -> VehicleState:
    lat, lon, alt = ORIGIN.to_geodetic(np.array([pos_enu_m], dtype=np.float64))
    return Encoder(sender_id=1, session=1).stamp(
        VehicleState(
            vehicle_id=1,
            lat_deg=float(lat[0]),
            lon_deg=float(lon[0]),
            alt_msl_m=float(alt[0]),
            vel_ned_mps=(float(vel_enu_mps[1]), float(vel_enu_mps[0]), -float(vel_enu_mps[2])),
            accel_mps2=0.0,
            course_rate_radps=0.0,
            fpa_rate_radps=0.0,
            mode="GUIDED",
            in_avoidance=False,
            stamp_ns=stamp_ns,
        )
    )


def _separation(rel: np.ndarray, r_lat_m: float, vo_m: float) -> tuple[float, float, bool]:
    """Closest approach of relative positions (K, 3) that are linear between samples.

    Returns the minimum horizontal and slant ranges and whether the R x VO cylinder was entered
    at any instant (as ``tests/io/test_world_tracks.py``).
    """
    a, b = rel[:-1], np.diff(rel, axis=0)
    bb_h = np.einsum("ij,ij->i", b[:, :2], b[:, :2])
    s = np.clip(-np.einsum("ij,ij->i", a[:, :2], b[:, :2]) / np.maximum(bb_h, 1e-12), 0.0, 1.0)
    closest = a + s[:, None] * b
    min_h = float(np.hypot(closest[:, 0], closest[:, 1]).min())
    bb = np.einsum("ij,ij->i", b, b)
    s3 = np.clip(-np.einsum("ij,ij->i", a, b) / np.maximum(bb, 1e-12), 0.0, 1.0)
    slant = float(np.linalg.norm(a + s3[:, None] * b, axis=1).min())
    lost = False
    for ai, bi, bbi in zip(a, b, bb_h, strict=True):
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
        z_lo, z_hi = ai[2] + lo * bi[2], ai[2] + hi * bi[2]
        min_dz = 0.0 if z_lo * z_hi <= 0.0 else min(abs(z_lo), abs(z_hi))
        lost |= min_dz < vo_m
    return min_h, slant, lost


def fly_head_on(
    seed: int, sensor_params: SensorParams, *, k_sigma: float, params: AvoidanceParams
) -> Run:
    """The closed loop of ``tests/io/test_world_tracks.py::fly_head_on`` with any parameters."""
    own_pos = np.array([0.0, -210.0, 50.0])
    own_vel = np.array([0.0, SPEED_MPS, 0.0])
    intruder_pos0, intruder_vel = np.array([0.0, 210.0, 50.0]), np.array([0.0, -SPEED_MPS, 0.0])
    sensor = SimulatedSensor(
        sensor_params,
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
    rel, track = [], []
    gain = 1.0 - math.exp(-DT_S / params.setpoint_lead_s)
    step_vel = own_vel
    avoid = 0
    min_speed = SPEED_MPS
    for k in range(round(DURATION_S / DT_S) + 1):
        now = T0_NS + k * 100_000_000
        while sensor.next_scan_ns <= now:
            t = sensor.next_scan_ns
            back_s = (now - t) * 1e-9
            sensor.scan(
                t,
                target_ids=[1, 7],
                pos_enu_m=[
                    own_pos - step_vel * back_s,
                    intruder_pos0 + intruder_vel * (t - T0_NS) * 1e-9,
                ],
                vel_enu_mps=[step_vel, intruder_vel],
            )
        for release in sensor.poll(now):
            msg = decode(release.payload, category=Category.TRACK, key_id=SENSOR_ID)
            assert isinstance(msg, TrackReport)
            reports[SENSOR_ID] = msg
        snap, _ = build_snapshot(
            {1: _state(own_pos, own_vel, now)},
            reports,
            now_ns=now,
            origin=ORIGIN,
            max_age_s=1.0,
            r_lat_m=params.r_lat_m,
            vo_m=params.vo_m,
            policy=policy,
        )
        memory, dec = fleet_step(memory, snap, params)
        avoid += int(dec.in_conflict[0])
        rel.append(own_pos - (intruder_pos0 + intruder_vel * k * DT_S))
        track.append(own_pos.copy())
        min_speed = min(min_speed, float(np.linalg.norm(own_vel)))
        own_pos = own_pos + own_vel * DT_S
        step_vel = own_vel
        own_vel = own_vel + (dec.velocity_setpoint_enu_mps[0] - own_vel) * gain
    min_h, slant, lost = _separation(np.array(rel), params.r_lat_m, params.vo_m)
    path = np.array(track)
    return Run(
        min_h,
        slant,
        lost,
        avoid * DT_S,
        float(np.abs(path[:, 0]).max()),
        float(np.abs(path[:, 2] - 50.0).max()),
        min_speed,
    )


def closed_loop_table(seeds: int, configs: list[str]) -> None:
    print(
        f"\n## Closed-loop head-on against a non-cooperative intruder, {seeds} seeds\n\n"
        "| tracks | configuration | lost | min horiz. [m] median / min | min slant [m] min "
        "| in conflict [s] median | cross-track [m] median / max | height change [m] median / max "
        "| min speed [m/s] median / min |"
    )
    print("|---|---|---:|---|---:|---:|---|---|---|")
    for sensor_name, sensor in SENSORS.items():
        n = 1 if sensor_name == "perfect" else seeds
        for name in configs:
            params, k_sigma = CONFIGS[name]
            runs = [fly_head_on(s, sensor, k_sigma=k_sigma, params=params) for s in range(n)]

            def col(f: Callable[[Run], float], runs: list[Run] = runs) -> np.ndarray:
                return np.array([f(r) for r in runs])

            h, slant = col(lambda r: r.min_horizontal_m), col(lambda r: r.min_slant_m)
            xt, vz = col(lambda r: r.cross_track_m), col(lambda r: r.vertical_m)
            sp = col(lambda r: r.min_speed_mps)
            print(
                f"| {sensor_name} | {name} | {sum(r.separation_lost for r in runs)}/{n} "
                f"| {np.median(h):.1f} / {h.min():.1f} | {slant.min():.1f} "
                f"| {np.median(col(lambda r: r.avoid_s)):.1f} "
                f"| {np.median(xt):.1f} / {xt.max():.1f} | {np.median(vz):.1f} / {vz.max():.1f} "
                f"| {np.median(sp):.1f} / {sp.min():.1f} |"
            )


# -------------------------------------------------------------------------------- scenarios
def scenario_table(configs: list[str]) -> None:
    print(
        "\n## Thesis scenarios, production layer (cooperative, ideal kinematics)\n\n"
        "| scenario | configuration | CPA [s] | cmds [s] | min horiz. [m] | min slant [m] "
        "| dz at CPA [m] | turn sign | climb sign | separation kept |"
    )
    print("|---|---|---:|---|---:|---:|---:|---|---|---|")
    for name in THESIS_SCENARIOS:
        for config in configs:
            params, _ = CONFIGS[config]
            s = summarize(simulate(thesis_scenario(name, layer="production", params=params)))
            cmds = "–" if s.cmd_first_s is None else f"{s.cmd_first_s:.1f}–{s.cmd_last_s:.1f}"
            print(
                f"| {name} | {config} | {s.t_cpa_s:.1f} | {cmds} | {s.min_horizontal_m:.1f} "
                f"| {s.min_slant_m:.1f} | {s.dz_at_cpa_m:.1f} | {' '.join(s.turn_sign)} "
                f"| {' '.join(s.climb_sign)} | {'yes' if s.separation_kept else 'NO'} |"
            )


# ------------------------------------------------------------------------------ Monte-Carlo
def monte_carlo_table(encounters: int, configs: list[str], chunk: int = 5_000) -> None:
    print(
        f"\n## Monte-Carlo: {encounters} random two-ship encounters of 60 s (bench_sim.py)\n\n"
        "| configuration | lost (R x VO) | near collisions (15 m x 5 m) | min horiz. [m] median "
        "| encounters with avoidance | wall [s] |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    runs: list[tuple[str, AvoidanceParams | None]] = [("no avoidance", None)]
    runs += [(c, CONFIGS[c][0]) for c in configs]
    for name, params in runs:
        lost = nmac = avoided = 0
        min_h: list[np.ndarray] = []
        t0 = time.perf_counter()
        for start in range(0, encounters, chunk):
            m = min(chunk, encounters - start)
            enc = random_two_ship(m, seed=1000 + start)
            r = fly_batch(
                enc,
                duration_s=60.0,
                params=AFTER if params is None else params,
                avoidance=params is not None,
            )
            lost += int(r.separation_lost.sum())
            nmac += int(r.near_collision.sum())
            avoided += int((r.avoid_steps > 0).sum())
            min_h.append(r.min_horizontal_m)
        wall = time.perf_counter() - t0
        print(
            f"| {name} | {lost}/{encounters} | {nmac}/{encounters} "
            f"| {np.median(np.concatenate(min_h)):.1f} | {avoided} | {wall:.0f} |"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, default=40, help="closed-loop seeds (0..N-1)")
    ap.add_argument("--encounters", type=int, default=10_000, help="Monte-Carlo encounters")
    ap.add_argument(
        "--configs", default="before,after", help=f"comma-separated: {', '.join(CONFIGS)}"
    )
    ap.add_argument("--no-closed-loop", action="store_true")
    ap.add_argument("--no-scenarios", action="store_true")
    ap.add_argument("--no-monte-carlo", action="store_true")
    a = ap.parse_args()
    configs = [c.strip() for c in a.configs.split(",") if c.strip()]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        ap.error(f"unknown configuration(s) {unknown}; known: {list(CONFIGS)}")
    print(
        "# Production layer against noisy, late tracks\n\n"
        f"after = AvoidanceParams(): escape_rule={AFTER.escape_rule}, "
        f"escape_fpa_rad={AFTER.escape_fpa_rad}, latch_hold_margin={AFTER.latch_hold_margin}, "
        f"path_speed_rule={AFTER.path_speed_rule}; before = the same without them"
    )
    if not a.no_closed_loop:
        closed_loop_table(a.seeds, configs)
    if not a.no_scenarios:
        scenario_table([c for c in configs if "k2.45" not in c])
    if not a.no_monte_carlo and a.encounters > 0:
        monte_carlo_table(a.encounters, [c for c in configs if "k2.45" not in c])
    return 0


if __name__ == "__main__":
    sys.exit(main())
