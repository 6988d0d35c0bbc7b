"""A simulated autopilot that speaks MAVLink 2, sans I/O: feed it bytes and time, take bytes out.

Like h11, the core owns no socket and no clock. The I/O shell (``sim.vehicle.process``) or a test
calls :meth:`VehicleCore.receive_data` with the bytes that arrived, :meth:`VehicleCore.advance`
with the current time (any monotonic seconds: real or virtual), and sends what
:meth:`VehicleCore.data_to_send` returns, one MAVLink message per item. Everything the vehicle
does is a deterministic function of those calls and the seeded ``numpy.random.Generator``.

Frames: the plant works in NED metres about home; the wire carries WGS-84 degE7, altitude mm MSL
(GLOBAL_POSITION_INT.alt) and above home (relative_alt), velocities cm/s NED.

Rules (the protocol facts of shared MAVLINK.md; every one has a conformance test):

1.  HEARTBEAT goes out at 1 Hz with the personality's MAV_TYPE/MAV_AUTOPILOT, base_mode with
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (and SAFETY_ARMED when armed), custom_mode = mode number
    (ArduPilot) or main_mode << 16 | sub_mode << 24 (PX4). MAV_SYSID is configurable.
2.  ArduPilot streams nothing but HEARTBEAT until asked: MAV_CMD_SET_MESSAGE_INTERVAL (511;
    p1 message id, p2 interval us, -1 off, 0 default) is ACKed at once and the stream starts.
    A rate above the personality's cap (plane 25 Hz) is ACKed but delivered at the cap.
    MAV_CMD_REQUEST_MESSAGE (512) sends one message. PX4 streams its default set unasked.
3.  Mode changes: MAV_CMD_DO_SET_MODE (p1 = 1 custom, p2 = mode number; PX4 p2 main, p3 sub)
    or SET_MODE. The ACK and a HEARTBEAT with the new mode leave together ``command_ack_s``
    (5-33 ms) after the request. An unknown mode is FAILED; AUTO without a mission is FAILED;
    PX4 OFFBOARD without a setpoint in the last ``offboard_proof_s`` is TEMPORARILY_REJECTED.
4.  Arming: MAV_CMD_COMPONENT_ARM_DISARM p1 = 1 is FAILED until ``arm_ready_s`` after boot
    (clients retry until ACCEPTED), then ACCEPTED.
5.  Missions: MISSION_COUNT -> MISSION_REQUEST_INT per item -> MISSION_ITEM_INT -> MISSION_ACK.
    AUTO flies the mission; MISSION_CURRENT shows the item being flown and advances; DO_JUMP
    repeats. Re-entering AUTO resumes the current item ``mission_resume_s`` after the switch.
6.  Copter GUIDED: SET_POSITION_TARGET_GLOBAL_INT (frames 5, 6) and _LOCAL_NED (frames 1, 8, 9)
    with type_mask 0x0DC7 command a NED velocity (BODY frames rotate it by yaw), 0x0DF8 a
    position. Targets outside GUIDED are ignored. ``guided_timeout_s`` (GUID_TIMEOUT, 3 s) after
    the last velocity setpoint the copter brakes to a stop by itself. MAV_CMD_NAV_TAKEOFF
    (p7 altitude above home) needs GUIDED and armed. MAV_CMD_DO_REPOSITION (COMMAND_INT only)
    flies to a point, switching to GUIDED when p2 has MAV_DO_REPOSITION_FLAGS_CHANGE_MODE.
7.  Plane GUIDED: SET_POSITION_TARGET_GLOBAL_INT changes the altitude target only (lat/lon
    ignored). COMMAND_INT only (COMMAND_LONG gets COMMAND_INT_ONLY), and FAILED outside GUIDED:
    MAV_CMD_GUIDED_CHANGE_HEADING (43002; p1 0 course over ground, 1 heading, 4 cancel; p2 deg in
    [0, 360); p3 lateral acceleration limit, at least 0.05 m/s^2), _CHANGE_SPEED (43000; p1 must
    be 0 = airspeed, p2 within the airspeed limits, else DENIED), _CHANGE_ALTITUDE (43001;
    frames 0/3/5/6, z neither 0 nor -1; p3 = 0 climbs at once, p3 > 0 re-slews the target from
    the *current* altitude every 20 ms loop so the plane barely climbs). After _CHANGE_ALTITUDE
    the slewed altitude owns the target until the next mode change: later
    SET_POSITION_TARGET_GLOBAL_INT / DO_REPOSITION altitudes are ignored (a later
    _CHANGE_ALTITUDE replaces it). SET_ATTITUDE_TARGET (type_mask 0b00000111: quaternion and
    thrust used) flies the commanded roll/pitch; ``attitude_timeout_s`` after the last one GUIDED
    navigation resumes.
8.  PX4: OFFBOARD (main mode 6) flies SET_POSITION_TARGET_LOCAL_NED velocity/position setpoints;
    setpoints are taken in any mode (proof of life) but flown only in OFFBOARD; with none for
    ``offboard_loss_s`` the vehicle fails safe to AUTO.LOITER (a mode change it makes itself).
9.  Every command is answered with one COMMAND_ACK addressed to its sender; an unknown command
    is UNSUPPORTED. Messages addressed to another system id are ignored.
10. Configured ADS-B traffic is forwarded as ADSB_VEHICLE at ``traffic_rate_hz`` unasked, as
    ArduPilot forwards what its receiver hears.
11. Link impairments (:class:`sim.vehicle.plant.LinkImpairments`): each outgoing message may be
    lost or delayed (order kept); each incoming chunk may be lost or delayed; telemetry carries
    noise. Time stamps (time_boot_ms) are those of the sampled state, not of delivery.
"""

from __future__ import annotations

import heapq
import itertools
import math
import struct
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.vehicle.mission import (
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_INT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    GeoPoint,
    MissionItem,
    MissionRunner,
    Route,
    Upload,
)
from sim.vehicle.personality import (
    ARDUCOPTER,
    Behaviour,
    Mode,
    Personality,
    px4_custom_mode,
)
from sim.vehicle.plant import (
    GRAVITY_MPS2,
    FixedWingPlant,
    FixedWingState,
    MultirotorPlant,
    MultirotorState,
    Preset,
    ideal,
    wrap_pi,
)

M = mavlink
TYPE_MASK_VELOCITY = 0x0DC7
TYPE_MASK_POSITION = 0x0DF8
_IGNORE_POS = 0b111
_IGNORE_VEL = 0b111000
_BASE_CUSTOM = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
_HEADING_COG, _HEADING_HDG, _HEADING_DEFAULT = 0, 1, 4


# --------------------------------------------------------------------------------- config
@dataclass(frozen=True, slots=True)
class AutopilotTimings:
    """Protocol-level timings of the autopilot (the same in every plant preset)."""

    command_ack_s: float = 0.012
    """COMMAND_ACK (and the HEARTBEAT showing a new mode) after the request: 5-33 ms on SITL."""
    guided_timeout_s: float = 3.0
    """ArduCopter GUID_TIMEOUT: velocity setpoints older than this are replaced by a stop."""
    attitude_timeout_s: float = 3.0
    """ArduPlane: SET_ATTITUDE_TARGET older than this hands back to GUIDED navigation."""
    mission_resume_s: float = 0.3
    """Re-entering AUTO: the mission item is re-started this long after the switch."""
    arm_ready_s: float = 0.0
    """Pre-arm checks fail until this long after boot."""
    offboard_loss_s: float = 1.0
    """PX4 COM_OF_LOSS_T."""
    offboard_proof_s: float = 1.0
    """PX4 accepts OFFBOARD only with a setpoint this recent."""
    plane_loop_dt_s: float = 0.02
    """ArduPlane's 50 Hz loop (the CHANGE_ALTITUDE creep step)."""


@dataclass(frozen=True, slots=True)
class TrafficTarget:
    """A non-cooperative aircraft the vehicle's ADS-B receiver hears (flies straight)."""

    icao_address: int
    callsign: str
    start: GeoPoint
    course_deg: float
    speed_mps: float
    climb_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class VehicleConfig:
    """Everything that makes one simulated vehicle."""

    personality: Personality = ARDUCOPTER
    system_id: int = 1
    component_id: int = 1
    home: GeoPoint = field(default_factory=lambda: GeoPoint(35.0, -117.0, 600.0))
    preset: Preset = field(default_factory=ideal)
    timings: AutopilotTimings = field(default_factory=AutopilotTimings)
    cruise_speed_mps: float = 14.0
    """Copter WPNAV_SPEED / plane AIRSPEED_CRUISE."""
    route: Route | None = None
    start_in_auto: bool = False
    """Start armed, airborne at the route's first waypoint, in the mission mode, heading for the
    second waypoint (needs a route)."""
    physics_dt_s: float = 0.02
    loiter_radius_m: float = 60.0
    rtl_alt_m: float = 30.0
    takeoff_alt_m: float = 30.0
    traffic: tuple[TrafficTarget, ...] = ()
    traffic_rate_hz: float = 1.0

    def __post_init__(self) -> None:
        if not 1 <= self.system_id <= 255:
            raise ValueError("system_id must be in 1..255")
        if self.start_in_auto and self.route is None:
            raise ValueError("start_in_auto needs a route")
        if not (self.physics_dt_s > 0.0 and self.cruise_speed_mps > 0.0):
            raise ValueError("physics_dt_s and cruise_speed_mps must be > 0")


@dataclass(frozen=True, slots=True)
class Truth:
    """The simulated vehicle's true state (for tests and logs; the wire carries noisy copies)."""

    t_s: float
    boot_ms: int
    pos_ned_m: tuple[float, float, float]
    vel_ned_mps: tuple[float, float, float]
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    airspeed_mps: float
    mode: str
    armed: bool
    mission_seq: int
    on_ground: bool


@dataclass(slots=True)
class _Guided:
    """GUIDED/OFFBOARD targets (copter and plane fields)."""

    kind: str = "idle"  # copter: idle | velocity | position | takeoff | stopping
    vel_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_time_s: float = -math.inf
    point_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Plane only:
    heading_rad: float | None = None
    heading_is_cog: bool = True
    lat_accel_limit_mps2: float = 0.05
    airspeed_mps: float = 14.0
    alt_target_up_m: float = 0.0
    alt_final_up_m: float = 0.0
    alt_creep_mps: float = 0.0
    alt_owned: bool = False
    att_until_s: float = -math.inf
    att_roll_rad: float = 0.0
    att_pitch_rad: float = 0.0
    att_thrust: float | None = None


# --------------------------------------------------------------------------------- the core
class VehicleCore:
    """One simulated vehicle; see the module docstring for the rules it follows."""

    def __init__(
        self,
        config: VehicleConfig,
        *,
        rng: np.random.Generator,
        now_s: float,
        unix_time_s: float = 1.75e9,
    ) -> None:
        self.config = config
        self.personality = config.personality
        self.rng = rng
        self._boot_s = now_s
        self._unix_at_boot = unix_time_s
        self._t = now_s  # time up to which physics has run
        self._now = now_s
        self._packer = M.MAVLink(None, srcSystem=config.system_id, srcComponent=config.component_id)
        self._parser = M.MAVLink(None)
        self._parser.robust_parsing = True
        self._outbox: deque[tuple[float, bytes]] = deque()
        self._last_delivery_s = -math.inf
        self._inbox: deque[tuple[float, bytes]] = deque()
        self._timers: list[tuple[float, int, Callable[[], None]]] = []
        self._tick = itertools.count()
        self.counters: dict[str, int] = {}
        home = config.home
        self._home = home
        self.armed = False
        p = self.personality
        self._mode: Mode = p.mode_named(p.boot_mode)
        self.mode_changes: list[tuple[float, str, str]] = []
        """(time, new mode, who: 'command' | 'autopilot' | 'pilot')."""
        # Streams: message id -> (interval s, next due time).
        self._streams: dict[int, list[float]] = {0: [1.0, now_s]}
        if p.is_px4:
            for msg_id, hz in _PX4_DEFAULT_STREAMS.items():
                self._streams[msg_id] = [1.0 / hz, now_s]
        self._traffic_next_s = now_s if config.traffic else math.inf
        # Missions.
        self._items: list[MissionItem] = []
        self._upload: Upload | None = None
        self._runner = MissionRunner([], first_seq=self._first_seq)
        self._reached_seq = -1
        if config.route is not None:
            self._load_mission(config.route.mission(home=home, with_home=p.mission_has_home))
        self._params = _default_params(config)
        self._guided = _Guided(airspeed_mps=config.cruise_speed_mps)
        self._hold_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._resume_at_s = -math.inf
        self._rtl_phase = "climb"
        self._nav_roll = 0.0
        self._prev_wp_ned: tuple[float, float, float] | None = None
        self._offboard_last_s = -math.inf
        self._pos_err = [0.0, 0.0, 0.0]
        self._geo_cache: tuple[float, tuple[float, float, float]] | None = None
        self._build_plant()

    # ------------------------------------------------------------------ I/O facing
    def receive_data(self, data: bytes, now_s: float) -> None:
        """Bytes from a client (one datagram or any chunk of a stream)."""
        link = self.config.preset.link
        if link.uplink_loss > 0.0 and self.rng.random() < link.uplink_loss:
            self._count("uplink_lost")
            return
        self._inbox.append((now_s + link.uplink_latency_s, bytes(data)))
        self.advance(now_s)

    def advance(self, now_s: float) -> None:
        """Run everything that is due up to ``now_s``, in time order."""
        if now_s < self._now:
            return
        dt = self.config.physics_dt_s
        while True:
            t_phys = self._t + dt
            t_in = self._inbox[0][0] if self._inbox else math.inf
            t_timer = self._timers[0][0] if self._timers else math.inf
            t_stream = self._next_stream_s()
            t_next = min(t_phys, t_in, t_timer, t_stream)
            if t_next > now_s + 1e-12:
                break
            self._now = max(self._now, t_next)
            if t_in == t_next:
                self._handle_bytes(self._inbox.popleft()[1])
            elif t_timer == t_next:
                _, _, action = heapq.heappop(self._timers)
                action()
            elif t_phys == t_next:
                self._t = t_phys
                self._physics_step(t_phys, dt)
            else:
                self._emit_due_streams(t_next)
        self._now = now_s

    def data_to_send(self, now_s: float) -> list[bytes]:
        """Messages due for delivery by ``now_s`` (one packed MAVLink message each)."""
        out: list[bytes] = []
        while self._outbox and self._outbox[0][0] <= now_s + 1e-12:
            out.append(self._outbox.popleft()[1])
        return out

    def next_deadline_s(self) -> float:
        """When :meth:`advance` next has something to do (or output becomes due)."""
        return min(
            self._t + self.config.physics_dt_s,
            self._inbox[0][0] if self._inbox else math.inf,
            self._timers[0][0] if self._timers else math.inf,
            self._next_stream_s(),
            self._outbox[0][0] if self._outbox else math.inf,
        )

    # ------------------------------------------------------------------ test/pilot hooks
    @property
    def mode_name(self) -> str:
        """The current flight mode's name."""
        return self._mode.name

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode of the current mode."""
        return self._mode.number

    def pilot_set_mode(self, name: str) -> None:
        """Someone other than the MAVLink client changes the mode (RC switch, failsafe)."""
        self._set_mode(self.personality.mode_named(name), who="pilot")

    def truth(self) -> Truth:
        """The true state now."""
        lat, lon, alt = self._geodetic()
        roll, pitch, yaw = self._plant_attitude()
        pos = self._plant_pos()
        vel = self._ground_vel()
        return Truth(
            t_s=self._t,
            boot_ms=self._boot_ms(),
            pos_ned_m=(pos[0], pos[1], pos[2]),
            vel_ned_mps=vel,
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            airspeed_mps=self._airspeed(),
            mode=self._mode.name,
            armed=self.armed,
            mission_seq=self._runner.current_seq,
            on_ground=self._on_ground(),
        )

    @property
    def mission_items(self) -> list[MissionItem]:
        """The mission held by the vehicle."""
        return list(self._items)

    def stream_interval_s(self, msg_id: int) -> float | None:
        """The interval a message is delivered at, None if not streamed."""
        s = self._streams.get(msg_id)
        return None if s is None else s[0]

    # ------------------------------------------------------------------ plant
    @property
    def _first_seq(self) -> int:
        return 1 if self.personality.mission_has_home else 0

    def _build_plant(self) -> None:
        cfg, pre = self.config, self.config.preset
        start_ned = [0.0, 0.0, 0.0]
        course = 0.0
        airborne = False
        if cfg.start_in_auto and cfg.route is not None:
            r = cfg.route
            a = self._to_ned(r.a.lat_deg, r.a.lon_deg, self._home.alt_msl_m + r.alt_rel_m)
            b = self._to_ned(r.b.lat_deg, r.b.lon_deg, self._home.alt_msl_m + r.alt_rel_m)
            start_ned = list(a)
            course = math.atan2(b[1] - a[1], b[0] - a[0])
            airborne = True
        self._fw: FixedWingPlant | None = None
        self._mr: MultirotorPlant | None = None
        if self.personality.fixed_wing:
            self._fw = FixedWingPlant(
                pre.fixed_wing,
                pre.wind,
                FixedWingState(
                    pos_ned_m=start_ned,
                    heading_rad=course,
                    airspeed_mps=cfg.cruise_speed_mps if airborne else 0.0,
                    on_ground=not airborne,
                ),
            )
            self._fw._speed.reset((cfg.cruise_speed_mps,))
            self._fw.throttle_on = airborne
        else:
            v = cfg.cruise_speed_mps if airborne else 0.0
            vel = [v * math.cos(course), v * math.sin(course), 0.0]
            self._mr = MultirotorPlant(
                pre.multirotor,
                pre.wind,
                MultirotorState(
                    pos_ned_m=start_ned, vel_ned_mps=vel, yaw_rad=course, on_ground=not airborne
                ),
            )
            self._mr.command_velocity(self._t, (vel[0], vel[1], vel[2]), external=False)
        if airborne:
            self.armed = True
            self._mode = self.personality.mode_named(self.personality.mission_mode)
            # Heading for the second waypoint.
            self._runner.set_current(self._first_seq + 2)
            self._prev_wp_ned = (start_ned[0], start_ned[1], start_ned[2])

    def _plant_pos(self) -> list[float]:
        if self._fw is not None:
            return self._fw.state.pos_ned_m
        assert self._mr is not None
        return self._mr.state.pos_ned_m

    def _ground_vel(self) -> tuple[float, float, float]:
        if self._fw is not None:
            return self._fw.ground_velocity_ned_mps()
        assert self._mr is not None
        return self._mr.ground_velocity_ned_mps()

    def _plant_attitude(self) -> tuple[float, float, float]:
        if self._fw is not None:
            return self._fw.attitude_rad()
        assert self._mr is not None
        return self._mr.attitude_rad()

    def _airspeed(self) -> float:
        if self._fw is not None:
            return self._fw.state.airspeed_mps
        v = self._ground_vel()
        return math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)

    def _on_ground(self) -> bool:
        if self._fw is not None:
            return self._fw.state.on_ground
        assert self._mr is not None
        return self._mr.state.on_ground

    def _to_ned(self, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
        h = self._home
        n, e, d = pymap3d.geodetic2ned(lat, lon, alt, h.lat_deg, h.lon_deg, h.alt_msl_m)
        return (float(n), float(e), float(d))

    def _geodetic(self) -> tuple[float, float, float]:
        if self._geo_cache is not None and self._geo_cache[0] == self._t:
            return self._geo_cache[1]
        p = self._plant_pos()
        h = self._home
        lat, lon, alt = pymap3d.ned2geodetic(p[0], p[1], p[2], h.lat_deg, h.lon_deg, h.alt_msl_m)
        geo = (float(lat), float(lon), float(alt))
        self._geo_cache = (self._t, geo)
        return geo

    def _boot_ms(self) -> int:
        return round((self._t - self._boot_s) * 1000.0) & 0xFFFFFFFF

    # ------------------------------------------------------------------ physics and guidance
    def _physics_step(self, t: float, dt: float) -> None:
        if (
            self.personality.is_px4
            and self._mode.behaviour is Behaviour.GUIDED
            and t - self._offboard_last_s > self.config.timings.offboard_loss_s
        ):
            # PX4 offboard loss failsafe (COM_OF_LOSS_T): Hold, decided by the autopilot.
            self._set_mode(self.personality.mode_named(self.personality.hold_mode), "autopilot")
        if self._fw is not None:
            self._plane_guidance(t, dt)
            self._fw.step(t, dt, self.rng)
        else:
            self._copter_guidance(t, dt)
            assert self._mr is not None
            self._mr.step(t, dt, self.rng)
            if self._mr.state.on_ground and self.armed and self._mode.behaviour is Behaviour.LAND:
                self.armed = False

    # Copter ----------------------------------------------------------------
    def _stopping_point(self) -> tuple[float, float, float]:
        assert self._mr is not None
        s = self._mr.state
        a = self._mr.params.accel_max_mps2
        vn, ve, _ = s.vel_ned_mps
        v = math.hypot(vn, ve)
        k = 0.0 if a is None or v < 1e-6 else v / (2.0 * a)
        return (s.pos_ned_m[0] + vn * k, s.pos_ned_m[1] + ve * k, s.pos_ned_m[2])

    def _fly_to(
        self,
        target: tuple[float, float, float],
        speed_mps: float,
        dt: float,
        *,
        climb_mps: float | None = None,
    ) -> tuple[tuple[float, float, float], float]:
        """Velocity toward ``target`` that arrives without overshoot; and the distance to it."""
        assert self._mr is not None
        return self._mr.velocity_to(target, speed_mps, dt, climb_mps=climb_mps)

    def _copter_guidance(self, t: float, dt: float) -> None:
        mr = self._mr
        assert mr is not None
        b = self._mode.behaviour
        cruise = self._runner.speed_override_mps or self._param("WPNAV_SPEED") / 100.0
        if not self.armed:
            mr.command_velocity(t, (0.0, 0.0, 0.0), external=False)
            return
        if b is Behaviour.MISSION:
            if t < self._resume_at_s:
                return
            item = self._runner.current()
            if item is None:
                vel, _ = self._fly_to(self._hold_ned, cruise, dt)
                mr.command_velocity(t, vel, external=False)
                return
            target = self._item_ned(item)
            if item.command == MAV_CMD_NAV_TAKEOFF:
                pos = mr.state.pos_ned_m
                tgt = (pos[0], pos[1], target[2])
                vel, dist = self._fly_to(tgt, cruise, dt)
                mr.command_velocity(t, vel, external=False)
                if -pos[2] >= -target[2] - 1.0:
                    self._item_reached()
            elif item.command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._set_mode(self.personality.mode_named(self.personality.rtl_mode), "autopilot")
            elif item.command == MAV_CMD_NAV_LAND:
                mr.command_velocity(t, (0.0, 0.0, 1.0), external=False)
            else:
                vel, dist = self._fly_to(target, cruise, dt)
                mr.command_velocity(t, vel, external=False)
                if dist < 2.0 and item.command != MAV_CMD_NAV_LOITER_UNLIM:
                    self._hold_ned = target
                    self._item_reached()
        elif b is Behaviour.GUIDED:
            self._copter_guided(t, dt, cruise)
        elif b is Behaviour.HOLD or b is Behaviour.MANUAL:
            vel, _ = self._fly_to(self._hold_ned, cruise, dt)
            mr.command_velocity(t, vel, external=False)
        elif b is Behaviour.BRAKE:
            mr.command_velocity(t, (0.0, 0.0, 0.0), external=False)
            if math.hypot(*mr.state.vel_ned_mps[:2]) < 0.1:
                self._hold_ned = _point(mr.state.pos_ned_m)
        elif b is Behaviour.TAKEOFF:
            pos = mr.state.pos_ned_m
            alt = self._param_or("MIS_TAKEOFF_ALT", self.config.takeoff_alt_m)
            vel, _ = self._fly_to((pos[0], pos[1], -alt), cruise, dt)
            mr.command_velocity(t, vel, external=False)
            if -pos[2] >= alt - 0.5:
                self._hold_ned = (pos[0], pos[1], -alt)
                self._set_mode(self.personality.mode_named(self.personality.hold_mode), "autopilot")
        elif b is Behaviour.RTL:
            self._copter_rtl(t, dt, cruise)
        elif b is Behaviour.LAND:
            pos = mr.state.pos_ned_m
            vel, _ = self._fly_to((self._hold_ned[0], self._hold_ned[1], pos[2]), cruise, dt)
            mr.command_velocity(t, (vel[0], vel[1], 1.0), external=False)

    def _copter_guided(self, t: float, dt: float, cruise: float) -> None:
        mr = self._mr
        assert mr is not None
        g = self._guided
        if g.kind == "velocity":
            timeout = self._param_or("GUID_TIMEOUT", self.config.timings.guided_timeout_s)
            if t - g.vel_time_s > timeout and not self.personality.is_px4:
                g.kind = "stopping"
            else:
                mr.command_velocity(t, g.vel_ned_mps, external=True)
                return
        if g.kind == "stopping":
            mr.command_velocity(t, (0.0, 0.0, 0.0), external=False)
            if math.hypot(*mr.state.vel_ned_mps[:2]) < 0.05:
                g.kind = "idle"
                g.point_ned_m = _point(mr.state.pos_ned_m)
            return
        if g.kind in ("position", "idle", "takeoff"):
            climb = _TAKEOFF_CLIMB_MPS if g.kind == "takeoff" else None
            vel, _ = self._fly_to(g.point_ned_m, cruise, dt, climb_mps=climb)
            mr.command_velocity(t, vel, external=False)

    def _copter_rtl(self, t: float, dt: float, cruise: float) -> None:
        mr = self._mr
        assert mr is not None
        pos = mr.state.pos_ned_m
        rtl_alt = max(self.config.rtl_alt_m, -pos[2])
        if self._rtl_phase == "climb":
            vel, _ = self._fly_to((pos[0], pos[1], -rtl_alt), cruise, dt)
            mr.command_velocity(t, vel, external=False)
            if -pos[2] >= self.config.rtl_alt_m - 0.5:
                self._rtl_phase = "return"
        elif self._rtl_phase == "return":
            vel, dist = self._fly_to((0.0, 0.0, pos[2]), cruise, dt)
            mr.command_velocity(t, vel, external=False)
            if dist < 2.0:
                self._rtl_phase = "land"
        else:
            vel, _ = self._fly_to((0.0, 0.0, pos[2]), cruise, dt)
            mr.command_velocity(t, (vel[0], vel[1], 1.0), external=False)
            if mr.state.on_ground:
                self.armed = False

    # Plane -----------------------------------------------------------------
    def _plane_course(self, use_cog: bool) -> float:
        fw = self._fw
        assert fw is not None
        if use_cog:
            vn, ve, _ = fw.ground_velocity_ned_mps()
            if math.hypot(vn, ve) > 1.0:
                return math.atan2(ve, vn)
        return fw.state.heading_rad

    def _orbit_course(self, center: tuple[float, float, float]) -> float:
        fw = self._fw
        assert fw is not None
        p = fw.state.pos_ned_m
        dn, de = p[0] - center[0], p[1] - center[1]
        d = math.hypot(dn, de)
        r = self.config.loiter_radius_m
        if d < 1e-3:
            return fw.state.heading_rad
        theta = math.atan2(de, dn)  # bearing of the aircraft seen from the centre
        # Clockwise orbit: tangent theta + 90 deg, turned inward when outside the circle.
        return theta + math.pi / 2.0 + math.atan(2.0 * (d - r) / r)

    def _plane_guidance(self, t: float, dt: float) -> None:
        fw = self._fw
        assert fw is not None
        s = fw.state
        b = self._mode.behaviour
        cfg = self.config
        cruise = self._runner.speed_override_mps or self._param("AIRSPEED_CRUISE")
        roll_max = fw.params.roll_max_rad
        bank_limit = roll_max
        course_target: float | None = None
        use_cog = True
        alt_up = -s.pos_ned_m[2]
        alt_target = alt_up
        airspeed = cruise
        climb_full = False
        if self.armed and (b is not Behaviour.WINGS_LEVEL or not s.on_ground):
            fw.throttle_on = True
        if not self.armed:
            fw.throttle_on = False
        if b is Behaviour.MISSION and t >= self._resume_at_s:
            item = self._runner.current()
            if item is None:
                course_target = self._orbit_course(self._hold_ned)
                alt_target = -self._hold_ned[2]
            elif item.command == MAV_CMD_NAV_TAKEOFF:
                course_target = s.heading_rad if s.on_ground else self._plane_course(True)
                alt_target = -self._item_ned(item)[2]
                climb_full = True
                if alt_up >= alt_target - 2.0:
                    self._item_reached()
            elif item.command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._set_mode(self.personality.mode_named(self.personality.rtl_mode), "autopilot")
            else:
                wp = self._item_ned(item)
                p = s.pos_ned_m
                course_target = math.atan2(wp[1] - p[1], wp[0] - p[0])
                alt_target = -wp[2]
                dist = math.hypot(wp[0] - p[0], wp[1] - p[1])
                passed = False
                if self._prev_wp_ned is not None:
                    ln, le = wp[0] - self._prev_wp_ned[0], wp[1] - self._prev_wp_ned[1]
                    leg = math.hypot(ln, le)
                    if leg > 1.0:
                        along = (
                            (p[0] - self._prev_wp_ned[0]) * ln + (p[1] - self._prev_wp_ned[1]) * le
                        ) / leg
                        passed = along >= leg
                if (dist < 20.0 or passed) and item.command != MAV_CMD_NAV_LOITER_UNLIM:
                    self._prev_wp_ned = wp
                    self._hold_ned = wp
                    self._item_reached()
        elif b is Behaviour.MISSION:
            return  # the mission restarts after mission_resume_s: keep the last commands
        elif b is Behaviour.GUIDED:
            g = self._guided
            airspeed = g.airspeed_mps
            if g.heading_rad is not None:
                course_target = g.heading_rad
                use_cog = g.heading_is_cog
                bank_limit = min(math.atan(g.lat_accel_limit_mps2 / GRAVITY_MPS2), roll_max)
            else:
                course_target = self._orbit_course(g.point_ned_m)
            if g.alt_creep_mps > 0.0:
                # ArduPlane re-slews from the current altitude every loop (MAVLINK.md).
                step = g.alt_creep_mps * cfg.timings.plane_loop_dt_s
                err = g.alt_final_up_m - alt_up
                g.alt_target_up_m = alt_up + math.copysign(min(step, abs(err)), err)
            alt_target = g.alt_target_up_m
            if t < g.att_until_s:
                roll_c = g.att_roll_rad
                climb_c = s.airspeed_mps * math.sin(g.att_pitch_rad)
                if g.att_thrust is not None:
                    prm = fw.params
                    airspeed = prm.airspeed_min_mps + g.att_thrust * (
                        prm.airspeed_max_mps - prm.airspeed_min_mps
                    )
                self._nav_roll = s.roll_rad
                fw.command(t, roll_rad=roll_c, airspeed_mps=airspeed, climb_mps=climb_c)
                return
        elif b is Behaviour.HOLD:
            course_target = self._orbit_course(self._hold_ned)
            alt_target = -self._hold_ned[2]
        elif b is Behaviour.RTL:
            home = (0.0, 0.0, -cfg.rtl_alt_m)
            p = s.pos_ned_m
            if math.hypot(p[0], p[1]) > 2.0 * cfg.loiter_radius_m:
                course_target = math.atan2(-p[1], -p[0])
            else:
                course_target = self._orbit_course(home)
            alt_target = cfg.rtl_alt_m
        elif b is Behaviour.TAKEOFF:
            alt_target = cfg.takeoff_alt_m
            climb_full = True
            if alt_up >= cfg.takeoff_alt_m - 2.0 or self._hold_ned != (0.0, 0.0, 0.0):
                if self._hold_ned == (0.0, 0.0, 0.0):
                    self._hold_ned = (s.pos_ned_m[0], s.pos_ned_m[1], -cfg.takeoff_alt_m)
                course_target = self._orbit_course(self._hold_ned)
                climb_full = False
            else:
                course_target = s.heading_rad
        # Heading controller: bank proportional to the course error, through the nav lag.
        if course_target is None:
            roll_raw = 0.0
        else:
            err = wrap_pi(course_target - self._plane_course(use_cog))
            roll_raw = max(-bank_limit, min(bank_limit, 1.0 * err))
        tau_nav = _PLANE_NAV_TAU_S if fw.params.roll_tau_s > 0.0 else 0.0
        self._nav_roll = (
            roll_raw
            if tau_nav <= 0.0
            else roll_raw + (self._nav_roll - roll_raw) * math.exp(-dt / tau_nav)
        )
        prm = fw.params
        climb_max = prm.climb_max_mps or 5.0
        sink_max = prm.sink_max_mps or 5.0
        climb_c = (
            climb_max if climb_full else max(-sink_max, min(climb_max, 0.5 * (alt_target - alt_up)))
        )
        fw.command(t, roll_rad=self._nav_roll, airspeed_mps=airspeed, climb_mps=climb_c)

    # Missions ----------------------------------------------------------------
    def _item_ned(self, item: MissionItem) -> tuple[float, float, float]:
        lat, lon = item.x * 1e-7, item.y * 1e-7
        if item.command == MAV_CMD_NAV_TAKEOFF and item.x == 0 and item.y == 0:
            pos = self._plant_pos()
            return (pos[0], pos[1], -item.z)
        if item.frame in (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT):
            alt = item.z
        else:
            alt = self._home.alt_msl_m + item.z
        return self._to_ned(lat, lon, alt)

    def _item_reached(self) -> None:
        seq = self._runner.current_seq
        self._runner.reached()
        self._send(self._packer.mission_item_reached_encode(seq))

    def _load_mission(self, items: list[MissionItem]) -> None:
        self._items = items
        self._runner = MissionRunner(items, first_seq=self._first_seq)

    # ------------------------------------------------------------------ modes
    def _set_mode(self, mode: Mode, who: str) -> None:
        prev = self._mode
        self._mode = mode
        self.mode_changes.append((self._now, mode.name, who))
        b = mode.behaviour
        if self._mr is not None:
            self._hold_ned = self._stopping_point()
        elif self._fw is not None:
            p = self._fw.state.pos_ned_m
            self._hold_ned = (p[0], p[1], p[2])
        if b is Behaviour.MISSION and prev.behaviour is not Behaviour.MISSION:
            self._resume_at_s = self._now + self.config.timings.mission_resume_s
        if b is Behaviour.GUIDED:
            g = _Guided(
                airspeed_mps=self._param_or("AIRSPEED_CRUISE", self.config.cruise_speed_mps)
            )
            g.point_ned_m = self._hold_ned
            alt = -self._plant_pos()[2]
            g.alt_target_up_m = g.alt_final_up_m = alt
            self._guided = g
        if b is Behaviour.RTL:
            self._rtl_phase = "climb"
        if self._fw is not None and b is Behaviour.TAKEOFF:
            self._hold_ned = (0.0, 0.0, 0.0)
        if b is Behaviour.MISSION and self._fw is not None:
            p = self._fw.state.pos_ned_m
            self._prev_wp_ned = (p[0], p[1], p[2])
        self._send_heartbeat()

    def _mode_allowed(self, mode: Mode) -> int:
        if mode.behaviour is Behaviour.MISSION and not any(
            it.is_nav for it in self._items[self._first_seq :]
        ):
            return int(M.MAV_RESULT_FAILED)
        if (
            self.personality.is_px4
            and mode.behaviour is Behaviour.GUIDED
            and self._now - self._offboard_last_s > self.config.timings.offboard_proof_s
        ):
            return int(M.MAV_RESULT_TEMPORARILY_REJECTED)
        return int(M.MAV_RESULT_ACCEPTED)

    # ------------------------------------------------------------------ receiving
    def _handle_bytes(self, data: bytes) -> None:
        try:
            msgs = self._parser.parse_buffer(data) or []
        except Exception:  # a corrupt frame must never stop the vehicle
            self._count("parse_error")
            return
        for msg in msgs:
            self._handle(msg)

    def _for_us(self, msg: Any) -> bool:
        target = getattr(msg, "target_system", 0)
        return target in (0, self.config.system_id)

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self._count("bad_data")
            return
        if msg.get_srcSystem() == self.config.system_id and msg.get_srcComponent() == (
            self.config.component_id
        ):
            return  # our own echo
        if not self._for_us(msg):
            self._count("not_for_us")
            return
        handler = _HANDLERS.get(kind)
        if handler is None:
            self._count(f"ignored_{kind}")
            return
        handler(self, msg)

    def _on_command_long(self, msg: Any) -> None:
        self._command(msg, is_int=False)

    def _on_command_int(self, msg: Any) -> None:
        self._command(msg, is_int=True)

    def _command(self, msg: Any, *, is_int: bool) -> None:
        cmd = int(msg.command)
        requester = (msg.get_srcSystem(), msg.get_srcComponent())
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if is_int:
            p += [msg.x, msg.y, msg.z]
        else:
            p += [msg.param5, msg.param6, msg.param7]
        frame = int(msg.frame) if is_int else None
        handler = _COMMANDS.get(cmd)
        if handler is None:
            self._ack(cmd, int(M.MAV_RESULT_UNSUPPORTED), requester)
            return
        result = handler(self, p, frame, requester)
        if result is not None:
            self._ack(cmd, result, requester)

    def _ack(
        self,
        cmd: int,
        result: int,
        requester: tuple[int, int],
        *,
        then: Callable[[], None] | None = None,
    ) -> None:
        def send() -> None:
            if then is not None:
                then()
            self._send(self._packer.command_ack_encode(cmd, result, 0, 0, *requester))

        self._after(self.config.timings.command_ack_s, send)

    def _after(self, delay_s: float, action: Callable[[], None]) -> None:
        heapq.heappush(self._timers, (self._now + delay_s, next(self._tick), action))

    # Commands --------------------------------------------------------------
    def _cmd_set_message_interval(
        self, p: list[float], frame: int | None, req: tuple[int, int]
    ) -> int:
        msg_id, interval_us = int(p[0]), p[1]
        if msg_id not in _EMITTERS:
            return int(M.MAV_RESULT_FAILED)
        if interval_us < 0:
            self._streams.pop(msg_id, None)
            return int(M.MAV_RESULT_ACCEPTED)
        interval = 1.0 / _DEFAULT_RATE_HZ if interval_us == 0 else interval_us * 1e-6
        interval = max(interval, 1.0 / self.personality.telemetry_max_hz)
        self._streams[msg_id] = [interval, self._now]
        return int(M.MAV_RESULT_ACCEPTED)

    def _cmd_get_message_interval(
        self, p: list[float], frame: int | None, req: tuple[int, int]
    ) -> int:
        msg_id = int(p[0])
        s = self._streams.get(msg_id)
        us = -1 if s is None else round(s[0] * 1e6)
        self._after(
            self.config.timings.command_ack_s,
            lambda: self._send(self._packer.message_interval_encode(msg_id, us)),
        )
        return int(M.MAV_RESULT_ACCEPTED)

    def _cmd_request_message(
        self, p: list[float], frame: int | None, req: tuple[int, int]
    ) -> int | None:
        msg_id = int(p[0])
        emit = _EMITTERS.get(msg_id)
        if emit is None:
            return int(M.MAV_RESULT_FAILED)
        self._ack(
            int(M.MAV_CMD_REQUEST_MESSAGE), int(M.MAV_RESULT_ACCEPTED), req, then=lambda: emit(self)
        )
        return None

    def _cmd_request_capabilities(
        self, p: list[float], frame: int | None, req: tuple[int, int]
    ) -> int | None:
        self._ack(
            int(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES),
            int(M.MAV_RESULT_ACCEPTED),
            req,
            then=lambda: _emit_autopilot_version(self),
        )
        return None

    def _cmd_set_mode(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int | None:
        if not int(p[0]) & _BASE_CUSTOM:
            return int(M.MAV_RESULT_DENIED)
        number = px4_custom_mode(int(p[1]), int(p[2])) if self.personality.is_px4 else int(p[1])
        self._request_mode(number, int(M.MAV_CMD_DO_SET_MODE), req)
        return None

    def _on_set_mode(self, msg: Any) -> None:
        req = (msg.get_srcSystem(), msg.get_srcComponent())
        if not int(msg.base_mode) & _BASE_CUSTOM:
            self._ack(int(M.MAVLINK_MSG_ID_SET_MODE), int(M.MAV_RESULT_DENIED), req)
            return
        self._request_mode(int(msg.custom_mode), int(M.MAVLINK_MSG_ID_SET_MODE), req)

    def _request_mode(self, number: int, ack_cmd: int, req: tuple[int, int]) -> None:
        mode = self.personality.mode_numbered(number)
        if mode is None:
            self._ack(ack_cmd, int(M.MAV_RESULT_FAILED), req)
            return
        result = self._mode_allowed(mode)
        if result != M.MAV_RESULT_ACCEPTED:
            self._ack(ack_cmd, result, req)
            return
        self._ack(ack_cmd, result, req, then=lambda: self._set_mode(mode, "command"))

    def _cmd_arm(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int | None:
        arm = p[0] >= 0.5
        if arm:
            if self._now - self._boot_s < self.config.timings.arm_ready_s:
                return int(M.MAV_RESULT_FAILED)
            self._ack(
                int(M.MAV_CMD_COMPONENT_ARM_DISARM), int(M.MAV_RESULT_ACCEPTED), req, then=self._arm
            )
            return None
        if not self._on_ground() and int(p[1]) != 21196:
            return int(M.MAV_RESULT_FAILED)
        self._ack(
            int(M.MAV_CMD_COMPONENT_ARM_DISARM), int(M.MAV_RESULT_ACCEPTED), req, then=self._disarm
        )
        return None

    def _arm(self) -> None:
        self.armed = True
        if self._mr is not None:
            p = self._mr.state.pos_ned_m
            self._hold_ned = (p[0], p[1], p[2])
            self._guided.point_ned_m = self._hold_ned
        self._send_heartbeat()

    def _disarm(self) -> None:
        self.armed = False
        self._send_heartbeat()

    def _cmd_takeoff(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int:
        if not self.armed:
            return int(M.MAV_RESULT_FAILED)
        if self.personality.is_px4:
            alt = p[6]
            if math.isfinite(alt):
                self._params["MIS_TAKEOFF_ALT"] = alt - self._home.alt_msl_m
            mode = self.personality.mode_named("AUTO.TAKEOFF")
            self._after(self.config.timings.command_ack_s, lambda: self._set_mode(mode, "command"))
            return int(M.MAV_RESULT_ACCEPTED)
        if self._mode.behaviour is not Behaviour.GUIDED:
            return int(M.MAV_RESULT_FAILED)
        alt = p[6] if math.isfinite(p[6]) and p[6] > 0 else self.config.takeoff_alt_m
        if self._fw is not None:
            return int(M.MAV_RESULT_UNSUPPORTED)
        pos = self._plant_pos()
        self._guided.kind = "takeoff"
        self._guided.point_ned_m = (pos[0], pos[1], -alt)
        return int(M.MAV_RESULT_ACCEPTED)

    def _cmd_rtl(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int | None:
        self._request_mode(
            self.personality.mode_named(self.personality.rtl_mode).number,
            int(M.MAV_CMD_NAV_RETURN_TO_LAUNCH),
            req,
        )
        return None

    def _cmd_land(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int | None:
        self._request_mode(
            self.personality.mode_named(self.personality.land_mode).number,
            int(M.MAV_CMD_NAV_LAND),
            req,
        )
        return None

    def _cmd_mission_start(
        self, p: list[float], frame: int | None, req: tuple[int, int]
    ) -> int | None:
        mode = self.personality.mode_named(self.personality.mission_mode)
        result = self._mode_allowed(mode)
        if result != M.MAV_RESULT_ACCEPTED:
            return result

        first = int(p[0])

        def start() -> None:
            # ArduPilot start_or_resume (MIS_RESTART 0): resume, or jump to p1 when given.
            if first > 0:
                self._runner.set_current(first)
            if self._mode is not mode:
                self._set_mode(mode, "command")

        self._ack(int(M.MAV_CMD_MISSION_START), result, req, then=start)
        return None

    def _cmd_set_current(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int:
        ok = self._runner.set_current(int(p[0]))
        if ok:
            _emit_mission_current(self)
        return int(M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_FAILED)

    def _cmd_change_speed_legacy(
        self, p: list[float], frame: int | None, req: tuple[int, int]
    ) -> int:
        if p[1] <= 0.0:
            return int(M.MAV_RESULT_DENIED)
        if self._fw is not None:
            self._params["AIRSPEED_CRUISE"] = p[1]
            self._guided.airspeed_mps = p[1]
        else:
            self._params["WPNAV_SPEED"] = p[1] * 100.0
        return int(M.MAV_RESULT_ACCEPTED)

    def _cmd_reposition(
        self, p: list[float], frame: int | None, req: tuple[int, int]
    ) -> int | None:
        if frame is None:
            return int(M.MAV_RESULT_COMMAND_INT_ONLY)
        lat, lon, alt = int(p[4]) * 1e-7, int(p[5]) * 1e-7, float(p[6])
        if frame in (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            alt_msl = self._home.alt_msl_m + alt
        elif frame in (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT):
            alt_msl = alt
        else:
            return int(M.MAV_RESULT_DENIED)
        guided = self.personality.mode_named(self.personality.guided_mode)
        change_mode = int(p[1]) & int(M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        if self._mode is not guided and not change_mode:
            return int(M.MAV_RESULT_FAILED)
        target = self._to_ned(lat, lon, alt_msl)

        def apply() -> None:
            if self._mode is not guided:
                self._set_mode(guided, "command")
            g = self._guided
            if self._fw is not None:
                g.point_ned_m = target
                g.heading_rad = None
                if not g.alt_owned:
                    g.alt_target_up_m = g.alt_final_up_m = -target[2]
            else:
                g.kind = "position"
                g.point_ned_m = target

        self._ack(int(M.MAV_CMD_DO_REPOSITION), int(M.MAV_RESULT_ACCEPTED), req, then=apply)
        return None

    def _plane_guided_check(self, frame: int | None) -> int | None:
        if self._fw is None:
            return int(M.MAV_RESULT_UNSUPPORTED)
        if frame is None:
            return int(M.MAV_RESULT_COMMAND_INT_ONLY)
        if self._mode.behaviour is not Behaviour.GUIDED:
            return int(M.MAV_RESULT_FAILED)
        return None

    def _cmd_guided_heading(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int:
        bad = self._plane_guided_check(frame)
        if bad is not None:
            return bad
        if not 0.0 <= p[1] < 360.0:
            return int(M.MAV_RESULT_DENIED)
        kind = int(p[0])
        g = self._guided
        if kind == _HEADING_DEFAULT:
            g.heading_rad = None
            return int(M.MAV_RESULT_ACCEPTED)
        if kind not in (_HEADING_COG, _HEADING_HDG):
            return int(M.MAV_RESULT_DENIED)
        g.heading_rad = math.radians(p[1])
        g.heading_is_cog = kind == _HEADING_COG
        g.lat_accel_limit_mps2 = max(p[2], 0.05)
        return int(M.MAV_RESULT_ACCEPTED)

    def _cmd_guided_speed(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int:
        bad = self._plane_guided_check(frame)
        if bad is not None:
            return bad
        assert self._fw is not None
        prm = self._fw.params
        if int(p[0]) != 0:
            return int(M.MAV_RESULT_DENIED)
        if not prm.airspeed_min_mps <= p[1] <= prm.airspeed_max_mps:
            return int(M.MAV_RESULT_DENIED)
        self._guided.airspeed_mps = p[1]
        return int(M.MAV_RESULT_ACCEPTED)

    def _cmd_guided_altitude(self, p: list[float], frame: int | None, req: tuple[int, int]) -> int:
        bad = self._plane_guided_check(frame)
        if bad is not None:
            return bad
        z = float(p[6])
        if z in (0.0, -1.0):
            return int(M.MAV_RESULT_DENIED)
        if frame in (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            up = z
        elif frame in (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT):
            up = z - self._home.alt_msl_m
        else:
            return int(M.MAV_RESULT_DENIED)
        g = self._guided
        g.alt_owned = True
        g.alt_final_up_m = up
        g.alt_creep_mps = abs(p[2])
        if g.alt_creep_mps == 0.0:
            g.alt_target_up_m = up
        return int(M.MAV_RESULT_ACCEPTED)

    # Setpoints -------------------------------------------------------------
    def _on_position_target_global(self, msg: Any) -> None:
        frame = int(msg.coordinate_frame)
        if frame not in (
            MAV_FRAME_GLOBAL_INT,
            MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            MAV_FRAME_GLOBAL,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
        ):
            self._count("setpoint_bad_frame")
            return
        mask = int(msg.type_mask)
        rel = frame in (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT)
        alt_msl = float(msg.alt) + (self._home.alt_msl_m if rel else 0.0)
        if self._fw is not None:
            # ArduPlane: altitude only (MAVLINK.md); ignored while CHANGE_ALTITUDE owns it.
            g = self._guided
            if self._mode.behaviour is not Behaviour.GUIDED:
                return
            if not mask & 0b100 and not g.alt_owned:
                g.alt_target_up_m = g.alt_final_up_m = alt_msl - self._home.alt_msl_m
            elif g.alt_owned:
                self._count("altitude_target_ignored")
            return
        pos = None
        if not mask & _IGNORE_POS:
            pos = self._to_ned(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt_msl)
        vel = None if mask & _IGNORE_VEL == _IGNORE_VEL else (msg.vx, msg.vy, msg.vz)
        self._copter_setpoint(pos, vel)

    def _on_position_target_local(self, msg: Any) -> None:
        frame = int(msg.coordinate_frame)
        mask = int(msg.type_mask)
        vel: tuple[float, float, float] | None = None
        pos: tuple[float, float, float] | None = None
        if mask & _IGNORE_VEL != _IGNORE_VEL:
            vel = (float(msg.vx), float(msg.vy), float(msg.vz))
        if not mask & _IGNORE_POS:
            pos = (float(msg.x), float(msg.y), float(msg.z))
        if frame in (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED):
            yaw = self._plant_attitude()[2]
            c, s = math.cos(yaw), math.sin(yaw)
            if vel is not None:
                vel = (c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2])
            if pos is not None and frame == M.MAV_FRAME_BODY_OFFSET_NED:
                here = self._plant_pos()
                pos = (
                    here[0] + c * pos[0] - s * pos[1],
                    here[1] + s * pos[0] + c * pos[1],
                    here[2] + pos[2],
                )
        elif frame == M.MAV_FRAME_LOCAL_OFFSET_NED and pos is not None:
            here = self._plant_pos()
            pos = (here[0] + pos[0], here[1] + pos[1], here[2] + pos[2])
        elif frame != M.MAV_FRAME_LOCAL_NED:
            self._count("setpoint_bad_frame")
            return
        if self._fw is not None:
            return
        self._copter_setpoint(pos, vel)

    def _copter_setpoint(
        self,
        pos: tuple[float, float, float] | None,
        vel: tuple[float, float, float] | None,
    ) -> None:
        if self.personality.is_px4:
            self._offboard_last_s = self._now
        if self._mode.behaviour is not Behaviour.GUIDED:
            self._count("setpoint_outside_guided")
            return
        g = self._guided
        if vel is not None and pos is None:
            if not all(math.isfinite(v) for v in vel):
                self._count("setpoint_not_finite")
                return
            g.kind = "velocity"
            g.vel_ned_mps = vel
            g.vel_time_s = self._now
        elif pos is not None:
            g.kind = "position"
            g.point_ned_m = pos
            g.vel_time_s = self._now

    def _on_attitude_target(self, msg: Any) -> None:
        if self._fw is None or self._mode.behaviour is not Behaviour.GUIDED:
            self._count("attitude_target_ignored")
            return
        mask = int(msg.type_mask)
        if mask & 0b10000000:  # attitude ignored
            return
        w, x, y, z = (float(v) for v in msg.q)
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        g = self._guided
        g.att_roll_rad, g.att_pitch_rad = roll, pitch
        g.att_thrust = None if mask & 0b01000000 else max(0.0, min(1.0, float(msg.thrust)))
        g.att_until_s = self._now + self.config.timings.attitude_timeout_s

    # Missions (protocol) ---------------------------------------------------
    def _on_mission_count(self, msg: Any) -> None:
        req = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype != 0:
            self._send(self._packer.mission_ack_encode(*req, M.MAV_MISSION_UNSUPPORTED, mtype))
            return
        count = int(msg.count)
        if count == 0:
            self._load_mission([])
            self._send(self._packer.mission_ack_encode(*req, M.MAV_MISSION_ACCEPTED, 0))
            return
        self._upload = Upload(count, req, mtype, [], self._now)
        self._request_item()

    def _request_item(self) -> None:
        up = self._upload
        if up is None:
            return
        up.last_request_s = self._now
        self._send(self._packer.mission_request_int_encode(*up.partner, up.next_seq, 0))
        seq_now, n_now = up.next_seq, len(up.items)

        def retry() -> None:
            u = self._upload
            if u is not up or len(u.items) != n_now or u.next_seq != seq_now:
                return
            u.retries += 1
            if u.retries > 5:
                self._upload = None
                self._send(
                    self._packer.mission_ack_encode(
                        *u.partner, M.MAV_MISSION_OPERATION_CANCELLED, 0
                    )
                )
                return
            self._request_item()

        self._after(1.0, retry)

    def _on_mission_item(self, msg: Any) -> None:
        up = self._upload
        if up is None:
            return
        seq = int(msg.seq)
        if seq != up.next_seq:
            self._request_item()
            return
        is_int = msg.get_type() == "MISSION_ITEM_INT"
        x = int(msg.x) if is_int else round(msg.x * 1e7)
        y = int(msg.y) if is_int else round(msg.y * 1e7)
        up.items.append(
            MissionItem(
                seq=seq,
                frame=int(msg.frame),
                command=int(msg.command),
                param1=float(msg.param1),
                param2=float(msg.param2),
                param3=float(msg.param3),
                param4=float(msg.param4),
                x=x,
                y=y,
                z=float(msg.z),
                autocontinue=int(msg.autocontinue),
            )
        )
        if len(up.items) < up.count:
            up.retries = 0
            self._request_item()
            return
        self._upload = None
        items = up.items
        if self.personality.mission_has_home and items:
            h = self._home
            items[0] = MissionItem(
                seq=0,
                frame=MAV_FRAME_GLOBAL,
                command=MAV_CMD_NAV_WAYPOINT,
                x=round(h.lat_deg * 1e7),
                y=round(h.lon_deg * 1e7),
                z=h.alt_msl_m,
            )
        self._load_mission(items)
        self._send(self._packer.mission_ack_encode(*up.partner, M.MAV_MISSION_ACCEPTED, 0))

    def _on_mission_request_list(self, msg: Any) -> None:
        req = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = int(getattr(msg, "mission_type", 0))
        count = len(self._items) if mtype == 0 else 0
        self._send(self._packer.mission_count_encode(*req, count, mtype))

    def _on_mission_request(self, msg: Any) -> None:
        req = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = int(msg.seq)
        if int(getattr(msg, "mission_type", 0)) != 0 or not 0 <= seq < len(self._items):
            self._send(self._packer.mission_ack_encode(*req, M.MAV_MISSION_INVALID_SEQUENCE, 0))
            return
        it = self._items[seq]
        current = 1 if seq == self._runner.current_seq else 0
        self._send(
            self._packer.mission_item_int_encode(
                *req,
                seq,
                it.frame,
                it.command,
                current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                it.x,
                it.y,
                it.z,
                0,
            )
        )

    def _on_mission_set_current(self, msg: Any) -> None:
        if self._runner.set_current(int(msg.seq)):
            _emit_mission_current(self)

    def _on_mission_clear_all(self, msg: Any) -> None:
        req = (msg.get_srcSystem(), msg.get_srcComponent())
        self._load_mission([])
        self._send(
            self._packer.mission_ack_encode(
                *req, M.MAV_MISSION_ACCEPTED, int(getattr(msg, "mission_type", 0))
            )
        )

    def _on_mission_ack(self, msg: Any) -> None:
        return

    # Parameters ------------------------------------------------------------
    def _param(self, name: str) -> float:
        return float(self._params[name])

    def _param_or(self, name: str, default: float) -> float:
        return self._param(name) if name in self._params else default

    def _send_param(self, name: str) -> None:
        names = list(self._params)
        value = float(self._params[name])
        ptype = _PARAM_TYPES.get(name, int(M.MAV_PARAM_TYPE_REAL32))
        wire = value
        if ptype == M.MAV_PARAM_TYPE_INT32 and self.personality.is_px4:
            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]  # bytewise encoding
        self._send(
            self._packer.param_value_encode(
                name.encode(), wire, ptype, len(names), names.index(name)
            )
        )

    def _on_param_request_list(self, msg: Any) -> None:
        for name in self._params:
            self._send_param(name)

    def _on_param_request_read(self, msg: Any) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.rstrip("\x00")
        if msg.param_index >= 0:
            names = list(self._params)
            if msg.param_index < len(names):
                self._send_param(names[msg.param_index])
            return
        if name in self._params:
            self._send_param(name)

    def _on_param_set(self, msg: Any) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.rstrip("\x00")
        if name not in self._params:
            return
        value = float(msg.param_value)
        if _PARAM_TYPES.get(name) == M.MAV_PARAM_TYPE_INT32 and self.personality.is_px4:
            value = float(struct.unpack("<i", struct.pack("<f", value))[0])
        self._params[name] = value
        self._send_param(name)

    def _on_heartbeat(self, msg: Any) -> None:
        self._count("client_heartbeat")

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            now_ns = int((self._now - self._boot_s) * 1e9)
            self._send(self._packer.timesync_encode(now_ns, msg.ts1))

    # ------------------------------------------------------------------ sending
    def _count(self, name: str) -> None:
        self.counters[name] = self.counters.get(name, 0) + 1

    def _send(self, msg: Any) -> None:
        data = msg.pack(self._packer)
        link = self.config.preset.link
        if link.downlink_loss > 0.0 and self.rng.random() < link.downlink_loss:
            self._count("downlink_lost")
            return
        delay = link.downlink_latency_s
        if link.downlink_jitter_s > 0.0:
            delay += abs(float(self.rng.normal(0.0, link.downlink_jitter_s)))
        at = max(self._now + delay, self._last_delivery_s)
        self._last_delivery_s = at
        self._outbox.append((at, data))

    def _send_heartbeat(self) -> None:
        _emit_heartbeat(self)

    def _next_stream_s(self) -> float:
        t = min((s[1] for s in self._streams.values()), default=math.inf)
        return min(t, self._traffic_next_s)

    def _emit_due_streams(self, now: float) -> None:
        for msg_id, s in list(self._streams.items()):
            if s[1] <= now + 1e-12:
                _EMITTERS[msg_id](self)
                s[1] = s[1] + s[0] if s[1] + s[0] > now else now + s[0]
        if self._traffic_next_s <= now + 1e-12:
            _emit_traffic(self)
            self._traffic_next_s = now + 1.0 / self.config.traffic_rate_hz

    # Telemetry values with noise ---------------------------------------------
    def _noisy_geodetic(self) -> tuple[float, float, float]:
        lat, lon, alt = self._geodetic()
        link = self.config.preset.link
        if link.pos_noise_m <= 0.0 and link.alt_noise_m <= 0.0:
            return lat, lon, alt
        # Gauss-Markov position error (GNSS errors wander rather than jump), 5 s correlation.
        a = 0.98
        k = math.sqrt(1.0 - a * a)
        e = self.rng.standard_normal(3)
        sig = (link.pos_noise_m, link.pos_noise_m, link.alt_noise_m)
        for i in range(3):
            self._pos_err[i] = a * self._pos_err[i] + k * sig[i] * float(e[i])
        p = self._plant_pos()
        h = self._home
        lat2, lon2, alt2 = pymap3d.ned2geodetic(
            p[0] + self._pos_err[0],
            p[1] + self._pos_err[1],
            p[2] - self._pos_err[2],
            h.lat_deg,
            h.lon_deg,
            h.alt_msl_m,
        )
        return float(lat2), float(lon2), float(alt2)

    def _noisy_vel(self) -> tuple[float, float, float]:
        v = self._ground_vel()
        s = self.config.preset.link.vel_noise_mps
        if s <= 0.0:
            return v
        e = self.rng.standard_normal(3)
        return (v[0] + s * float(e[0]), v[1] + s * float(e[1]), v[2] + s * float(e[2]))

    def _noisy_att(self) -> tuple[float, float, float]:
        a = self._plant_attitude()
        s = self.config.preset.link.att_noise_rad
        if s <= 0.0:
            return a
        e = self.rng.standard_normal(3)
        return (a[0] + s * float(e[0]), a[1] + s * float(e[1]), a[2] + s * float(e[2]))

    def _base_mode(self) -> int:
        base = _BASE_CUSTOM
        if self.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        b = self._mode.behaviour
        if b in (
            Behaviour.MISSION,
            Behaviour.GUIDED,
            Behaviour.RTL,
            Behaviour.HOLD,
            Behaviour.TAKEOFF,
            Behaviour.LAND,
        ):
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if b is Behaviour.MISSION and self.personality.is_px4:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        return int(base)


def _point(p: list[float]) -> tuple[float, float, float]:
    """A plant's position list as the fixed point the autopilot holds or flies to."""
    return (p[0], p[1], p[2])


_TAKEOFF_CLIMB_MPS = 1.5
"""ArduCopter's take-off climb (95 % of 20 m in ~13 s on SITL)."""
_PLANE_NAV_TAU_S = 0.5
"""Lag of ArduPlane's navigation (heading/L1) loop ahead of the roll loop (fits MAVLINK.md)."""
_DEFAULT_RATE_HZ = 4.0
_PX4_DEFAULT_STREAMS: dict[int, float] = {
    1: 2.0,
    2: 1.0,
    24: 2.0,
    30: 20.0,
    31: 20.0,
    32: 10.0,
    33: 10.0,
    42: 1.0,
    74: 4.0,
    141: 10.0,
    147: 0.5,
    242: 0.5,
    245: 2.0,
}


# --------------------------------------------------------------------------------- emitters
def _emit_heartbeat(v: VehicleCore) -> None:
    status = M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY
    v._send(
        v._packer.heartbeat_encode(
            v.personality.mav_type,
            v.personality.autopilot,
            v._base_mode(),
            v._mode.number,
            status,
            3,
        )
    )


def _emit_sys_status(v: VehicleCore) -> None:
    sensors = (
        M.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | M.MAV_SYS_STATUS_SENSOR_3D_MAG
        | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | M.MAV_SYS_STATUS_SENSOR_GPS
    )
    v._send(
        v._packer.sys_status_encode(
            sensors, sensors, sensors, 200, 12600, 500, 90, 0, 0, 0, 0, 0, 0
        )
    )


def _emit_system_time(v: VehicleCore) -> None:
    unix_us = int((v._unix_at_boot + (v._t - v._boot_s)) * 1e6)
    v._send(v._packer.system_time_encode(unix_us, v._boot_ms()))


def _emit_gps_raw(v: VehicleCore) -> None:
    lat, lon, alt = v._noisy_geodetic()
    vn, ve, _ = v._noisy_vel()
    cog = round((math.degrees(math.atan2(ve, vn)) % 360.0) * 100) % 36000
    v._send(
        v._packer.gps_raw_int_encode(
            int((v._t - v._boot_s) * 1e6),
            3,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            80,
            120,
            round(math.hypot(vn, ve) * 100),
            cog,
            14,
        )
    )


def _emit_attitude(v: VehicleCore) -> None:
    r, p, y = v._noisy_att()
    v._send(v._packer.attitude_encode(v._boot_ms(), r, p, y, 0.0, 0.0, 0.0))


def _emit_attitude_quaternion(v: VehicleCore) -> None:
    r, p, y = v._noisy_att()
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    q = (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
    v._send(v._packer.attitude_quaternion_encode(v._boot_ms(), *q, 0.0, 0.0, 0.0, [0.0] * 4))


def _emit_local_position(v: VehicleCore) -> None:
    p = v._plant_pos()
    vel = v._noisy_vel()
    v._send(v._packer.local_position_ned_encode(v._boot_ms(), p[0], p[1], p[2], *vel))


def _emit_global_position(v: VehicleCore) -> None:
    lat, lon, alt = v._noisy_geodetic()
    vn, ve, vd = v._noisy_vel()
    yaw = v._plant_attitude()[2]
    hdg = round((math.degrees(yaw) % 360.0) * 100) % 36000
    rel = alt - v._home.alt_msl_m
    v._send(
        v._packer.global_position_int_encode(
            v._boot_ms(),
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            round(rel * 1000),
            round(vn * 100),
            round(ve * 100),
            round(vd * 100),
            hdg,
        )
    )


def _emit_mission_current(v: VehicleCore) -> None:
    total = len(v._items)
    state = 0 if total == 0 else (3 if v._mode.behaviour is Behaviour.MISSION else 4)
    if v._runner.finished:
        state = 5
    v._send(v._packer.mission_current_encode(v._runner.current_seq, total, state, 0))


def _emit_vfr_hud(v: VehicleCore) -> None:
    vn, ve, vd = v._noisy_vel()
    _, _, alt = v._geodetic()
    yaw = v._plant_attitude()[2]
    hdg = round(math.degrees(yaw) % 360.0) % 360
    v._send(
        v._packer.vfr_hud_encode(
            v._airspeed(), math.hypot(vn, ve), hdg, 50 if v.armed else 0, alt, -vd
        )
    )


def _emit_altitude(v: VehicleCore) -> None:
    _, _, alt = v._geodetic()
    rel = alt - v._home.alt_msl_m
    v._send(
        v._packer.altitude_encode(
            int((v._t - v._boot_s) * 1e6), alt, alt, -v._plant_pos()[2], rel, float("nan"), rel
        )
    )


def _emit_battery(v: VehicleCore) -> None:
    cells = [4200, 4200, 4200] + [65535] * 7
    v._send(v._packer.battery_status_encode(0, 0, 0, 2500, cells, 500, 100, 0, 90))


def _emit_home(v: VehicleCore) -> None:
    h = v._home
    v._send(
        v._packer.home_position_encode(
            round(h.lat_deg * 1e7),
            round(h.lon_deg * 1e7),
            round(h.alt_msl_m * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
        )
    )


def _emit_extended_sys_state(v: VehicleCore) -> None:
    landed = M.MAV_LANDED_STATE_ON_GROUND if v._on_ground() else M.MAV_LANDED_STATE_IN_AIR
    v._send(v._packer.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, landed))


def _emit_autopilot_version(v: VehicleCore) -> None:
    caps = (
        M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
        | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    )
    if v.personality.is_px4:
        caps |= M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        sw = (1 << 24) | (15 << 16) | (0 << 8) | 255
    else:
        caps |= (
            M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        )
        sw = (4 << 24) | (7 << 16) | (0 << 8) | 0
    v._send(
        v._packer.autopilot_version_encode(
            caps,
            sw,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x5157 + v.config.system_id,
            [0] * 18,
        )
    )


def _emit_traffic(v: VehicleCore) -> None:
    t = v._now - v._boot_s
    flags = (
        M.ADSB_FLAGS_VALID_COORDS
        | M.ADSB_FLAGS_VALID_ALTITUDE
        | M.ADSB_FLAGS_VALID_HEADING
        | M.ADSB_FLAGS_VALID_VELOCITY
        | M.ADSB_FLAGS_VALID_CALLSIGN
        | M.ADSB_FLAGS_VERTICAL_VELOCITY_VALID
    )
    for tr in v.config.traffic:
        c = math.radians(tr.course_deg)
        s0 = tr.start
        lat, lon, alt = pymap3d.ned2geodetic(
            tr.speed_mps * t * math.cos(c),
            tr.speed_mps * t * math.sin(c),
            -tr.climb_mps * t,
            s0.lat_deg,
            s0.lon_deg,
            s0.alt_msl_m,
        )
        v._send(
            v._packer.adsb_vehicle_encode(
                tr.icao_address,
                round(float(lat) * 1e7),
                round(float(lon) * 1e7),
                M.ADSB_ALTITUDE_TYPE_GEOMETRIC,
                round(float(alt) * 1000),
                round((tr.course_deg % 360.0) * 100) % 36000,
                round(tr.speed_mps * 100),
                round(tr.climb_mps * 100),
                tr.callsign.encode()[:8].ljust(9, b"\x00"),
                M.ADSB_EMITTER_TYPE_LIGHT,
                0,
                flags,
                1200,
            )
        )


_EMITTERS: dict[int, Callable[[VehicleCore], None]] = {
    0: _emit_heartbeat,
    1: _emit_sys_status,
    2: _emit_system_time,
    24: _emit_gps_raw,
    30: _emit_attitude,
    31: _emit_attitude_quaternion,
    32: _emit_local_position,
    33: _emit_global_position,
    42: _emit_mission_current,
    74: _emit_vfr_hud,
    141: _emit_altitude,
    147: _emit_battery,
    148: _emit_autopilot_version,
    242: _emit_home,
    245: _emit_extended_sys_state,
}

_HANDLERS: dict[str, Callable[[VehicleCore, Any], None]] = {
    "HEARTBEAT": VehicleCore._on_heartbeat,
    "COMMAND_LONG": VehicleCore._on_command_long,
    "COMMAND_INT": VehicleCore._on_command_int,
    "SET_MODE": VehicleCore._on_set_mode,
    "SET_POSITION_TARGET_GLOBAL_INT": VehicleCore._on_position_target_global,
    "SET_POSITION_TARGET_LOCAL_NED": VehicleCore._on_position_target_local,
    "SET_ATTITUDE_TARGET": VehicleCore._on_attitude_target,
    "MISSION_COUNT": VehicleCore._on_mission_count,
    "MISSION_ITEM_INT": VehicleCore._on_mission_item,
    "MISSION_ITEM": VehicleCore._on_mission_item,
    "MISSION_REQUEST_LIST": VehicleCore._on_mission_request_list,
    "MISSION_REQUEST_INT": VehicleCore._on_mission_request,
    "MISSION_REQUEST": VehicleCore._on_mission_request,
    "MISSION_SET_CURRENT": VehicleCore._on_mission_set_current,
    "MISSION_CLEAR_ALL": VehicleCore._on_mission_clear_all,
    "MISSION_ACK": VehicleCore._on_mission_ack,
    "PARAM_REQUEST_LIST": VehicleCore._on_param_request_list,
    "PARAM_REQUEST_READ": VehicleCore._on_param_request_read,
    "PARAM_SET": VehicleCore._on_param_set,
    "TIMESYNC": VehicleCore._on_timesync,
}

_CommandFn = Callable[[VehicleCore, list[float], int | None, tuple[int, int]], int | None]
_COMMANDS: dict[int, _CommandFn] = {
    int(M.MAV_CMD_SET_MESSAGE_INTERVAL): VehicleCore._cmd_set_message_interval,
    int(M.MAV_CMD_GET_MESSAGE_INTERVAL): VehicleCore._cmd_get_message_interval,
    int(M.MAV_CMD_REQUEST_MESSAGE): VehicleCore._cmd_request_message,
    int(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES): VehicleCore._cmd_request_capabilities,
    int(M.MAV_CMD_DO_SET_MODE): VehicleCore._cmd_set_mode,
    int(M.MAV_CMD_COMPONENT_ARM_DISARM): VehicleCore._cmd_arm,
    int(M.MAV_CMD_NAV_TAKEOFF): VehicleCore._cmd_takeoff,
    int(M.MAV_CMD_NAV_RETURN_TO_LAUNCH): VehicleCore._cmd_rtl,
    int(M.MAV_CMD_NAV_LAND): VehicleCore._cmd_land,
    int(M.MAV_CMD_MISSION_START): VehicleCore._cmd_mission_start,
    int(M.MAV_CMD_DO_SET_MISSION_CURRENT): VehicleCore._cmd_set_current,
    int(M.MAV_CMD_DO_CHANGE_SPEED): VehicleCore._cmd_change_speed_legacy,
    int(M.MAV_CMD_DO_REPOSITION): VehicleCore._cmd_reposition,
    int(M.MAV_CMD_GUIDED_CHANGE_HEADING): VehicleCore._cmd_guided_heading,
    int(M.MAV_CMD_GUIDED_CHANGE_SPEED): VehicleCore._cmd_guided_speed,
    int(M.MAV_CMD_GUIDED_CHANGE_ALTITUDE): VehicleCore._cmd_guided_altitude,
}

_PARAM_TYPES: dict[str, int] = {
    "MAV_SYSID": int(M.MAV_PARAM_TYPE_INT32),
    "SCHED_LOOP_RATE": int(M.MAV_PARAM_TYPE_INT32),
    "MAV_SYS_ID": int(M.MAV_PARAM_TYPE_INT32),
    "NAV_DLL_ACT": int(M.MAV_PARAM_TYPE_INT32),
    "COM_RC_IN_MODE": int(M.MAV_PARAM_TYPE_INT32),
    "SYS_HITL": int(M.MAV_PARAM_TYPE_INT32),
}


def _default_params(config: VehicleConfig) -> dict[str, float]:
    p = config.personality
    if p.is_px4:
        return {
            "MAV_SYS_ID": float(config.system_id),
            "COM_OF_LOSS_T": config.timings.offboard_loss_s,
            "MIS_TAKEOFF_ALT": config.takeoff_alt_m,
            "MPC_XY_CRUISE": config.cruise_speed_mps,
            "WPNAV_SPEED": config.cruise_speed_mps * 100.0,
            "NAV_DLL_ACT": 0.0,
            "COM_RC_IN_MODE": 4.0,
            "SYS_HITL": 0.0,
        }
    params = {
        "MAV_SYSID": float(config.system_id),
        "GUID_TIMEOUT": config.timings.guided_timeout_s,
        "RTL_ALT": config.rtl_alt_m * 100.0,
    }
    if p.fixed_wing:
        params["SCHED_LOOP_RATE"] = 50.0
        params["AIRSPEED_CRUISE"] = config.cruise_speed_mps
        params["WP_LOITER_RAD"] = config.loiter_radius_m
    else:
        params["WPNAV_SPEED"] = config.cruise_speed_mps * 100.0
    return params


__all__ = [
    "TYPE_MASK_POSITION",
    "TYPE_MASK_VELOCITY",
    "AutopilotTimings",
    "TrafficTarget",
    "Truth",
    "VehicleConfig",
    "VehicleCore",
]
