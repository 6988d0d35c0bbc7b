"""The plant: ideal preset tracks perfectly, each realism is a parameter, randomness is seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vehicle_helpers import M, make, set_mode, velocity

from sim.vehicle import ARDUCOPTER, ARDUPLANE, ideal, realistic
from sim.vehicle.plant import (
    FixedWingPlant,
    FixedWingState,
    LinkImpairments,
    MultirotorPlant,
    MultirotorState,
    Wind,
)


def test_ideal_preset_switches_every_realism_off() -> None:
    p = ideal()
    mr, fw = p.multirotor, p.fixed_wing
    assert (mr.cmd_delay_s, mr.vel_tau_s, mr.accel_max_mps2, mr.jerk_max_mps3) == (0, 0, None, None)
    assert (fw.cmd_delay_s, fw.roll_tau_s, fw.speed_tau_s, fw.climb_tau_s) == (0, 0, 0, 0)
    assert p.wind == Wind()
    assert p.link == LinkImpairments()


def test_realistic_preset_has_every_realism_on() -> None:
    p = realistic()
    assert p.multirotor.cmd_delay_s > 0
    assert p.multirotor.accel_max_mps2 is not None
    assert p.fixed_wing.roll_tau_s > 0
    assert p.fixed_wing.roll_rate_max_radps is not None
    assert p.wind.gust_sigma_mps > 0
    assert any(p.wind.mean_ned_mps)
    link = p.link
    assert link.pos_noise_m > 0
    assert link.downlink_latency_s > 0
    assert link.downlink_loss > 0
    calm = p.calm()
    assert calm.wind == Wind()
    assert calm.link == LinkImpairments()
    assert calm.multirotor == p.multirotor


def test_ideal_copter_flies_the_commanded_velocity_at_once() -> None:
    c = make(ARDUCOPTER, course_deg=90.0)
    set_mode(c, 4)
    velocity(c, 3.0, -4.0, 0.0)
    c.run(0.05)
    assert c.core.truth().vel_ned_mps == pytest.approx((3.0, -4.0, 0.0), abs=1e-9)


@given(
    vn=st.floats(-14, 14),
    ve=st.floats(-14, 14),
    vd=st.floats(-2, 2),  # under speed_max
)
@settings(max_examples=30, deadline=None)
def test_realistic_copter_converges_without_overshoot(vn: float, ve: float, vd: float) -> None:
    p = realistic().calm().multirotor
    plant = MultirotorPlant(
        p, Wind(), MultirotorState([0.0, 0.0, -50.0], [0.0, 0.0, 0.0], on_ground=False)
    )
    rng = np.random.default_rng(0)
    plant.command_velocity(0.0, (vn, ve, vd), external=True)
    t, peak = 0.0, 0.0
    target = math.hypot(vn, ve)
    for _ in range(1500):
        t += 0.02
        plant.step(t, 0.02, rng)
        peak = max(peak, math.hypot(*plant.state.vel_ned_mps[:2]))
    v = plant.state.vel_ned_mps
    assert (v[0], v[1]) == pytest.approx((vn, ve), abs=1e-3)
    assert peak <= target + 1e-6


def test_plane_drifts_with_the_wind_copter_rejects_it() -> None:
    wind = Wind(mean_ned_mps=(0.0, 5.0, 0.0))
    rng = np.random.default_rng(0)
    fw = FixedWingPlant(
        ideal().fixed_wing,
        wind,
        FixedWingState([0.0, 0.0, -50.0], heading_rad=0.0, airspeed_mps=15.0, on_ground=False),
    )
    fw.throttle_on = True
    fw.command(0.0, roll_rad=0.0, airspeed_mps=15.0, climb_mps=0.0)
    mr = MultirotorPlant(
        ideal().multirotor,
        wind,
        MultirotorState([0.0, 0.0, -50.0], [15.0, 0.0, 0.0], on_ground=False),
    )
    mr.command_velocity(0.0, (15.0, 0.0, 0.0), external=False)
    for k in range(500):
        fw.step(0.02 * (k + 1), 0.02, rng)
        mr.step(0.02 * (k + 1), 0.02, rng)
    assert fw.state.pos_ned_m[1] == pytest.approx(50.0, abs=0.5)  # 10 s x 5 m/s east
    assert mr.state.pos_ned_m[1] == pytest.approx(0.0, abs=1e-6)


def test_gusts_are_seeded_and_reproducible() -> None:
    def run(seed: int) -> list[float]:
        wind = Wind(gust_sigma_mps=1.0, gust_tau_s=2.0)
        fw = FixedWingPlant(
            ideal().fixed_wing, wind, FixedWingState([0.0, 0.0, -50.0], 0.0, 15.0, on_ground=False)
        )
        fw.throttle_on = True
        fw.command(0.0, roll_rad=0.0, airspeed_mps=15.0, climb_mps=0.0)
        rng = np.random.default_rng(seed)
        for k in range(200):
            fw.step(0.02 * (k + 1), 0.02, rng)
        return list(fw.state.pos_ned_m)

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_telemetry_noise_loss_and_latency_follow_the_preset() -> None:
    p = realistic()
    c = make(ARDUCOPTER, preset=p, seed=1, step_s=0.002)
    c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 20_000)  # 50 Hz
    c.run(0.5)
    got = [(t, m) for t, m in c.run(20.0) if m.get_type() == "GLOBAL_POSITION_INT"]
    assert 0.93 * 1000 <= len(got) <= 0.999 * 1000  # 1 % loss of 1000 messages
    # time_boot_ms is the sample time; arrival is 20 ms + |N(0, 10 ms)| later.
    delays = [t - m.time_boot_ms * 1e-3 for t, m in got]
    assert 0.02 <= float(np.median(delays)) <= 0.04
    truth_lat = c.core.truth().lat_deg
    spread = np.std([m.lat * 1e-7 for _, m in got[-50:]])
    assert spread > 0
    assert abs(got[-1][1].lat * 1e-7 - truth_lat) < 1e-4


def test_uplink_loss_drops_client_messages() -> None:
    from dataclasses import replace

    p = replace(ideal(), link=LinkImpairments(uplink_loss=0.5))
    c = make(ARDUCOPTER, preset=p, seed=2)
    for _ in range(200):
        c.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 100_000)
        c.run(0.01)
    acks = [m for _, m in c.received if m.get_type() == "COMMAND_ACK"]
    assert 70 <= len(acks) <= 130


def test_same_seed_same_flight() -> None:
    def fly(seed: int) -> tuple[float, ...]:
        c = make(ARDUPLANE, preset=realistic(), seed=seed, step_s=0.01)
        c.run(20.0)
        return c.core.truth().pos_ned_m

    assert fly(5) == fly(5)
