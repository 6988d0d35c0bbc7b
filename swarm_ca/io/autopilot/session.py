"""One vehicle on a MAVLink link, sans I/O: decoded messages in, messages to send out.

The session assembles telemetry, asks for the streams it needs (MAV_CMD_SET_MESSAGE_INTERVAL),
sends commands with retries until they are answered, runs the avoidance state machine
(:mod:`swarm_ca.io.autopilot.avoidance`) and the latest-only setpoint schedule
(:mod:`swarm_ca.io.autopilot.streamer`), and encodes setpoints for the vehicle's firmware.
Messages are pymavlink message objects (the shell packs them); time is an argument, so the
whole link runs in virtual time against the simulated vehicle in tests.

Rules:

1. A vehicle is a system id whose component 1 (the autopilot) sends HEARTBEATs; its firmware
   comes from the HEARTBEAT (``modes.firmware_from_heartbeat``). Other components are ignored.
2. After the first HEARTBEAT (and again after the link comes back) the session requests
   GLOBAL_POSITION_INT, ATTITUDE and VFR_HUD at ``telemetry_hz``, MISSION_CURRENT at 1 Hz and
   HOME_POSITION once; a stream not seen 3 s after its request is requested again.
3. A command is retried every ``command_timeout_s`` until a COMMAND_ACK addressed to us answers
   it, at most ``command_attempts`` times; a newer command of the same kind replaces it (latest
   only, again). Setpoint commands (ArduPlane's GUIDED_CHANGE_*) are not retried: the stream
   sends the latest again anyway.
4. Every received value is checked (finite, in range) before it enters the telemetry; a bad
   message is dropped and counted in ``rejected``.
5. ArduPlane targets are sent when they change (beyond a dead band) or every
   ``plane_keepalive_s``, only once GUIDED is confirmed, and always as CHANGE_ALTITUDE for
   altitude (after the first, ArduPlane ignores any other kind of altitude target until the
   next mode change - MAVLINK.md - so the link never mixes kinds).
6. PX4 accepts OFFBOARD only while setpoints flow, so the mode is requested once the schedule
   has written ``px4_proof_writes`` setpoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from swarm_ca.io.autopilot.avoidance import AvoidanceMachine
from swarm_ca.io.autopilot.clock import BootClock
from swarm_ca.io.autopilot.modes import (
    Firmware,
    ModeTable,
    firmware_from_heartbeat,
    mode_table,
    set_mode_params,
)
from swarm_ca.io.autopilot.setpoints import (
    HEADING_TYPE_COURSE_OVER_GROUND,
    MAV_CMD_GUIDED_CHANGE_ALTITUDE,
    MAV_CMD_GUIDED_CHANGE_HEADING,
    MAV_CMD_GUIDED_CHANGE_SPEED,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MAV_FRAME_LOCAL_NED,
    TYPE_MASK_ATTITUDE_THRUST,
    TYPE_MASK_VELOCITY,
    AttitudeTarget,
    PlaneGuidedTargets,
    Setpoint,
    VelocityNed,
    setpoint_kinds,
    validate_setpoint,
)
from swarm_ca.io.autopilot.streamer import StreamSchedule
from swarm_ca.io.autopilot.types import (
    AdsbReport,
    AvoidanceOutcome,
    AvoidanceState,
    CommandRejected,
    LinkEvent,
    LinkStatus,
    Telemetry,
)

M = mavlink
MSG_GLOBAL_POSITION_INT = 33
MSG_ATTITUDE = 30
MSG_VFR_HUD = 74
MSG_MISSION_CURRENT = 42
MSG_HOME_POSITION = 242
_AUTOPILOT_COMPONENT = 1


@dataclass(frozen=True, slots=True)
class SessionConfig:
    """Tunables of a vehicle session (SI units)."""

    telemetry_hz: float = 10.0
    stream_period_s: float = 0.1
    """Setpoint rate (10 Hz)."""
    hold_s: float = 1.0
    """How long the latest setpoint is repeated without a new one."""
    command_timeout_s: float = 0.3
    command_attempts: int = 4
    link_timeout_s: float = 3.0
    takeover_modes: frozenset[str] = frozenset()
    plane_keepalive_s: float = 1.0
    plane_heading_deadband_deg: float = 0.5
    plane_speed_deadband_mps: float = 0.2
    plane_alt_deadband_m: float = 0.5
    px4_proof_writes: int = 3
    entry_timeout_s: float = 3.0


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A message to write; ``seq`` names the setpoint it carries (None: not a setpoint)."""

    msg: Any
    seq: int | None = None


@dataclass(slots=True)
class _Pending:
    msg: Any
    command: int
    attempts: int
    next_s: float
    on_answer: Any = None  # Callable[[float, bool, int | None], None]


@dataclass(slots=True)
class _Raw:
    """The latest value of each message, validated."""

    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_msl_m: float = 0.0
    alt_rel_m: float = 0.0
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pos_boot_ms: int = 0
    pos_mono_s: float = 0.0
    roll: float | None = None
    pitch: float | None = None
    yaw: float | None = None
    att_boot_ms: int | None = None
    airspeed: float | None = None
    groundspeed: float | None = None
    climb: float | None = None
    mission_seq: int | None = None
    home_alt: float | None = None
    custom_mode: int = 0
    armed: bool = False
    hb_mono_s: float = -math.inf
    seen: dict[int, float] = field(default_factory=dict)


class VehicleSession:
    """One vehicle (one MAVLink system id); see the module rules."""

    def __init__(
        self,
        *,
        system_id: int,
        vehicle_id: int,
        own_system_id: int,
        config: SessionConfig = SessionConfig(),
        wall_minus_monotonic_s: float = 0.0,
    ) -> None:
        self.system_id = system_id
        self.vehicle_id = vehicle_id
        self.own_system_id = own_system_id
        self.config = config
        self.firmware = Firmware.UNKNOWN
        self.modes: ModeTable | None = None
        self._wall_offset_s = wall_minus_monotonic_s
        self._raw = _Raw()
        self._boot = BootClock()
        self.telemetry: Telemetry | None = None
        self.adsb: dict[int, AdsbReport] = {}
        self.machine: AvoidanceMachine | None = None
        self.schedule: StreamSchedule[Setpoint] = StreamSchedule(
            period_s=config.stream_period_s, hold_s=config.hold_s
        )
        self._pending: dict[tuple[int, int], _Pending] = {}
        self._out: list[Outgoing] = []
        self._events: list[LinkEvent] = []
        self.rejected: dict[str, int] = {}
        self.connected = False
        self._streams_requested_s: dict[int, float] = {}
        self._mode_request: str | None = None
        self._entry_started_s = -math.inf
        self._plane_sent: dict[str, tuple[float, float]] = {}
        self._writes_at_entry = 0
        self._next_check_s = 0.0
        self._px4_mode_sent = False
        self.commands_sent = 0

    # ------------------------------------------------------------------ input
    def handle(self, msg: Any, now_s: float) -> None:
        """One decoded message from this system id (rule 1)."""
        kind = msg.get_type()
        if msg.get_srcComponent() != _AUTOPILOT_COMPONENT and kind != "COMMAND_ACK":
            return
        handler = _HANDLERS.get(kind)
        if handler is not None:
            try:
                handler(self, msg, now_s)
            except (ValueError, TypeError, OverflowError):
                self._reject(f"{kind}_malformed")
        self._raw.seen[msg.get_msgId()] = now_s

    def _reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def _on_heartbeat(self, msg: Any, now_s: float) -> None:
        if int(msg.autopilot) == int(M.MAV_AUTOPILOT_INVALID):
            return
        fw = firmware_from_heartbeat(autopilot=int(msg.autopilot), mav_type=int(msg.type))
        if fw is not self.firmware:
            self.firmware = fw
            self.modes = mode_table(fw)
            if self.modes is not None:
                self.machine = AvoidanceMachine(
                    vehicle_id=self.vehicle_id,
                    mission_mode=self.modes.mission,
                    guided_mode=self.modes.guided,
                    takeover_modes=self.config.takeover_modes,
                )
        raw = self._raw
        raw.custom_mode = int(msg.custom_mode)
        raw.armed = bool(int(msg.base_mode) & int(M.MAV_MODE_FLAG_SAFETY_ARMED))
        raw.hb_mono_s = now_s
        if not self.connected:
            self.connected = True
            self._events.append(LinkStatus(self.vehicle_id, True, now_s))
            self._request_streams(now_s)
        if self.machine is not None and self.modes is not None:
            self._observe_mode(now_s, self.modes.name_of(raw.custom_mode))
        self._refresh(now_s)

    def _observe_mode(self, now_s: float, mode: str) -> None:
        assert self.machine is not None
        before = self.machine.state
        self.machine.on_mode(now_s, mode)
        self._after_transition(before, now_s)

    def _on_global_position(self, msg: Any, now_s: float) -> None:
        lat, lon = msg.lat * 1e-7, msg.lon * 1e-7
        vals = (lat, lon, msg.alt * 1e-3, msg.relative_alt * 1e-3, msg.vx, msg.vy, msg.vz)
        if not all(math.isfinite(v) for v in vals) or abs(lat) > 90 or abs(lon) > 180:
            self._reject("position_out_of_range")
            return
        if lat == 0.0 and lon == 0.0:
            self._reject("position_no_fix")
            return
        raw = self._raw
        raw.lat_deg, raw.lon_deg = lat, lon
        raw.alt_msl_m, raw.alt_rel_m = msg.alt * 1e-3, msg.relative_alt * 1e-3
        raw.vel = (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01)
        raw.pos_boot_ms = int(msg.time_boot_ms)
        self._boot.observe(boot_s=raw.pos_boot_ms * 1e-3, received_s=now_s)
        mono = self._boot.to_monotonic(raw.pos_boot_ms * 1e-3)
        raw.pos_mono_s = now_s if mono is None else min(mono, now_s)
        if raw.home_alt is None:
            raw.home_alt = raw.alt_msl_m - raw.alt_rel_m
        self._refresh(now_s)

    def _on_attitude(self, msg: Any, now_s: float) -> None:
        vals = (msg.roll, msg.pitch, msg.yaw)
        if not all(math.isfinite(v) and abs(v) <= 2 * math.pi for v in vals):
            self._reject("attitude_out_of_range")
            return
        raw = self._raw
        raw.roll, raw.pitch, raw.yaw = (float(v) for v in vals)
        raw.att_boot_ms = int(msg.time_boot_ms)
        self._boot.observe(boot_s=raw.att_boot_ms * 1e-3, received_s=now_s)
        self._refresh(now_s)

    def _on_vfr_hud(self, msg: Any, now_s: float) -> None:
        vals = (msg.airspeed, msg.groundspeed, msg.climb)
        if not all(math.isfinite(v) and abs(v) < 500 for v in vals):
            self._reject("vfr_hud_out_of_range")
            return
        raw = self._raw
        raw.airspeed, raw.groundspeed, raw.climb = (float(v) for v in vals)
        self._refresh(now_s)

    def _on_mission_current(self, msg: Any, now_s: float) -> None:
        self._raw.mission_seq = int(msg.seq)
        self._refresh(now_s)

    def _on_home(self, msg: Any, now_s: float) -> None:
        alt = msg.altitude * 1e-3
        if math.isfinite(alt):
            self._raw.home_alt = alt

    def _on_adsb(self, msg: Any, now_s: float) -> None:
        lat, lon = msg.lat * 1e-7, msg.lon * 1e-7
        if abs(lat) > 90 or abs(lon) > 180:
            self._reject("adsb_out_of_range")
            return
        cs = (
            msg.callsign
            if isinstance(msg.callsign, str)
            else msg.callsign.decode("ascii", "replace")
        )
        self.adsb[int(msg.ICAO_address)] = AdsbReport(
            vehicle_id=self.vehicle_id,
            icao_address=int(msg.ICAO_address),
            callsign=cs.rstrip("\x00 "),
            lat_deg=lat,
            lon_deg=lon,
            alt_m=msg.altitude * 1e-3,
            altitude_type=int(msg.altitude_type),
            heading_deg=msg.heading * 0.01,
            hor_speed_mps=msg.hor_velocity * 0.01,
            ver_speed_mps=msg.ver_velocity * 0.01,
            tslc_s=int(msg.tslc),
            flags=int(msg.flags),
            received_monotonic_s=now_s,
        )

    def _on_ack(self, msg: Any, now_s: float) -> None:
        target = int(getattr(msg, "target_system", 0))
        if target not in (0, self.own_system_id):
            return  # answer to another client on the same link
        command = int(msg.command)
        for key, p in list(self._pending.items()):
            if p.command == command:
                del self._pending[key]
                accepted = int(msg.result) == int(M.MAV_RESULT_ACCEPTED)
                if not accepted:
                    self._events.append(
                        CommandRejected(self.vehicle_id, command, int(msg.result), now_s)
                    )
                if p.on_answer is not None:
                    p.on_answer(now_s, accepted, int(msg.result))
                return
        if int(msg.result) != int(M.MAV_RESULT_ACCEPTED) and command in _SETPOINT_COMMANDS:
            self._events.append(CommandRejected(self.vehicle_id, command, int(msg.result), now_s))

    def _refresh(self, now_s: float) -> None:
        raw = self._raw
        if raw.lat_deg is None or raw.lon_deg is None or self.modes is None:
            return
        self.telemetry = Telemetry(
            vehicle_id=self.vehicle_id,
            system_id=self.system_id,
            firmware=self.firmware,
            lat_deg=raw.lat_deg,
            lon_deg=raw.lon_deg,
            alt_msl_m=raw.alt_msl_m,
            alt_rel_home_m=raw.alt_rel_m,
            vel_ned_mps=raw.vel,
            position_monotonic_s=raw.pos_mono_s,
            position_boot_ms=raw.pos_boot_ms,
            position_stamp_ns=round((raw.pos_mono_s + self._wall_offset_s) * 1e9),
            mode=self.modes.name_of(raw.custom_mode),
            custom_mode=raw.custom_mode,
            armed=raw.armed,
            heartbeat_monotonic_s=raw.hb_mono_s,
            roll_rad=raw.roll,
            pitch_rad=raw.pitch,
            yaw_rad=raw.yaw,
            attitude_boot_ms=raw.att_boot_ms,
            groundspeed_mps=raw.groundspeed,
            airspeed_mps=raw.airspeed,
            climb_mps=raw.climb,
            mission_seq=raw.mission_seq,
            home_alt_msl_m=raw.home_alt,
        )

    # ------------------------------------------------------------------ caller requests
    @property
    def state(self) -> AvoidanceState:
        """The avoidance state (IDLE before the first heartbeat)."""
        return AvoidanceState.IDLE if self.machine is None else self.machine.state

    def enter(self, now_s: float) -> AvoidanceOutcome | None:
        """Start avoidance (avoidance rule 1); an outcome if refused."""
        if self.machine is None:
            return AvoidanceOutcome(AvoidanceState.IDLE, "no heartbeat from the vehicle yet")
        before = self.machine.state
        refused = self.machine.enter(now_s, armed=self._raw.armed)
        if refused is not None:
            return refused
        self._entry_started_s = now_s
        self._writes_at_entry = self.schedule.writes
        self._after_transition(before, now_s)
        return None

    def end(self, now_s: float) -> AvoidanceOutcome | None:
        """Hand back (avoidance rule 6); an outcome if there is nothing to hand back."""
        if self.machine is None:
            return AvoidanceOutcome(AvoidanceState.IDLE, "not avoiding")
        before = self.machine.state
        out = self.machine.end(now_s)
        self._after_transition(before, now_s)
        return out

    def end_encounter(self, now_s: float) -> None:
        """The encounter is over: a yielded link may take control again next time."""
        if self.machine is None:
            return
        before = self.machine.state
        self.machine.end_encounter(now_s)
        self._after_transition(before, now_s)

    def offer(self, setpoint: Setpoint, now_s: float) -> int | None:
        """Hand over the latest setpoint; its sequence number, None if it is unusable."""
        problem = validate_setpoint(setpoint)
        if (
            problem is None
            and self.firmware is not Firmware.UNKNOWN
            and not isinstance(setpoint, setpoint_kinds(self.firmware))
        ):
            problem = f"{type(setpoint).__name__} is not flown by {self.firmware.value}"
        if problem is not None:
            self._reject(f"setpoint: {problem}")
            return None
        return self.schedule.offer(setpoint, now_s)

    def _after_transition(self, before: AvoidanceState, now_s: float) -> None:
        m = self.machine
        if m is None:
            return
        self._events.extend(m.take_events())
        if m.streaming:
            self.schedule.start()
        else:
            self.schedule.stop()
        if m.state is not before:
            if m.state in (AvoidanceState.IDLE, AvoidanceState.YIELDED):
                self.schedule.clear()
            if m.state is AvoidanceState.ACTIVE:
                self._plane_sent.clear()
        wanted = m.wanted_mode
        if wanted != self._mode_request:
            self._mode_request = wanted
            if wanted is not None and not (
                self.firmware is Firmware.PX4 and m.state is AvoidanceState.ENTERING
            ):
                self._send_mode(wanted, now_s)

    def _send_mode(self, mode: str, now_s: float) -> None:
        assert self.modes is not None
        p1, p2, p3 = set_mode_params(self.firmware, self.modes.number_of(mode))

        def answered(t: float, accepted: bool, result: int | None) -> None:
            if self.machine is None:
                return
            before = self.machine.state
            detail = "no answer" if result is None else _result_name(result)
            self.machine.on_mode_answer(t, mode, accepted=accepted, detail=detail)
            self._after_transition(before, t)

        self.command(int(M.MAV_CMD_DO_SET_MODE), (p1, p2, p3), now_s, on_answer=answered)

    # ------------------------------------------------------------------ commands
    def command(
        self,
        command: int,
        params: tuple[float, ...],
        now_s: float,
        *,
        on_answer: Any = None,
        key: int = 0,
    ) -> None:
        """COMMAND_LONG with retries (rule 3); ``key`` separates commands of one id."""
        p = [*params, *([0.0] * (7 - len(params)))]
        msg = M.MAVLink_command_long_message(self.system_id, _AUTOPILOT_COMPONENT, command, 0, *p)
        self._pending[(command, key)] = _Pending(msg, command, 0, now_s, on_answer)

    def _stream_rates_hz(self) -> dict[int, float]:
        """The telemetry streams asked for, and their rates."""
        hz = self.config.telemetry_hz
        return {
            MSG_GLOBAL_POSITION_INT: hz,
            MSG_ATTITUDE: hz,
            MSG_VFR_HUD: hz,
            MSG_MISSION_CURRENT: 1.0,
        }

    def _request_stream(self, msg_id: int, rate_hz: float, now_s: float) -> None:
        self.command(
            int(M.MAV_CMD_SET_MESSAGE_INTERVAL), (float(msg_id), 1e6 / rate_hz), now_s, key=msg_id
        )
        self._streams_requested_s[msg_id] = now_s

    def _request_streams(self, now_s: float) -> None:
        for msg_id, rate_hz in self._stream_rates_hz().items():
            self._request_stream(msg_id, rate_hz, now_s)
        self.command(
            int(M.MAV_CMD_REQUEST_MESSAGE),
            (float(MSG_HOME_POSITION),),
            now_s,
            key=MSG_HOME_POSITION,
        )

    # ------------------------------------------------------------------ output
    def poll(self, now_s: float, *, max_commands: int = 64) -> list[Outgoing]:
        """Everything to write now: setpoints first, then at most ``max_commands`` commands.

        Commands left over stay due (a slow transport writes one command between two
        setpoint checks, so a burst of commands cannot delay a fresh setpoint).
        """
        self._housekeeping(now_s)
        out = self._setpoint_messages(now_s)
        out.extend(self._out)
        self._out = []
        sent = 0
        for key, p in list(self._pending.items()):
            if sent >= max_commands:
                break
            if p.next_s <= now_s + 1e-9:
                if p.attempts >= self.config.command_attempts:
                    del self._pending[key]
                    self._events.append(CommandRejected(self.vehicle_id, p.command, None, now_s))
                    if p.on_answer is not None:
                        p.on_answer(now_s, False, None)
                    continue
                p.attempts += 1
                p.msg.confirmation = p.attempts - 1
                p.next_s = now_s + self.config.command_timeout_s
                self.commands_sent += 1
                sent += 1
                out.append(Outgoing(p.msg))
        return out

    def _housekeeping(self, now_s: float) -> None:
        raw = self._raw
        if self.connected and now_s - raw.hb_mono_s > self.config.link_timeout_s:
            self.connected = False
            self._events.append(LinkStatus(self.vehicle_id, False, now_s))
        m = self.machine
        if (
            m is not None
            and self.firmware is Firmware.PX4
            and m.state is AvoidanceState.ENTERING
            and self._mode_request is not None
            and not self._px4_mode_sent
            and self.schedule.writes - self._writes_at_entry >= self.config.px4_proof_writes
        ):
            self._px4_mode_sent = True
            self._send_mode(self._mode_request, now_s)
        if m is not None and m.state is not AvoidanceState.ENTERING:
            self._px4_mode_sent = False
        if (
            m is not None
            and m.state is AvoidanceState.ENTERING
            and now_s - self._entry_started_s > self.config.entry_timeout_s
        ):
            before = m.state
            m.on_mode_answer(now_s, m.guided_mode, accepted=False, detail="entry timed out")
            self._after_transition(before, now_s)
        if self.connected and now_s >= self._next_check_s:
            self._next_check_s = now_s + 1.0
            rates = self._stream_rates_hz()
            for msg_id, asked in list(self._streams_requested_s.items()):
                seen = raw.seen.get(msg_id, -math.inf)
                if now_s - asked > 3.0 and now_s - seen > 3.0:
                    self._request_stream(msg_id, rates[msg_id], now_s)

    def _setpoint_messages(self, now_s: float) -> list[Outgoing]:
        m = self.machine
        if m is None or not m.streaming:
            return []
        plane = self.firmware is Firmware.ARDUPLANE
        if plane and m.state is not AvoidanceState.ACTIVE:
            return []  # rule 5: ArduPlane refuses GUIDED commands before GUIDED
        due = self.schedule.due(now_s)
        if due is None:
            return []
        sp = due.setpoint
        msgs = self._encode(sp, now_s)
        if not msgs:
            # Nothing changed beyond the dead bands: count the setpoint as delivered.
            self.schedule.sent(due.seq, now_s)
            return []
        return [Outgoing(msg, due.seq) for msg in msgs]

    def _encode(self, sp: Setpoint, now_s: float) -> list[Any]:
        boot_ms = self._raw.pos_boot_ms & 0xFFFFFFFF
        tgt = (self.system_id, _AUTOPILOT_COMPONENT)
        if isinstance(sp, VelocityNed):
            vn, ve, vd = sp.vel_ned_mps
            if self.firmware is Firmware.PX4:
                return [
                    M.MAVLink_set_position_target_local_ned_message(
                        boot_ms,
                        *tgt,
                        MAV_FRAME_LOCAL_NED,
                        TYPE_MASK_VELOCITY,
                        0.0,
                        0.0,
                        0.0,
                        vn,
                        ve,
                        vd,
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                    )
                ]
            return [
                M.MAVLink_set_position_target_global_int_message(
                    boot_ms,
                    *tgt,
                    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    TYPE_MASK_VELOCITY,
                    0,
                    0,
                    0.0,
                    vn,
                    ve,
                    vd,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                )
            ]
        if isinstance(sp, AttitudeTarget):
            return [
                M.MAVLink_set_attitude_target_message(
                    boot_ms,
                    *tgt,
                    TYPE_MASK_ATTITUDE_THRUST,
                    list(sp.quaternion()),
                    0.0,
                    0.0,
                    0.0,
                    sp.thrust,
                )
            ]
        assert isinstance(sp, PlaneGuidedTargets)
        return self._encode_plane(sp, now_s)

    def _plane_due(self, name: str, value: float, deadband: float, now_s: float) -> bool:
        last = self._plane_sent.get(name)
        if last is not None:
            sent, sent_s = last
            if name == "course":
                change = abs((value - sent + 180.0) % 360.0 - 180.0)
            else:
                change = abs(value - sent)
            if change <= deadband and now_s - sent_s < self.config.plane_keepalive_s:
                return False
        self._plane_sent[name] = (value, now_s)
        return True

    def _encode_plane(self, sp: PlaneGuidedTargets, now_s: float) -> list[Any]:
        c = self.config
        tgt = (self.system_id, _AUTOPILOT_COMPONENT)
        out: list[Any] = []
        if sp.course_deg is not None:
            course = round(sp.course_deg % 360.0, 3) % 360.0  # 359.9999 packs as 360.0: DENIED
            if self._plane_due("course", course, c.plane_heading_deadband_deg, now_s):
                out.append(
                    M.MAVLink_command_int_message(
                        *tgt,
                        0,
                        MAV_CMD_GUIDED_CHANGE_HEADING,
                        0,
                        0,
                        float(HEADING_TYPE_COURSE_OVER_GROUND),
                        course,
                        sp.lateral_accel_mps2,
                        0.0,
                        0,
                        0,
                        0.0,
                    )
                )
        if sp.airspeed_mps is not None and self._plane_due(
            "speed", sp.airspeed_mps, c.plane_speed_deadband_mps, now_s
        ):
            out.append(
                M.MAVLink_command_int_message(
                    *tgt,
                    0,
                    MAV_CMD_GUIDED_CHANGE_SPEED,
                    0,
                    0,
                    0.0,
                    sp.airspeed_mps,
                    0.0,
                    0.0,
                    0,
                    0,
                    0.0,
                )
            )
        if sp.alt_rel_home_m is not None and self._plane_due(
            "alt", sp.alt_rel_home_m, c.plane_alt_deadband_m, now_s
        ):
            z = sp.alt_rel_home_m
            if z in (0.0, -1.0):  # ArduPlane denies these two values
                z += 0.01
            out.append(
                M.MAVLink_command_int_message(
                    *tgt,
                    MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    MAV_CMD_GUIDED_CHANGE_ALTITUDE,
                    0,
                    0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0,
                    0,
                    z,
                )
            )
        return out

    def is_current(self, seq: int, now_s: float | None = None) -> bool:
        """Whether the setpoint ``seq`` may still be written (streamer rule 3)."""
        m = self.machine
        return m is not None and m.streaming and self.schedule.is_current(seq, now_s)

    def sent(self, seq: int, now_s: float) -> None:
        """The first bytes of setpoint ``seq`` were written at ``now_s``."""
        self.schedule.sent(seq, now_s)

    def next_deadline_s(self) -> float:
        """When :meth:`poll` next has something to do."""
        t = min((p.next_s for p in self._pending.values()), default=math.inf)
        t = min(
            t,
            self._raw.hb_mono_s + self.config.link_timeout_s if self.connected else t,
            self._next_check_s if self.connected else math.inf,
        )
        m = self.machine
        if m is not None and m.state is AvoidanceState.ENTERING:
            t = min(t, self._entry_started_s + self.config.entry_timeout_s)
        plane_waits = self.firmware is Firmware.ARDUPLANE and self.state is not (
            AvoidanceState.ACTIVE
        )
        if m is not None and m.streaming and not plane_waits:
            t = min(t, self.schedule.next_deadline_s())
        if self._out:
            t = -math.inf
        return t

    def take_events(self) -> list[LinkEvent]:
        """Events since the last call."""
        out, self._events = self._events, []
        return out


_SETPOINT_COMMANDS = frozenset(
    {MAV_CMD_GUIDED_CHANGE_HEADING, MAV_CMD_GUIDED_CHANGE_SPEED, MAV_CMD_GUIDED_CHANGE_ALTITUDE}
)


def _result_name(result: int) -> str:
    entry = M.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)


_HANDLERS = {
    "HEARTBEAT": VehicleSession._on_heartbeat,
    "GLOBAL_POSITION_INT": VehicleSession._on_global_position,
    "ATTITUDE": VehicleSession._on_attitude,
    "VFR_HUD": VehicleSession._on_vfr_hud,
    "MISSION_CURRENT": VehicleSession._on_mission_current,
    "HOME_POSITION": VehicleSession._on_home,
    "ADSB_VEHICLE": VehicleSession._on_adsb,
    "COMMAND_ACK": VehicleSession._on_ack,
}

__all__ = [
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "Outgoing",
    "SessionConfig",
    "VehicleSession",
]
