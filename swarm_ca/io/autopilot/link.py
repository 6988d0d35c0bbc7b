"""The interface the agent and the ground station use to fly one vehicle: :class:`AutopilotLink`.

Implementations: :class:`~swarm_ca.io.autopilot.pymavlink_link.VehicleLink` (pymavlink;
ArduCopter, ArduPlane, and PX4 over plain MAVLink), :class:`~swarm_ca.io.autopilot.mavsdk_link.
MavsdkLink` (MAVSDK-Python; PX4, and ArduCopter through GUIDED) and the in-memory
:class:`~swarm_ca.io.autopilot.fake.FakeAutopilotLink` for tests. Every method is called from
the asyncio loop that opened the link; none blocks it.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable
from typing import Protocol

from swarm_ca.io.autopilot.modes import Firmware
from swarm_ca.io.autopilot.setpoints import Setpoint
from swarm_ca.io.autopilot.streamer import LatencyStats
from swarm_ca.io.autopilot.types import (
    AdsbReport,
    AvoidanceOutcome,
    AvoidanceState,
    LinkEvent,
    Telemetry,
)


class AutopilotLink(Protocol):
    """One vehicle's autopilot, as the avoidance loop sees it."""

    @property
    def vehicle_id(self) -> int:
        """The fleet vehicle id (DESIGN.md §4), mapped from the MAVLink system id."""
        ...

    @property
    def firmware(self) -> Firmware:
        """Which autopilot this is (from its HEARTBEAT)."""
        ...

    def telemetry(self) -> Telemetry | None:
        """The latest telemetry snapshot (never blocks; None before the first position)."""
        ...

    def adsb_traffic(self) -> dict[int, AdsbReport]:
        """The latest ADSB_VEHICLE report per ICAO address heard through this vehicle."""
        ...

    def subscribe(self, callback: Callable[[LinkEvent], None]) -> Callable[[], None]:
        """Call ``callback`` (in the loop) for every event; returns the unsubscribe function."""
        ...

    def events(self) -> AsyncIterator[LinkEvent]:
        """The events as an async iterator (bounded: the oldest are dropped if unread)."""
        ...

    @property
    def avoidance_state(self) -> AvoidanceState:
        """IDLE, ENTERING, ACTIVE, RETURNING or YIELDED."""
        ...

    @property
    def yielded(self) -> bool:
        """True when someone else took the vehicle during this encounter."""
        ...

    async def enter_avoidance(self) -> AvoidanceOutcome:
        """Leave the mission mode for the guided/offboard mode; returns when ACTIVE or refused.

        Offer a first setpoint before (PX4 needs setpoints flowing to accept OFFBOARD).
        """
        ...

    def set_setpoint(self, setpoint: Setpoint) -> None:
        """Hand over the latest setpoint: sent at once, repeated at the fixed rate.

        Latest only. Ignored, and counted, when not avoiding or when unusable.
        """
        ...

    async def end_avoidance(self) -> AvoidanceOutcome:
        """Stop streaming at once and hand back to the mission mode; returns when IDLE.

        No hysteresis here: the caller decides when the conflict is over (the shells use
        :func:`swarm_ca.io.encounter.hold_step`).
        """
        ...

    def end_encounter(self) -> None:
        """The encounter is over: a yielded link may take control in the next one."""
        ...

    def latency(self) -> LatencyStats:
        """Decision-to-first-bytes latency of the setpoints."""
        ...

    def rejected(self) -> dict[str, int]:
        """Autopilot messages dropped at the edge (malformed, out of range, no fix), per reason."""
        ...

    async def close(self) -> None:
        """Stop streaming and release the connection."""
        ...
