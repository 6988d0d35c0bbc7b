"""The ground station's configuration: a TOML file and/or command-line options (units in names).

Example (``deploy/gcs.example.toml``)::

    gcs_id = 1
    fleet = "demo"
    rate_hz = 10.0
    max_age_s = 1.5                 # inputs older than this are not used
    command_validity_s = 0.5        # each Command's valid_until_ns = decision time + this
    clear_hysteresis_s = 3.0        # bridged vehicles: conflict-free time before handing back
    origin = [39.78, -84.08, 300.0] # local frame origin (lat, lon deg; alt m MSL); optional
    command_ids = []                # vehicles to command; empty = every fresh fleet aircraft

    [zenoh]
    mode = "client"
    connect = ["tcp/127.0.0.1:7447"]

    [mavlink]                       # the ground-station radio serving aircraft without an agent
    url = "udpin:0.0.0.0:14550"
    vehicles = { 7 = 7, 8 = 8 }     # MAVLink system id = fleet vehicle id
    adsb_sensor_id = 910            # their autopilots' ADS-B In as this sensor's tracks

    [view]
    web_port = 9090                 # rerun web viewer on 127.0.0.1; omit for none
    save = "out/gcs.rrd"            # rerun recording; omit for none
    rate_hz = 5.0

    [avoidance]                     # swarm_ca.core.AvoidanceParams fields
    dmax_m = 400.0

A bad file stops start-up with a :class:`ConfigError` naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_ca.core import AvoidanceParams
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.keys import MAX_ENTITY_ID, validate_name
from swarm_ca.io.shell_config import (
    ConfigError,
    avoidance_from,
    avoidance_table,
    bus_from,
    check_timing,
    origin_from,
    origin_list,
    read_toml,
    tracks_from,
    tracks_table,
)
from swarm_ca.io.world import Origin, TrackPolicy

__all__ = [
    "ConfigError",
    "GcsConfig",
    "HubConfig",
    "ViewConfig",
    "config_from_mapping",
    "core_mapping",
    "load_config",
]


@dataclass(frozen=True, slots=True)
class HubConfig:
    """The ground-station MAVLink link: one connection, several system ids."""

    url: str
    vehicles: Mapping[int, int] = field(default_factory=dict)
    """MAVLink system id -> fleet vehicle id; empty: every system heard, id = system id."""
    adsb_sensor_id: int | None = None
    """Publish the ADS-B traffic the bridged autopilots hear (ADSB_VEHICLE) as this sensor's
    ``TrackReport``; ``None``: do not."""

    def __post_init__(self) -> None:
        if not self.url:
            raise ConfigError("mavlink.url: a connection string is needed (udpin:0.0.0.0:14550)")
        if self.adsb_sensor_id is not None and not 1 <= self.adsb_sensor_id <= MAX_ENTITY_ID:
            raise ConfigError(
                f"mavlink.adsb_sensor_id must be in 1..{MAX_ENTITY_ID}, got {self.adsb_sensor_id}"
            )
        for sysid, vid in self.vehicles.items():
            if not 1 <= sysid <= 255:
                raise ConfigError(f"mavlink.vehicles: system id {sysid} is not in 1..255")
            if not 1 <= vid <= MAX_ENTITY_ID:
                raise ConfigError(
                    f"mavlink.vehicles: vehicle id {vid} is not in 1..{MAX_ENTITY_ID}"
                )
        if len(set(self.vehicles.values())) != len(self.vehicles):
            raise ConfigError("mavlink.vehicles: two system ids map to one vehicle id")


@dataclass(frozen=True, slots=True)
class ViewConfig:
    """The operator's view (rerun)."""

    web_port: int | None = None
    save: Path | None = None
    rate_hz: float = 5.0

    def __post_init__(self) -> None:
        if self.web_port is not None and not 1 <= self.web_port <= 65535:
            raise ConfigError(f"view.web_port must be a TCP port, got {self.web_port}")
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 30):
            raise ConfigError(f"view.rate_hz must be in (0, 30], got {self.rate_hz}")

    @property
    def enabled(self) -> bool:
        """Whether anything is to be shown or saved."""
        return self.web_port is not None or self.save is not None


@dataclass(frozen=True, slots=True)
class GcsConfig:
    """Everything a ground station needs to start."""

    fleet: str
    gcs_id: int = 1
    rate_hz: float = 10.0
    max_age_s: float = 1.5
    max_future_s: float = 0.25
    command_validity_s: float = 0.5
    clear_hysteresis_s: float = 3.0
    origin: Origin | None = None
    command_ids: frozenset[int] = frozenset()
    bus: BusConfig = field(default_factory=lambda: BusConfig(mode="client"))
    hub: HubConfig | None = None
    view: ViewConfig = field(default_factory=ViewConfig)
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)
    tracks: TrackPolicy = field(default_factory=TrackPolicy)
    log: Path | None = None
    """Tick log for ``swarm-ca replay`` (every tick's inputs and commands); None: none."""

    def __post_init__(self) -> None:
        if isinstance(self.gcs_id, bool) or not 1 <= self.gcs_id <= MAX_ENTITY_ID:
            raise ConfigError(f"gcs_id must be in 1..{MAX_ENTITY_ID}, got {self.gcs_id}")
        try:
            validate_name(self.fleet)
        except ValueError as exc:
            raise ConfigError(f"fleet: {exc}") from exc
        check_timing(
            self,
            (
                "rate_hz",
                "max_age_s",
                "max_future_s",
                "command_validity_s",
                "clear_hysteresis_s",
            ),
            rate_hz=self.rate_hz,
            avoidance=self.avoidance,
        )
        if self.command_validity_s < 1.0 / self.rate_hz:
            raise ConfigError(
                f"command_validity_s ({self.command_validity_s}) must be at least one decision "
                f"period ({1.0 / self.rate_hz:.3f} s), or every command expires before the next"
            )
        if self.command_validity_s > self.max_age_s:
            raise ConfigError(
                f"command_validity_s ({self.command_validity_s}) must not exceed max_age_s "
                f"({self.max_age_s}): a command must not outlive the states it came from"
            )
        for vid in self.command_ids:
            if not 1 <= vid <= MAX_ENTITY_ID:
                raise ConfigError(f"command_ids: {vid} is not a vehicle id")

    @property
    def period_ns(self) -> int:
        """The decision period."""
        return round(1e9 / self.rate_hz)


_TOP = {
    "gcs_id",
    "fleet",
    "rate_hz",
    "max_age_s",
    "max_future_s",
    "command_validity_s",
    "clear_hysteresis_s",
    "origin",
    "command_ids",
    "zenoh",
    "mavlink",
    "view",
    "avoidance",
    "tracks",
    "log",
}


def _int_key(text: object, what: str) -> int:
    try:
        return int(str(text), 0)
    except ValueError as exc:
        raise ConfigError(f"{what}: {text!r} is not an integer") from exc


def config_from_mapping(data: Mapping[str, Any], *, source: str = "config") -> GcsConfig:
    """A :class:`GcsConfig` from a parsed TOML document (or the command line's equivalent)."""
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise ConfigError(f"{source}: unknown field(s) {', '.join(unknown)}")
    if "fleet" not in data:
        raise ConfigError(f"{source}: fleet is missing")
    kw: dict[str, Any] = {
        k: data[k]
        for k in (
            "gcs_id",
            "fleet",
            "rate_hz",
            "max_age_s",
            "max_future_s",
            "command_validity_s",
            "clear_hysteresis_s",
        )
        if k in data
    }
    try:
        if "origin" in data:
            kw["origin"] = origin_from(data["origin"])
        if "command_ids" in data:
            ids = data["command_ids"]
            if not (isinstance(ids, list) and all(isinstance(v, int) for v in ids)):
                raise ConfigError("command_ids must be a list of vehicle ids")
            kw["command_ids"] = frozenset(ids)
        if "zenoh" in data:
            kw["bus"] = bus_from(data["zenoh"])
        if "mavlink" in data:
            mav = dict(data["mavlink"])
            bad = sorted(set(mav) - {"url", "vehicles", "adsb_sensor_id"})
            if bad:
                raise ConfigError(f"mavlink: unknown field(s) {', '.join(bad)}")
            vehicles = {
                _int_key(k, "mavlink.vehicles"): _int_key(v, "mavlink.vehicles")
                for k, v in dict(mav.get("vehicles", {})).items()
            }
            adsb = mav.get("adsb_sensor_id")
            if adsb is not None and (isinstance(adsb, bool) or not isinstance(adsb, int)):
                raise ConfigError("mavlink.adsb_sensor_id must be an integer sensor id")
            kw["hub"] = HubConfig(
                url=str(mav.get("url", "")), vehicles=vehicles, adsb_sensor_id=adsb
            )
        if "view" in data:
            view = dict(data["view"])
            bad = sorted(set(view) - {"web_port", "save", "rate_hz"})
            if bad:
                raise ConfigError(f"view: unknown field(s) {', '.join(bad)}")
            kw["view"] = ViewConfig(
                web_port=view.get("web_port"),
                save=Path(str(view["save"])) if view.get("save") else None,
                rate_hz=float(view.get("rate_hz", 5.0)),
            )
        kw["avoidance"] = avoidance_from(data.get("avoidance", {}), rate_hz=kw.get("rate_hz", 10.0))
        if "tracks" in data:
            kw["tracks"] = tracks_from(data["tracks"])
        if "log" in data:
            kw["log"] = Path(str(data["log"]))
        return GcsConfig(**kw)
    except (ConfigError, TypeError) as exc:
        raise ConfigError(f"{source}: {exc}") from exc


load_config = read_toml
"""Read a TOML file as a mapping for :func:`config_from_mapping`."""


def core_mapping(cfg: GcsConfig) -> dict[str, Any]:
    """What the decision core depends on, as the mapping :func:`config_from_mapping` reads back.

    A tick log's header (``swarm_ca.gcs.ticklog``): the bus, MAVLink, view and log settings are
    the shell's and are left out.
    """
    out: dict[str, Any] = {
        "gcs_id": cfg.gcs_id,
        "fleet": cfg.fleet,
        "rate_hz": cfg.rate_hz,
        "max_age_s": cfg.max_age_s,
        "max_future_s": cfg.max_future_s,
        "command_validity_s": cfg.command_validity_s,
        "clear_hysteresis_s": cfg.clear_hysteresis_s,
        "command_ids": sorted(cfg.command_ids),
        "avoidance": avoidance_table(cfg.avoidance),
        "tracks": tracks_table(cfg.tracks),
    }
    if cfg.origin is not None:
        out["origin"] = origin_list(cfg.origin)
    return out
