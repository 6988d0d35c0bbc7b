"""What the shells' configurations share: TOML files, the tables both read, the common options.

The agent (``swarm_ca.agent.config``) and the ground station (``swarm_ca.gcs.config``) read
the same ``[zenoh]``, ``[avoidance]`` and ``[tracks]`` tables, ``origin`` and the decision rate
the same way; the command lines spell the bus and the origin with the same options. The parsers
here raise :class:`ConfigError` with a message that names the field; the callers prefix it with
where the value came from (the file, or the options).

Rules
-----
1. ``[zenoh]``: ``config`` is the Zenoh file (``config_file``); without one the session is a
   client of a router (DESIGN.md §3), with one the file says for itself.
2. ``[avoidance]``: ``dt_s`` follows the decision rate unless given, and given it must equal
   the decision period (the Kestrel commands integrate over it).
"""

from __future__ import annotations

import argparse
import math
import tomllib
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

import msgspec

from swarm_ca.core import AvoidanceParams
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.world import Origin, TrackPolicy

MAX_RATE_HZ = 100.0


class ConfigError(ValueError):
    """A configuration a process cannot start with; the message says what to fix."""


def read_toml(path: str | Path) -> dict[str, Any]:
    """A TOML file as a mapping; :class:`ConfigError` when it cannot be read or parsed."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from exc


def origin_from(value: object) -> Origin:
    """``origin = [lat_deg, lon_deg]`` or ``[lat, lon, alt_m]``."""
    if not (
        isinstance(value, list)
        and len(value) in (2, 3)
        and all(isinstance(v, int | float) for v in value)
    ):
        raise ConfigError("origin must be [lat_deg, lon_deg] or [lat, lon, alt_m]")
    try:
        return Origin(*(float(v) for v in value))
    except ValueError as exc:
        raise ConfigError(f"origin: {exc}") from exc


def origin_list(origin: Origin) -> list[float]:
    """The ``origin`` value that :func:`origin_from` reads back as ``origin``."""
    return [origin.lat_deg, origin.lon_deg, origin.alt_msl_m]


def bus_from(table: Mapping[str, Any]) -> BusConfig:
    """The ``[zenoh]`` table (rule 1)."""
    zen = dict(table)
    if "config" in zen:
        zen["config_file"] = zen.pop("config")
    if "config_file" not in zen:
        zen.setdefault("mode", "client")
    try:
        return msgspec.convert(zen, BusConfig)
    except (msgspec.ValidationError, ValueError, TypeError) as exc:
        raise ConfigError(f"zenoh: {exc}") from exc


def avoidance_from(table: Mapping[str, Any], *, rate_hz: object) -> AvoidanceParams:
    """The ``[avoidance]`` table, ``dt_s`` set from the decision rate unless given (rule 2)."""
    avoidance = dict(table)
    if "dt_s" not in avoidance and isinstance(rate_hz, int | float) and rate_hz > 0:
        avoidance["dt_s"] = 1.0 / rate_hz
    try:
        return AvoidanceParams.from_mapping(avoidance)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"avoidance: {exc}") from exc


def avoidance_table(p: AvoidanceParams) -> dict[str, Any]:
    """The ``[avoidance]`` table that :func:`avoidance_from` reads back as ``p``."""
    table = {f.name: getattr(p, f.name) for f in fields(p) if f.name != "limits"}
    table["limits"] = (
        False if p.limits is None else {f.name: getattr(p.limits, f.name) for f in fields(p.limits)}
    )
    if table["prune_radius_m"] is None:
        table["prune_radius_m"] = False
    return table


def tracks_table(t: TrackPolicy) -> dict[str, Any]:
    """The ``[tracks]`` table that :func:`tracks_from` reads back as ``t``."""
    return {f.name: getattr(t, f.name) for f in fields(t)}


def tracks_from(table: Mapping[str, Any]) -> TrackPolicy:
    """The ``[tracks]`` table."""
    try:
        return TrackPolicy(**table)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"tracks: {exc}") from exc


def check_timing(
    config: object, names: tuple[str, ...], *, rate_hz: float, avoidance: AvoidanceParams
) -> None:
    """The fields ``names`` of ``config`` are positive numbers; the rate and ``dt_s`` agree."""
    for name in names:
        v = getattr(config, name)
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ConfigError(f"{name} must be a positive number, got {v!r}")
    if rate_hz > MAX_RATE_HZ:
        raise ConfigError(f"rate_hz must be at most {MAX_RATE_HZ:g}, got {rate_hz}")
    if abs(avoidance.dt_s * rate_hz - 1.0) > 1e-9:
        raise ConfigError(
            f"avoidance.dt_s ({avoidance.dt_s} s) must be the decision period "
            f"1 / rate_hz = {1.0 / rate_hz:g} s (the Kestrel commands integrate over it);"
            " leave it out to have it set from rate_hz"
        )


# ------------------------------------------------------------------------------ command line
def add_bus_options(p: argparse.ArgumentParser) -> None:
    """``--connect``, ``--zenoh-config`` and ``--zenoh-mode``."""
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447",
    )
    p.add_argument(
        "--zenoh-config", type=Path, metavar="FILE", help="Zenoh JSON5 configuration file"
    )
    p.add_argument("--zenoh-mode", choices=("peer", "client"), help="Zenoh mode (default client)")


def bus_table(a: argparse.Namespace, table: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A ``[zenoh]`` table (a file's, if given) with the bus options on top."""
    zen = dict(table or {})
    if a.connect:
        zen["connect"] = list(a.connect)
    if a.zenoh_config is not None:
        zen["config"] = str(a.zenoh_config)
    if a.zenoh_mode is not None:
        zen["mode"] = a.zenoh_mode
    return zen


def origin_option(text: str) -> list[float]:
    """``--origin LAT,LON[,ALT_M]`` as the ``origin`` list of a configuration."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"--origin: expected LAT,LON[,ALT_M], got {text!r}") from None
    if len(values) not in (2, 3):
        raise ConfigError(f"--origin: expected LAT,LON[,ALT_M], got {text!r}")
    return values
