"""The autopilot link: telemetry in, avoidance setpoints out, over MAVLink (pymavlink or MAVSDK).

Start a link from a URL with :func:`open_link`::

    link = await open_link("udpin:127.0.0.1:14550")            # pymavlink: ArduPilot, PX4
    link = await open_link("mavsdk+udpin://127.0.0.1:14540")   # MAVSDK-Python: PX4

and use it through :class:`AutopilotLink`. A ground station serving several system ids on one
radio uses :func:`open_hub` and ``hub.vehicle(vehicle_id)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from swarm_ca.io.autopilot.avoidance import AvoidanceMachine
from swarm_ca.io.autopilot.clock import BootClock, Clock, ManualClock, MonotonicClock
from swarm_ca.io.autopilot.fake import FakeAutopilotLink
from swarm_ca.io.autopilot.link import AutopilotLink
from swarm_ca.io.autopilot.modes import Firmware
from swarm_ca.io.autopilot.session import SessionConfig, VehicleSession
from swarm_ca.io.autopilot.setpoints import (
    AttitudeTarget,
    OwnState,
    PlaneGuidedTargets,
    PlaneLimits,
    Setpoint,
    VelocityNed,
    setpoint_for,
    setpoint_from_kestrel,
)
from swarm_ca.io.autopilot.streamer import LatencyStats, StreamSchedule
from swarm_ca.io.autopilot.types import (
    AdsbReport,
    AvoidanceChanged,
    AvoidanceOutcome,
    AvoidanceState,
    CommandRejected,
    LinkError,
    LinkEvent,
    LinkStatus,
    ModeChanged,
    ModeSource,
    Telemetry,
)


async def open_link(
    url: str,
    *,
    system_id: int | None = None,
    vehicle_id: int | None = None,
    source_system: int = 245,
    config: SessionConfig | None = None,
    timeout_s: float = 30.0,
) -> AutopilotLink:
    """Open a link to one vehicle and wait for its autopilot.

    ``url`` is a pymavlink connection string (``udpin:H:P``, ``udpout:H:P``, ``tcp:H:P``,
    ``tcpin:H:P``, ``DEVICE,BAUD``), or one prefixed ``mavsdk+`` to use MAVSDK-Python
    (``mavsdk+udpin://H:P`` or ``mavsdk+udpin:H:P``). ``system_id`` picks one MAVLink system on
    a shared link (default: the first autopilot heard); ``vehicle_id`` is the fleet id it is
    known by (default: its system id).
    """
    if url.startswith("mavsdk+"):
        from swarm_ca.io.autopilot.mavsdk_link import MavsdkLink

        return await MavsdkLink.open(
            url[len("mavsdk+") :], vehicle_id=vehicle_id, timeout_s=timeout_s
        )
    from swarm_ca.io.autopilot.pymavlink_link import open_vehicle

    return await open_vehicle(
        url,
        system_id=system_id,
        vehicle_id=vehicle_id,
        source_system=source_system,
        config=config or SessionConfig(),
        timeout_s=timeout_s,
    )


if TYPE_CHECKING:
    from swarm_ca.io.autopilot.pymavlink_link import MavlinkHub


async def open_hub(
    url: str,
    *,
    vehicle_ids: Mapping[int, int] | Callable[[int], int] | None = None,
    system_ids: frozenset[int] | None = None,
    source_system: int = 245,
    config: SessionConfig | None = None,
) -> MavlinkHub:
    """One pymavlink connection serving every vehicle heard on it (a ground-station radio).

    ``vehicle_ids`` maps MAVLink system ids to fleet vehicle ids (default: equal);
    ``system_ids`` limits which system ids are served. Get links with
    ``await hub.wait_vehicle(vehicle_id)`` or ``hub.vehicle(vehicle_id)``; ``await hub.close()``.
    """
    from swarm_ca.io.autopilot.pymavlink_link import open_hub as _open_hub

    return await _open_hub(
        url,
        vehicle_ids=vehicle_ids,
        system_ids=system_ids,
        source_system=source_system,
        config=config or SessionConfig(),
    )


__all__ = [
    "AdsbReport",
    "AttitudeTarget",
    "AutopilotLink",
    "AvoidanceChanged",
    "AvoidanceMachine",
    "AvoidanceOutcome",
    "AvoidanceState",
    "BootClock",
    "Clock",
    "CommandRejected",
    "FakeAutopilotLink",
    "Firmware",
    "LatencyStats",
    "LinkError",
    "LinkEvent",
    "LinkStatus",
    "ManualClock",
    "ModeChanged",
    "ModeSource",
    "MonotonicClock",
    "OwnState",
    "PlaneGuidedTargets",
    "PlaneLimits",
    "SessionConfig",
    "Setpoint",
    "StreamSchedule",
    "Telemetry",
    "VehicleSession",
    "VelocityNed",
    "open_hub",
    "open_link",
    "setpoint_for",
    "setpoint_from_kestrel",
]
