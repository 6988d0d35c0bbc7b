"""Point-mass plants of a multirotor and a fixed-wing aircraft (local NED about home, SI, rad).

More realistic than the thesis's ideal 3-DOF simulation (``sim.ideal``), each realism is a
parameter that the ``ideal`` preset switches off:

- command dead time and first-order lags (time constants) on every command channel;
- acceleration, jerk, climb/sink-rate, bank-angle and roll-rate limits;
- wind: a constant mean plus first-order Gauss-Markov gusts (a multirotor's position loop rejects
  the mean and the slow part of the gusts, a fixed-wing drifts with all of it);
- and, applied by the vehicle core rather than here, telemetry noise, latency and loss
  (:class:`LinkImpairments`).

``ideal`` is the thesis's perfect tracking: commanded velocities (multirotor) or commanded turn
rate, climb rate and airspeed (fixed-wing) are flown at once. ``realistic`` holds values typical
of a small quadrotor and a small fixed-wing, chosen so that the responses measured on ArduPilot
SITL (shared MAVLINK.md) are reproduced; ``tests/sim/test_vehicle_timing.py`` checks each one.
All randomness comes from the ``numpy.random.Generator`` handed to :meth:`step`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

GRAVITY_MPS2 = 9.80665


# --------------------------------------------------------------------------------- parameters
@dataclass(frozen=True, slots=True)
class MultirotorParams:
    """Velocity-tracking response of a multirotor (None or 0 disables a limit or a lag)."""

    cmd_delay_s: float = 0.0
    """Dead time between an externally commanded velocity and the start of the response."""
    vel_tau_s: float = 0.0
    """First-order time constant of horizontal velocity tracking."""
    accel_max_mps2: float | None = None
    jerk_max_mps3: float | None = None
    vz_tau_s: float = 0.0
    climb_max_mps: float | None = None
    sink_max_mps: float | None = None
    speed_max_mps: float | None = None
    yaw_rate_max_radps: float | None = None


@dataclass(frozen=True, slots=True)
class FixedWingParams:
    """Roll, airspeed and climb response of a fixed-wing (None or 0 disables a limit or lag)."""

    cmd_delay_s: float = 0.0
    """Dead time of roll, airspeed and climb commands."""
    roll_tau_s: float = 0.0
    roll_rate_max_radps: float | None = None
    roll_max_rad: float = math.radians(45.0)
    speed_tau_s: float = 0.0
    speed_cmd_delay_s: float = 0.0
    accel_max_mps2: float | None = None
    climb_tau_s: float = 0.0
    climb_max_mps: float | None = None
    sink_max_mps: float | None = None
    airspeed_min_mps: float = 9.0
    airspeed_max_mps: float = 30.0


@dataclass(frozen=True, slots=True)
class Wind:
    """Mean wind (the direction it blows *towards*, NED m/s) and gusts."""

    mean_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_sigma_mps: float = 0.0
    """Standard deviation of each gust component."""
    gust_tau_s: float = 2.0
    """Correlation time of the Gauss-Markov gusts."""
    multirotor_rejection_tau_s: float = 1.0
    """How slowly a multirotor's position loop rejects a change of wind: it feels the gust minus
    its low-pass-filtered value."""


@dataclass(frozen=True, slots=True)
class LinkImpairments:
    """Telemetry noise and link latency/loss, applied by the vehicle core."""

    pos_noise_m: float = 0.0
    alt_noise_m: float = 0.0
    vel_noise_mps: float = 0.0
    att_noise_rad: float = 0.0
    downlink_latency_s: float = 0.0
    downlink_jitter_s: float = 0.0
    downlink_loss: float = 0.0
    """Probability that one vehicle-to-client message is lost."""
    uplink_latency_s: float = 0.0
    uplink_loss: float = 0.0
    """Probability that one client-to-vehicle datagram/chunk is lost."""


@dataclass(frozen=True, slots=True)
class Preset:
    """Everything that decides how far from ideal a simulated vehicle is."""

    name: str
    multirotor: MultirotorParams
    fixed_wing: FixedWingParams
    wind: Wind = field(default_factory=Wind)
    link: LinkImpairments = field(default_factory=LinkImpairments)

    def calm(self) -> Preset:
        """The same responses with no wind, no noise and a perfect link (for timing checks)."""
        return replace(self, name=f"{self.name}-calm", wind=Wind(), link=LinkImpairments())


def ideal() -> Preset:
    """The thesis's ideal simulation: commands flown at once, no wind, no noise, perfect link."""
    return Preset("ideal", MultirotorParams(), FixedWingParams(roll_max_rad=math.radians(80.0)))


def realistic() -> Preset:
    """A small quadrotor / small fixed-wing, calibrated on the SITL responses of MAVLINK.md."""
    return Preset(
        "realistic",
        MultirotorParams(
            cmd_delay_s=0.40,
            vel_tau_s=0.65,
            accel_max_mps2=3.0,
            jerk_max_mps3=None,
            vz_tau_s=0.5,
            climb_max_mps=2.5,
            sink_max_mps=1.5,
            speed_max_mps=20.0,
            yaw_rate_max_radps=math.radians(90.0),
        ),
        FixedWingParams(
            cmd_delay_s=0.10,
            roll_tau_s=0.50,
            roll_rate_max_radps=math.radians(90.0),
            roll_max_rad=math.radians(45.0),
            speed_tau_s=2.0,
            speed_cmd_delay_s=0.20,
            accel_max_mps2=2.0,
            climb_tau_s=1.0,
            climb_max_mps=4.0,
            sink_max_mps=3.0,
        ),
        Wind(mean_ned_mps=(0.0, 3.0, 0.0), gust_sigma_mps=1.0, gust_tau_s=3.0),
        LinkImpairments(
            pos_noise_m=0.5,
            alt_noise_m=0.3,
            vel_noise_mps=0.1,
            att_noise_rad=math.radians(0.5),
            downlink_latency_s=0.02,
            downlink_jitter_s=0.01,
            downlink_loss=0.01,
            uplink_latency_s=0.01,
            uplink_loss=0.01,
        ),
    )


PRESETS = {"ideal": ideal, "realistic": realistic}


# --------------------------------------------------------------------------------- helpers
def _lag(value: float, target: float, tau_s: float, dt_s: float) -> float:
    """One step of a first-order lag (exact discretisation); tau 0 jumps to the target."""
    if tau_s <= 0.0:
        return target
    return target + (value - target) * math.exp(-dt_s / tau_s)


def _clip(x: float, lo: float | None, hi: float | None) -> float:
    if lo is not None and x < lo:
        return lo
    if hi is not None and x > hi:
        return hi
    return x


def wrap_pi(angle_rad: float) -> float:
    """Wrap into [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


class DelayLine:
    """A command seen ``delay_s`` after it was given (the value in force at now - delay)."""

    def __init__(self, initial: tuple[float, ...]) -> None:
        self._items: deque[tuple[float, tuple[float, ...]]] = deque()
        self._current = initial

    def push(self, now_s: float, value: tuple[float, ...]) -> None:
        """Command ``value`` from ``now_s`` on."""
        if self._items and self._items[-1][1] == value:
            return
        self._items.append((now_s, value))

    def reset(self, value: tuple[float, ...]) -> None:
        """Forget pending commands and hold ``value`` (an internally generated target)."""
        self._items.clear()
        self._current = value

    def value_at(self, now_s: float, delay_s: float) -> tuple[float, ...]:
        """The command in force at ``now_s - delay_s``."""
        while self._items and self._items[0][0] <= now_s - delay_s + 1e-9:
            self._current = self._items.popleft()[1]
        return self._current


class GustModel:
    """First-order Gauss-Markov gusts in three axes (m/s)."""

    def __init__(self, wind: Wind) -> None:
        self.wind = wind
        self.gust_ned_mps = [0.0, 0.0, 0.0]
        self.gust_lowpass_ned_mps = [0.0, 0.0, 0.0]

    def step(self, dt_s: float, rng: np.random.Generator) -> None:
        """Advance the gusts by ``dt_s``."""
        w = self.wind
        if w.gust_sigma_mps <= 0.0:
            return
        a = math.exp(-dt_s / w.gust_tau_s)
        s = w.gust_sigma_mps * math.sqrt(1.0 - a * a)
        noise = rng.standard_normal(3)
        b = math.exp(-dt_s / w.multirotor_rejection_tau_s)
        for i in range(3):
            self.gust_ned_mps[i] = a * self.gust_ned_mps[i] + s * float(noise[i])
            lp = self.gust_lowpass_ned_mps[i]
            self.gust_lowpass_ned_mps[i] = b * lp + (1.0 - b) * self.gust_ned_mps[i]

    def total_ned_mps(self) -> tuple[float, float, float]:
        """Mean wind plus gust: what a fixed-wing drifts with."""
        m = self.wind.mean_ned_mps
        g = self.gust_ned_mps
        return (m[0] + g[0], m[1] + g[1], m[2] + g[2])

    def unrejected_ned_mps(self) -> tuple[float, float, float]:
        """The part of the wind a multirotor's position loop has not rejected yet."""
        g, lp = self.gust_ned_mps, self.gust_lowpass_ned_mps
        return (g[0] - lp[0], g[1] - lp[1], g[2] - lp[2])


# --------------------------------------------------------------------------------- multirotor
@dataclass(slots=True)
class MultirotorState:
    """Kinematic state of a multirotor (NED about home, m, m/s, rad)."""

    pos_ned_m: list[float]
    vel_ned_mps: list[float]
    accel_ne_mps2: list[float] = field(default_factory=lambda: [0.0, 0.0])
    yaw_rad: float = 0.0
    on_ground: bool = True


class MultirotorPlant:
    """Velocity-commanded point mass: dead time, first-order lag, acceleration/jerk limits."""

    def __init__(self, params: MultirotorParams, wind: Wind, state: MultirotorState) -> None:
        self.params = params
        self.state = state
        self.gusts = GustModel(wind)
        self._cmd = DelayLine((0.0, 0.0, 0.0))
        self._yaw_cmd: float | None = None

    def command_velocity(
        self, now_s: float, vel_ned_mps: tuple[float, float, float], *, external: bool
    ) -> None:
        """Command a ground velocity; an ``external`` one (from MAVLink) suffers the dead time."""
        if external:
            self._cmd.push(now_s, vel_ned_mps)
        else:
            self._cmd.reset(vel_ned_mps)

    def command_yaw(self, yaw_rad: float | None) -> None:
        """Hold a yaw angle (None: face the direction of travel)."""
        self._yaw_cmd = yaw_rad

    def step(self, now_s: float, dt_s: float, rng: np.random.Generator) -> None:
        """Advance by ``dt_s`` (``now_s`` is the end of the step)."""
        p, s = self.params, self.state
        cmd = self._cmd.value_at(now_s, p.cmd_delay_s)
        vn_c, ve_c, vd_c = cmd
        if p.speed_max_mps is not None:
            h = math.hypot(vn_c, ve_c)
            if h > p.speed_max_mps:
                vn_c, ve_c = vn_c * p.speed_max_mps / h, ve_c * p.speed_max_mps / h
        vd_c = _clip(
            vd_c,
            None if p.climb_max_mps is None else -p.climb_max_mps,
            p.sink_max_mps,
        )
        if s.on_ground and vd_c >= 0.0:
            s.vel_ned_mps = [0.0, 0.0, 0.0]
            s.accel_ne_mps2 = [0.0, 0.0]
            return
        s.on_ground = False
        vn, ve, vd = s.vel_ned_mps
        if p.vel_tau_s <= 0.0 and p.accel_max_mps2 is None:
            vn_new, ve_new = vn_c, ve_c
            an, ae = (vn_new - vn) / dt_s, (ve_new - ve) / dt_s
        else:
            tau = max(p.vel_tau_s, dt_s)
            an, ae = (vn_c - vn) / tau, (ve_c - ve) / tau
            if p.accel_max_mps2 is not None:
                a = math.hypot(an, ae)
                if a > p.accel_max_mps2:
                    an, ae = an * p.accel_max_mps2 / a, ae * p.accel_max_mps2 / a
            if p.jerk_max_mps3 is not None:
                jn, je = an - s.accel_ne_mps2[0], ae - s.accel_ne_mps2[1]
                j = math.hypot(jn, je) / dt_s
                if j > p.jerk_max_mps3:
                    k = p.jerk_max_mps3 / j
                    an, ae = s.accel_ne_mps2[0] + jn * k, s.accel_ne_mps2[1] + je * k
            # Exact lag step where the accel limit is inactive, so no overshoot at large dt.
            if p.vel_tau_s > 0.0 and math.hypot(an, ae) * tau >= math.hypot(vn_c - vn, ve_c - ve):
                vn_new = _lag(vn, vn_c, p.vel_tau_s, dt_s)
                ve_new = _lag(ve, ve_c, p.vel_tau_s, dt_s)
            else:
                vn_new, ve_new = vn + an * dt_s, ve + ae * dt_s
        vd_new = _lag(vd, vd_c, p.vz_tau_s, dt_s)
        s.accel_ne_mps2 = [an, ae]
        self.gusts.step(dt_s, rng)
        dn, de, dd = self.gusts.unrejected_ned_mps()
        s.vel_ned_mps = [vn_new, ve_new, vd_new]
        gn, ge, gd = vn_new + dn, ve_new + de, vd_new + dd
        s.pos_ned_m = [
            s.pos_ned_m[0] + gn * dt_s,
            s.pos_ned_m[1] + ge * dt_s,
            s.pos_ned_m[2] + gd * dt_s,
        ]
        if s.pos_ned_m[2] >= 0.0 and gd >= 0.0:
            s.pos_ned_m[2] = 0.0
            s.on_ground = True
            s.vel_ned_mps = [0.0, 0.0, 0.0]
        # Yaw: face the travel direction above walking pace, else hold.
        target = self._yaw_cmd
        if target is None and math.hypot(vn_new, ve_new) > 1.0:
            target = math.atan2(ve_new, vn_new)
        if target is not None:
            err = wrap_pi(target - s.yaw_rad)
            lim = p.yaw_rate_max_radps
            step = err if lim is None else _clip(err, -lim * dt_s, lim * dt_s)
            s.yaw_rad = wrap_pi(s.yaw_rad + step)

    def velocity_to(
        self,
        target_ned_m: tuple[float, float, float],
        speed_mps: float,
        dt_s: float,
        *,
        climb_mps: float | None = None,
    ) -> tuple[tuple[float, float, float], float]:
        """The autopilot's velocity toward ``target_ned_m``, arriving without overshoot.

        Cruise at ``speed_mps``, slowing within this plant's braking distance; the altitude error
        times 1/s within the climb and sink limits. Also returns the distance to the target.
        """
        s, prm = self.state, self.params
        dn, de = target_ned_m[0] - s.pos_ned_m[0], target_ned_m[1] - s.pos_ned_m[1]
        dist = math.hypot(dn, de)
        if prm.accel_max_mps2 is None and prm.vel_tau_s <= 0.0:
            v = min(speed_mps, dist / dt_s)
        else:
            a = 0.8 * (prm.accel_max_mps2 or 3.0)
            v = min(speed_mps, math.sqrt(2.0 * a * dist), dist / max(prm.vel_tau_s, dt_s))
        vn, ve = (dn / dist * v, de / dist * v) if dist > 1e-6 else (0.0, 0.0)
        dz = target_ned_m[2] - s.pos_ned_m[2]
        climb = climb_mps or prm.climb_max_mps or 2.5
        vd = max(-climb, min(prm.sink_max_mps or 1.5, 1.0 * dz))
        return (vn, ve, vd), math.hypot(dist, dz)

    def ground_velocity_ned_mps(self) -> tuple[float, float, float]:
        """Velocity over ground, including the unrejected gust."""
        v = self.state.vel_ned_mps
        d = self.gusts.unrejected_ned_mps()
        return (v[0] + d[0], v[1] + d[1], v[2] + d[2])

    def attitude_rad(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw from the horizontal acceleration (tilt = acceleration / g)."""
        s = self.state
        an, ae = s.accel_ne_mps2
        cy, sy = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        a_fwd = an * cy + ae * sy
        a_right = -an * sy + ae * cy
        return (math.atan2(a_right, GRAVITY_MPS2), -math.atan2(a_fwd, GRAVITY_MPS2), s.yaw_rad)


# --------------------------------------------------------------------------------- fixed-wing
@dataclass(slots=True)
class FixedWingState:
    """Kinematic state of a fixed-wing (NED about home, m, m/s, rad)."""

    pos_ned_m: list[float]
    heading_rad: float
    airspeed_mps: float
    climb_mps: float = 0.0
    roll_rad: float = 0.0
    on_ground: bool = True


class FixedWingPlant:
    """Coordinated-turn point mass: roll lag, turn rate g tan(roll) / V, airspeed and climb lags."""

    def __init__(self, params: FixedWingParams, wind: Wind, state: FixedWingState) -> None:
        self.params = params
        self.state = state
        self.gusts = GustModel(wind)
        self._roll = DelayLine((0.0,))
        self._speed = DelayLine((state.airspeed_mps,))
        self._climb = DelayLine((0.0,))
        self.throttle_on = False

    def command(
        self,
        now_s: float,
        *,
        roll_rad: float,
        airspeed_mps: float,
        climb_mps: float,
    ) -> None:
        """Command bank angle, airspeed and climb rate (each suffers its dead time)."""
        p = self.params
        self._roll.push(now_s, (_clip(roll_rad, -p.roll_max_rad, p.roll_max_rad),))
        self._speed.push(now_s, (_clip(airspeed_mps, p.airspeed_min_mps, p.airspeed_max_mps),))
        self._climb.push(
            now_s,
            (
                _clip(
                    climb_mps, None if p.sink_max_mps is None else -p.sink_max_mps, p.climb_max_mps
                ),
            ),
        )

    def step(self, now_s: float, dt_s: float, rng: np.random.Generator) -> None:
        """Advance by ``dt_s`` (``now_s`` is the end of the step)."""
        p, s = self.params, self.state
        if s.on_ground and not self.throttle_on:
            return
        (roll_c,) = self._roll.value_at(now_s, p.cmd_delay_s)
        (speed_c,) = self._speed.value_at(now_s, p.speed_cmd_delay_s)
        (climb_c,) = self._climb.value_at(now_s, p.cmd_delay_s)
        if s.on_ground:
            # Take-off run: accelerate; lift off at the minimum airspeed.
            roll_c, climb_c = 0.0, 0.0
            if s.airspeed_mps >= p.airspeed_min_mps:
                s.on_ground = False
        roll_new = _lag(s.roll_rad, roll_c, p.roll_tau_s, dt_s)
        if p.roll_rate_max_radps is not None:
            lim = p.roll_rate_max_radps * dt_s
            roll_new = s.roll_rad + _clip(roll_new - s.roll_rad, -lim, lim)
        speed_new = _lag(s.airspeed_mps, speed_c, p.speed_tau_s, dt_s)
        if p.accel_max_mps2 is not None:
            lim = p.accel_max_mps2 * dt_s
            speed_new = s.airspeed_mps + _clip(speed_new - s.airspeed_mps, -lim, lim)
        climb_new = _lag(s.climb_mps, climb_c, p.climb_tau_s, dt_s)
        if s.on_ground:
            speed_new = s.airspeed_mps + 3.0 * dt_s
            climb_new = 0.0
        s.roll_rad, s.airspeed_mps, s.climb_mps = roll_new, speed_new, climb_new
        v = max(speed_new, 1.0)
        s.heading_rad = wrap_pi(s.heading_rad + GRAVITY_MPS2 * math.tan(roll_new) / v * dt_s)
        self.gusts.step(dt_s, rng)
        wn, we, wd = self.gusts.total_ned_mps() if not s.on_ground else (0.0, 0.0, 0.0)
        vh = math.sqrt(max(speed_new * speed_new - climb_new * climb_new, 0.0))
        s.pos_ned_m = [
            s.pos_ned_m[0] + (vh * math.cos(s.heading_rad) + wn) * dt_s,
            s.pos_ned_m[1] + (vh * math.sin(s.heading_rad) + we) * dt_s,
            s.pos_ned_m[2] + (-climb_new + wd) * dt_s,
        ]
        if s.pos_ned_m[2] > 0.0:
            s.pos_ned_m[2] = 0.0
            s.climb_mps = max(s.climb_mps, 0.0)

    def ground_velocity_ned_mps(self) -> tuple[float, float, float]:
        """Velocity over ground (air velocity plus wind)."""
        s = self.state
        if s.on_ground and not self.throttle_on:
            return (0.0, 0.0, 0.0)
        wn, we, wd = self.gusts.total_ned_mps() if not s.on_ground else (0.0, 0.0, 0.0)
        vh = math.sqrt(max(s.airspeed_mps**2 - s.climb_mps**2, 0.0))
        return (
            vh * math.cos(s.heading_rad) + wn,
            vh * math.sin(s.heading_rad) + we,
            -s.climb_mps + wd,
        )

    def attitude_rad(self) -> tuple[float, float, float]:
        """Roll, pitch (flight-path angle), yaw (heading)."""
        s = self.state
        gamma = math.asin(_clip(s.climb_mps / max(s.airspeed_mps, 1.0), -1.0, 1.0))
        return (s.roll_rad, gamma, s.heading_rad)
