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

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import msgspec

from swarm_ca.core import AvoidanceParams
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.keys import validate_name
from swarm_ca.io.world import Origin, TrackPolicy


class ConfigError(ValueError):
    """A configuration that cannot start an agent; the message says what to fix."""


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
        for name in (
            "rate_hz",
            "max_age_s",
            "max_future_s",
            "clear_hysteresis_s",
            "takeover_hysteresis_s",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")
        if self.rate_hz > 100:
            raise ConfigError(f"rate_hz must be at most 100, got {self.rate_hz}")
        if abs(self.avoidance.dt_s * self.rate_hz - 1.0) > 1e-9:
            raise ConfigError(
                f"avoidance.dt_s ({self.avoidance.dt_s} s) must be the decision period "
                f"1 / rate_hz = {1.0 / self.rate_hz:g} s (the Kestrel commands integrate over it);"
                " leave it out to have it set from rate_hz"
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
    if not isinstance(kw["vehicle_id"], int) or isinstance(kw["vehicle_id"], bool):
        raise ConfigError(f"{source}: vehicle_id must be an integer")
    if "origin" in data:
        o = data["origin"]
        if not (
            isinstance(o, list) and len(o) in (2, 3) and all(isinstance(v, int | float) for v in o)
        ):
            raise ConfigError(f"{source}: origin must be [lat_deg, lon_deg] or [lat, lon, alt_m]")
        try:
            kw["origin"] = Origin(*(float(v) for v in o))
        except ValueError as exc:
            raise ConfigError(f"{source}: origin: {exc}") from exc
    if "log" in data:
        kw["log"] = Path(str(data["log"]))
    if "zenoh" in data:
        try:
            zen = dict(data["zenoh"])
            if "config" in zen:
                zen["config_file"] = zen.pop("config")
            if "config_file" not in zen:
                # Vehicles are clients of a router unless told otherwise (DESIGN.md §3); a
                # Zenoh file, when given, says for itself.
                zen.setdefault("mode", "client")
            kw["bus"] = msgspec.convert(zen, BusConfig)
        except (msgspec.ValidationError, ValueError, TypeError) as exc:
            raise ConfigError(f"{source}: zenoh: {exc}") from exc
    if "gcs" in data:
        gcs = data["gcs"]
        bad = sorted(set(gcs) - {"follow", "takeover_hysteresis_s"})
        if bad:
            raise ConfigError(f"{source}: gcs: unknown field(s) {', '.join(bad)}")
        if "follow" in gcs:
            if not isinstance(gcs["follow"], bool):
                raise ConfigError(f"{source}: gcs.follow must be true or false")
            kw["follow_gcs"] = gcs["follow"]
        if "takeover_hysteresis_s" in gcs:
            kw["takeover_hysteresis_s"] = gcs["takeover_hysteresis_s"]
    avoidance = dict(data.get("avoidance", {}))
    rate = kw.get("rate_hz", 10.0)
    if "dt_s" not in avoidance and isinstance(rate, int | float) and rate > 0:
        avoidance["dt_s"] = 1.0 / rate
    try:
        kw["avoidance"] = AvoidanceParams.from_mapping(avoidance)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{source}: avoidance: {exc}") from exc
    if "tracks" in data:
        try:
            kw["tracks"] = TrackPolicy(**data["tracks"])
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"{source}: tracks: {exc}") from exc
    try:
        return AgentConfig(**kw)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from exc
    except TypeError as exc:
        raise ConfigError(f"{source}: {exc}") from exc


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file as a mapping; :class:`ConfigError` when it cannot be read or parsed."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from exc


def load_config(path: str | Path, **overrides: Any) -> AgentConfig:
    """Read a TOML file; keyword overrides (not None) replace its values."""
    p = Path(path)
    data = read_toml(p)
    merged = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    return config_from_mapping(merged, source=str(p))


def with_overrides(config: AgentConfig, **overrides: Any) -> AgentConfig:
    """``config`` with the given fields replaced (None values are ignored)."""
    return replace(config, **{k: v for k, v in overrides.items() if v is not None})
