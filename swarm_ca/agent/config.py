"""An agent's configuration: a TOML file and/or command-line options (units in the names).

Example (``deploy/agent.example.toml``)::

    vehicle_id = 1
    fleet = "demo"
    mavlink = "udpin:127.0.0.1:14551"   # pymavlink/MAVProxy connection string, or mavsdk+udpin://
    rate_hz = 10.0
    max_age_s = 1.5                     # inputs older than this are not used
    clear_hysteresis_s = 3.0            # conflict-free time before handing back to the mission
    origin = [39.78, -84.08, 300.0]     # local frame origin (lat, lon deg; alt m MSL); optional
    log = "runs/agent-1.tlog"           # tick log for `swarm-ca replay`; optional

    [zenoh]                             # swarm_ca.io.bus_config.BusConfig fields
    mode = "client"
    connect = ["tcp/127.0.0.1:7447"]

    [gcs]
    follow = true                       # fly the ground station's commands while fresh
    takeover_hysteresis_s = 2.0

    [avoidance]                         # swarm_ca.core.AvoidanceParams fields
    dmax_m = 400.0

A bad file stops start-up with a :class:`ConfigError` naming the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_ca.core import AvoidanceParams
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.keys import validate_name
from swarm_ca.io.shell_config import (
    ConfigError,
    avoidance_from,
    bus_from,
    check_timing,
    origin_from,
    read_toml,
    tracks_from,
)
from swarm_ca.io.world import Origin, TrackPolicy

__all__ = ["AgentConfig", "ConfigError", "config_from_mapping", "load_config", "read_toml"]


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """Everything an agent needs to start."""

    vehicle_id: int
    fleet: str
    mavlink: str
    system_id: int | None = None
    rate_hz: float = 10.0
    max_age_s: float = 1.5
    max_future_s: float = 0.25
    clear_hysteresis_s: float = 3.0
    follow_gcs: bool = True
    takeover_hysteresis_s: float = 2.0
    origin: Origin | None = None
    log: Path | None = None
    bus: BusConfig = field(default_factory=lambda: BusConfig(mode="client"))
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)
    tracks: TrackPolicy = field(default_factory=TrackPolicy)

    def __post_init__(self) -> None:
        if not 1 <= self.vehicle_id <= 2**32 - 1:
            raise ConfigError(f"vehicle_id must be in 1..4294967295, got {self.vehicle_id}")
        try:
            validate_name(self.fleet)
        except ValueError as exc:
            raise ConfigError(f"fleet: {exc}") from exc
        if not self.mavlink:
            raise ConfigError("mavlink: a connection string is needed (e.g. udpin:127.0.0.1:14551)")
        check_timing(
            self,
            (
                "rate_hz",
                "max_age_s",
                "max_future_s",
                "clear_hysteresis_s",
                "takeover_hysteresis_s",
            ),
            rate_hz=self.rate_hz,
            avoidance=self.avoidance,
        )

    @property
    def period_ns(self) -> int:
        """The decision period."""
        return round(1e9 / self.rate_hz)


_TOP = {
    "vehicle_id",
    "fleet",
    "mavlink",
    "system_id",
    "rate_hz",
    "max_age_s",
    "max_future_s",
    "clear_hysteresis_s",
    "origin",
    "log",
    "zenoh",
    "gcs",
    "avoidance",
    "tracks",
}


def config_from_mapping(data: Mapping[str, Any], *, source: str = "config") -> AgentConfig:
    """An :class:`AgentConfig` from a parsed TOML document."""
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise ConfigError(f"{source}: unknown field(s) {', '.join(unknown)}")
    for key in ("vehicle_id", "fleet", "mavlink"):
        if key not in data:
            raise ConfigError(f"{source}: {key} is missing")
    kw: dict[str, Any] = {
        k: data[k]
        for k in (
            "vehicle_id",
            "fleet",
            "mavlink",
            "system_id",
            "rate_hz",
            "max_age_s",
            "max_future_s",
            "clear_hysteresis_s",
        )
        if k in data
    }
    try:
        if not isinstance(kw["vehicle_id"], int) or isinstance(kw["vehicle_id"], bool):
            raise ConfigError("vehicle_id must be an integer")
        if "origin" in data:
            kw["origin"] = origin_from(data["origin"])
        if "log" in data:
            kw["log"] = Path(str(data["log"]))
        if "zenoh" in data:
            kw["bus"] = bus_from(data["zenoh"])
        if "gcs" in data:
            gcs = data["gcs"]
            bad = sorted(set(gcs) - {"follow", "takeover_hysteresis_s"})
            if bad:
                raise ConfigError(f"gcs: unknown field(s) {', '.join(bad)}")
            if "follow" in gcs:
                if not isinstance(gcs["follow"], bool):
                    raise ConfigError("gcs.follow must be true or false")
                kw["follow_gcs"] = gcs["follow"]
            if "takeover_hysteresis_s" in gcs:
                kw["takeover_hysteresis_s"] = gcs["takeover_hysteresis_s"]
        kw["avoidance"] = avoidance_from(data.get("avoidance", {}), rate_hz=kw.get("rate_hz", 10.0))
        if "tracks" in data:
            kw["tracks"] = tracks_from(data["tracks"])
        return AgentConfig(**kw)
    except (ConfigError, TypeError) as exc:
        raise ConfigError(f"{source}: {exc}") from exc


def load_config(path: str | Path, **overrides: Any) -> AgentConfig:
    """Read a TOML file; keyword overrides (not None) replace its values."""
    p = Path(path)
    data = read_toml(p)
    merged = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    return config_from_mapping(merged, source=str(p))
