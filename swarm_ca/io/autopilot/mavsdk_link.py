"""The autopilot link over MAVSDK-Python 4.x (ctypes binding, ``mavsdk.asyncio``): PX4.

Verified against simulations only (``sim.vehicle``'s PX4 and ArduCopter personalities): no PX4
build was available. MAVSDK does the MAVLink; this adapter adds what the avoidance loop needs:

- telemetry from MAVSDK's subscriptions (position, velocity NED, attitude, flight mode, armed);
  MAVSDK hides the autopilot's boot time, so ``position_boot_ms`` is -1 and the time of validity
  is the time of arrival;
- offboard velocity setpoints (``OffboardAsync.set_velocity_ned``): MAVSDK itself repeats the
  latest at 20 Hz. Latest only here as well: at most one call to MAVSDK is in flight, and a
  setpoint superseded meanwhile is never handed over. Because MAVSDK would repeat a stale
  setpoint forever, one older than ``hold_s`` is replaced by a zero velocity (hover);
- entering avoidance = ``offboard.start()`` (OFFBOARD; on ArduCopter MAVSDK uses GUIDED and
  reports it as OFFBOARD); ending = ``offboard.stop()`` then ``mission.start_mission()``
  (AUTO.MISSION resumes the mission); the transient HOLD between the two is ours;
- the avoidance state machine of :mod:`swarm_ca.io.autopilot.avoidance`, fed with MAVSDK's
  flight modes, so yielding works as with the pymavlink link.

Mode names are PX4's (``AUTO.MISSION``, ``OFFBOARD``, ``AUTO.LOITER`` for MAVSDK's HOLD ...).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import AsyncIterator, Callable
from typing import Any

from swarm_ca.io.autopilot.avoidance import AvoidanceMachine
from swarm_ca.io.autopilot.clock import Clock, MonotonicClock
from swarm_ca.io.autopilot.events import EventFanout
from swarm_ca.io.autopilot.modes import Firmware
from swarm_ca.io.autopilot.setpoints import Setpoint, VelocityNed, validate_setpoint
from swarm_ca.io.autopilot.streamer import LatencyStats
from swarm_ca.io.autopilot.types import (
    AdsbReport,
    AvoidanceOutcome,
    AvoidanceState,
    CommandRejected,
    LinkError,
    LinkEvent,
    LinkStatus,
    Telemetry,
)

_MODE_NAMES = {
    0: "UNKNOWN",
    1: "AUTO.READY",
    2: "AUTO.TAKEOFF",
    3: "AUTO.LOITER",
    4: "AUTO.MISSION",
    5: "AUTO.RTL",
    6: "AUTO.LAND",
    7: "OFFBOARD",
    8: "AUTO.FOLLOW_TARGET",
    9: "MANUAL",
    10: "ALTCTL",
    11: "POSCTL",
    12: "ACRO",
    13: "STABILIZED",
    14: "RATTITUDE",
}
MISSION_MODE = "AUTO.MISSION"
OFFBOARD_MODE = "OFFBOARD"
HOLD_MODE = "AUTO.LOITER"


def mavsdk_url(url: str) -> str:
    """MAVSDK's spelling of a pymavlink-style URL (``udpin:H:P`` -> ``udpin://H:P``)."""
    if "://" in url:
        return url
    scheme, _, rest = url.partition(":")
    mapping = {"udpin": "udpin", "udpout": "udpout", "tcp": "tcpout", "tcpin": "tcpin"}
    if scheme in mapping:
        return f"{mapping[scheme]}://{rest}"
    device, _, baud = url.partition(",")
    return f"serial://{device}:{baud or 57600}"


class MavsdkLink:
    """:class:`~swarm_ca.io.autopilot.link.AutopilotLink` over MAVSDK (PX4 offboard)."""

    def __init__(
        self,
        sdk: Any,
        system: Any,
        *,
        vehicle_id: int,
        system_id: int,
        firmware: Firmware,
        hold_s: float = 1.0,
        telemetry_hz: float = 10.0,
        clock: Clock | None = None,
    ) -> None:
        from mavsdk.asyncio.plugins.mission import MissionAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        self._sdk = sdk
        self._system = system
        self._vehicle_id = vehicle_id
        self._system_id = system_id
        self._firmware = firmware
        self.hold_s = hold_s
        self.telemetry_hz = telemetry_hz
        self.clock: Clock = clock or MonotonicClock()
        self._telemetry_plugin = TelemetryAsync(system)
        self._offboard = OffboardAsync(system)
        self._mission = MissionAsync(system)
        self._fanout = EventFanout()
        self._machine = AvoidanceMachine(
            vehicle_id=vehicle_id, mission_mode=MISSION_MODE, guided_mode=OFFBOARD_MODE
        )
        self._latency = LatencyStats()
        self._tasks: list[asyncio.Task[None]] = []
        self._pos: Any = None
        self._pos_s = 0.0
        self._vel: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._att: tuple[float, float, float] | None = None
        self._mode_code = 0
        self._mode_known = False
        self._armed = False
        self._armed_known = False
        self._hb_s = -math.inf
        self._latest: tuple[int, Setpoint, float] | None = None
        self._seq = 0
        self._sent_seq = 0
        self._wake = asyncio.Event()
        self._transition = False
        self._pending_mode: str | None = None
        self._closed = False
        self._rejected: dict[str, int] = {}

    @staticmethod
    async def open(
        url: str, *, vehicle_id: int | None = None, timeout_s: float = 30.0, hold_s: float = 1.0
    ) -> MavsdkLink:
        """Connect, wait for the first autopilot and start the subscriptions."""
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
        from mavsdk.autopilot import Autopilot
        from mavsdk.vehicle import Vehicle

        cfg = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        sdk = Mavsdk(cfg)
        try:
            await sdk.add_any_connection(mavsdk_url(url))
            system = await sdk.first_autopilot(timeout_s=timeout_s)
            if system is None:
                raise LinkError(f"no autopilot on {url!r} within {timeout_s} s")
            sysid = int(await system.get_system_id())
            kind = await system.autopilot_type()
            if kind != Autopilot.PX4 and await system.vehicle_type() == Vehicle.FIXED_WING:
                # MAVLINK.md: ArduPlane ignores horizontal offboard targets.
                raise LinkError(
                    "MAVSDK offboard is meaningless for ArduPlane: use the pymavlink "
                    "link (GUIDED_CHANGE_* targets)"
                )
            firmware = Firmware.PX4 if kind == Autopilot.PX4 else Firmware.ARDUCOPTER
            link = MavsdkLink(
                sdk,
                system,
                vehicle_id=sysid if vehicle_id is None else vehicle_id,
                system_id=sysid,
                firmware=firmware,
                hold_s=hold_s,
            )
            link._start()
            return link
        except BaseException:
            sdk.destroy()
            raise

    def _start(self) -> None:
        t = self._telemetry_plugin
        self._tasks = [
            asyncio.create_task(self._follow(t.subscribe_position(), self._on_position)),
            asyncio.create_task(self._follow(t.subscribe_velocity_ned(), self._on_velocity)),
            asyncio.create_task(self._follow(t.subscribe_attitude_euler(), self._on_attitude)),
            asyncio.create_task(self._follow(t.subscribe_flight_mode(), self._on_mode)),
            asyncio.create_task(self._follow(t.subscribe_armed(), self._on_armed)),
            asyncio.create_task(self._stream()),
            asyncio.create_task(self._request_rates()),
        ]

    async def _request_rates(self) -> None:
        """Ask for the telemetry rates (ArduPilot streams nothing unasked; PX4 ignores extras)."""
        t = self._telemetry_plugin
        for setter in (t.set_rate_position, t.set_rate_velocity_ned, t.set_rate_attitude_euler):
            with contextlib.suppress(Exception):
                await asyncio.wait_for(setter(self.telemetry_hz), 3.0)

    async def _follow(self, gen: AsyncIterator[Any], handler: Callable[[Any], None]) -> None:
        async for value in gen:
            handler(value)

    # ------------------------------------------------------------------ telemetry
    def _on_position(self, p: Any) -> None:
        vals = (p.latitude_deg, p.longitude_deg, p.absolute_altitude_m, p.relative_altitude_m)
        if not all(math.isfinite(v) for v in vals) or abs(vals[0]) > 90 or abs(vals[1]) > 180:
            self._rejected["position"] = self._rejected.get("position", 0) + 1
            return
        self._pos = p
        self._pos_s = self.clock.now()
        self._hb_s = self._pos_s

    def _on_velocity(self, v: Any) -> None:
        vals = (v.north_m_s, v.east_m_s, v.down_m_s)
        if all(math.isfinite(x) for x in vals):
            self._vel = (float(vals[0]), float(vals[1]), float(vals[2]))

    def _on_attitude(self, a: Any) -> None:
        self._att = (math.radians(a.roll_deg), math.radians(a.pitch_deg), math.radians(a.yaw_deg))

    def _on_armed(self, armed: Any) -> None:
        self._armed = bool(armed)
        self._armed_known = True

    def _on_mode(self, mode: Any) -> None:
        self._mode_code = int(mode)
        self._mode_known = True
        name = _MODE_NAMES.get(self._mode_code, f"MODE({self._mode_code})")
        if self._transition:
            self._pending_mode = name  # the HOLD between offboard.stop() and start_mission()
            return
        self._observe(name)

    def _observe(self, name: str) -> None:
        before = self._machine.state
        self._machine.on_mode(self.clock.now(), name)
        self._flush(before)

    def _flush(self, before: AvoidanceState) -> None:
        for ev in self._machine.take_events():
            self._fanout.deliver(ev)
        if self._machine.state is not before and not self._machine.streaming:
            self._latest = None
        self._fanout.poke()

    # ------------------------------------------------------------------ AutopilotLink
    @property
    def vehicle_id(self) -> int:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._vehicle_id

    @property
    def firmware(self) -> Firmware:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._firmware

    def telemetry(self) -> Telemetry | None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        p = self._pos
        if p is None or not (self._mode_known and self._armed_known):
            return None  # a snapshot is whole or absent
        roll, pitch, yaw = self._att if self._att is not None else (None, None, None)
        wall = time.time() - time.monotonic()
        return Telemetry(
            vehicle_id=self._vehicle_id,
            system_id=self._system_id,
            firmware=self._firmware,
            lat_deg=float(p.latitude_deg),
            lon_deg=float(p.longitude_deg),
            alt_msl_m=float(p.absolute_altitude_m),
            alt_rel_home_m=float(p.relative_altitude_m),
            vel_ned_mps=self._vel,
            position_monotonic_s=self._pos_s,
            position_boot_ms=-1,
            position_stamp_ns=round((self._pos_s + wall) * 1e9),
            mode=_MODE_NAMES.get(self._mode_code, f"MODE({self._mode_code})"),
            custom_mode=self._mode_code,
            armed=self._armed,
            heartbeat_monotonic_s=self._hb_s,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            groundspeed_mps=math.hypot(self._vel[0], self._vel[1]),
            home_alt_msl_m=float(p.absolute_altitude_m - p.relative_altitude_m),
        )

    def adsb_traffic(self) -> dict[int, AdsbReport]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return {}

    def subscribe(self, callback: Callable[[LinkEvent], None]) -> Callable[[], None]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._fanout.subscribe(callback)

    def events(self) -> AsyncIterator[LinkEvent]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._fanout.events()

    @property
    def avoidance_state(self) -> AvoidanceState:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._machine.state

    @property
    def yielded(self) -> bool:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._machine.state is AvoidanceState.YIELDED

    def latency(self) -> LatencyStats:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return self._latency

    def rejected(self) -> dict[str, int]:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        return dict(self._rejected)

    def set_setpoint(self, setpoint: Setpoint) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        problem = validate_setpoint(setpoint)
        if problem is None and not isinstance(setpoint, VelocityNed):
            problem = "MAVSDK offboard flies VelocityNed setpoints only"
        if problem is not None:
            self._rejected[problem] = self._rejected.get(problem, 0) + 1
            return
        self._seq += 1
        if self._latest is not None and self._latest[0] > self._sent_seq:
            self._latency.superseded += 1
        self._latest = (self._seq, setpoint, self.clock.now())
        self._wake.set()

    async def _hand_over(self, setpoint: VelocityNed) -> None:
        from mavsdk.asyncio.plugins.offboard import VelocityNedYaw

        n, e, d = setpoint.vel_ned_mps
        yaw = (
            math.degrees(math.atan2(e, n))
            if math.hypot(n, e) > 0.5
            else (math.degrees(self._att[2]) if self._att is not None else 0.0)
        )
        await self._offboard.set_velocity_ned(VelocityNedYaw(n, e, d, yaw))

    async def _stream(self) -> None:
        """Hand the latest setpoint to MAVSDK, one call at a time (module docstring)."""
        while not self._closed:
            self._wake.clear()
            latest = self._latest
            now = self.clock.now()
            if latest is not None and latest[0] > self._sent_seq and self._machine.streaming:
                seq, sp, offered = latest
                assert isinstance(sp, VelocityNed)
                try:
                    await self._hand_over(sp)
                except Exception:
                    self._rejected["set_velocity_ned"] = (
                        self._rejected.get("set_velocity_ned", 0) + 1
                    )
                self._sent_seq = seq
                self._latency.add(self.clock.now() - offered)
                continue
            if (
                latest is not None
                and self._machine.streaming
                and now - latest[2] > self.hold_s
                and latest[1] != VelocityNed((0.0, 0.0, 0.0))
            ):
                self._latency.expired += 1
                with contextlib.suppress(Exception):
                    await self._hand_over(VelocityNed((0.0, 0.0, 0.0)))
                self._latest = (latest[0], VelocityNed((0.0, 0.0, 0.0)), latest[2])
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), 0.1)

    async def enter_avoidance(self, *, timeout_s: float = 5.0) -> AvoidanceOutcome:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        from mavsdk.plugins.offboard import OffboardError

        now = self.clock.now()
        telemetry = self.telemetry()
        if telemetry is None:
            return AvoidanceOutcome(AvoidanceState.IDLE, "no telemetry yet")
        if self._machine.mode is None:
            self._machine.on_mode(now, telemetry.mode)
            self._machine.take_events()
        before = self._machine.state
        refused = self._machine.enter(now, armed=self._armed)
        if refused is not None:
            return refused
        self._flush(before)
        latest = self._latest
        if latest is None:
            before = self._machine.state
            self._machine.on_mode_answer(
                now, OFFBOARD_MODE, accepted=False, detail="no setpoint offered before entering"
            )
            self._flush(before)
            return AvoidanceOutcome(self._machine.state, self._machine.last_reason)
        assert isinstance(latest[1], VelocityNed)
        try:
            await self._hand_over(latest[1])
            self._sent_seq = latest[0]
            await asyncio.wait_for(self._offboard.start(), timeout_s)
            accepted, detail = True, "offboard started"
        except (OffboardError, TimeoutError) as exc:
            accepted, detail = False, str(exc)
            self._fanout.deliver(CommandRejected(self._vehicle_id, 176, None, self.clock.now()))
        before = self._machine.state
        self._machine.on_mode_answer(
            self.clock.now(), OFFBOARD_MODE, accepted=accepted, detail=detail
        )
        self._flush(before)
        return AvoidanceOutcome(self._machine.state, self._machine.last_reason)

    async def end_avoidance(self, *, timeout_s: float = 5.0) -> AvoidanceOutcome:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        from mavsdk.plugins.mission import MissionError
        from mavsdk.plugins.offboard import OffboardError

        before = self._machine.state
        not_avoiding = self._machine.end(self.clock.now())
        if not_avoiding is not None:
            return not_avoiding
        self._flush(before)
        self._transition = True
        ok, detail = True, ""
        try:
            with contextlib.suppress(OffboardError):
                await asyncio.wait_for(self._offboard.stop(), timeout_s)
            await asyncio.wait_for(self._mission.start_mission(), timeout_s)
        except (MissionError, TimeoutError) as exc:
            ok, detail = False, str(exc)
        finally:
            self._transition = False
        before = self._machine.state
        if not ok:
            self._machine.on_mode_answer(
                self.clock.now(), MISSION_MODE, accepted=False, detail=detail
            )
            self._flush(before)
        deadline = time.monotonic() + timeout_s
        pending, self._pending_mode = self._pending_mode, None
        if pending is not None and pending != HOLD_MODE:
            self._observe(pending)
        while self._machine.state is AvoidanceState.RETURNING and time.monotonic() < deadline:
            await self._fanout.wait_change(0.1)
            current = _MODE_NAMES.get(self._mode_code, "")
            if current == MISSION_MODE:
                self._observe(current)
        return AvoidanceOutcome(self._machine.state, self._machine.last_reason)

    def end_encounter(self) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        before = self._machine.state
        self._machine.end_encounter(self.clock.now())
        self._flush(before)

    async def close(self) -> None:
        """See :class:`~swarm_ca.io.autopilot.link.AutopilotLink`."""
        if self._closed:
            return
        self._closed = True
        self._wake.set()
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        self._fanout.deliver(LinkStatus(self._vehicle_id, False, self.clock.now()))
        with contextlib.suppress(Exception):
            self._sdk.destroy()
