"""Zenoh session configuration: a JSON5 file and/or explicit options; times in ms as Zenoh's.

Rules
-----
1. Without a file, a session starts from Zenoh's defaults with three of ours on top: peer
   mode, multicast scouting off, and a 1000 ms link lease so that a dead process is noticed
   within about a second (DESIGN.md §3).
2. With a file, the file is the base and only the options that are set (not ``None``)
   override it; our defaults are not applied over what the file says.
3. ``overrides`` are raw ``(path, json5 value)`` pairs applied last, for anything the named
   options do not cover (e.g. ``("scouting/delay", "0")``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Final, Literal

import msgspec
import zenoh

Mode = Literal["peer", "client", "router"]

MODES: Final = ("peer", "client", "router")
DEFAULT_MODE: Final[Mode] = "peer"
DEFAULT_LEASE_MS: Final = 1_000


class BusConfig(msgspec.Struct, frozen=True, kw_only=True):
    """How to open a Zenoh session (module rules 1-3).

    Attributes
    ----------
    config_file : str or None
        A Zenoh JSON5 configuration file, the base when given.
    mode : {"peer", "client", "router"} or None
        Zenoh mode. Vehicles on a secured network are clients of routers (DESIGN.md §3).
    listen, connect : tuple of str or None
        Endpoints such as ``"tcp/127.0.0.1:7447"``.
    multicast_scouting : bool or None
        UDP multicast discovery.
    lease_ms : int or None
        ``transport/link/tx/lease``: how long a silent link is kept before it (and every
        liveliness token behind it) is dropped.
    overrides : tuple of (str, str)
        Raw ``(config path, JSON5 value)`` insertions, applied last.
    """

    config_file: str | None = None
    mode: Mode | None = None
    listen: tuple[str, ...] | None = None
    connect: tuple[str, ...] | None = None
    multicast_scouting: bool | None = None
    lease_ms: int | None = None
    overrides: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.lease_ms is not None and self.lease_ms <= 0:
            raise ValueError(f"lease_ms must be positive, got {self.lease_ms}")


def to_zenoh_config(config: BusConfig) -> zenoh.Config:
    """Build the ``zenoh.Config`` that ``config`` describes (module rules 1-3).

    Raises
    ------
    zenoh.ZError
        When the file does not parse or a value is not valid for Zenoh.
    """
    if config.config_file is None:
        z = zenoh.Config()
        mode: Mode | None = DEFAULT_MODE if config.mode is None else config.mode
        multicast: bool | None = (
            False if config.multicast_scouting is None else config.multicast_scouting
        )
        lease_ms: int | None = DEFAULT_LEASE_MS if config.lease_ms is None else config.lease_ms
    else:
        z = zenoh.Config.from_file(Path(config.config_file))
        mode, multicast, lease_ms = config.mode, config.multicast_scouting, config.lease_ms
    if mode is not None:
        z.insert_json5("mode", json.dumps(mode))
    if config.listen is not None:
        z.insert_json5("listen/endpoints", json.dumps(list(config.listen)))
    if config.connect is not None:
        z.insert_json5("connect/endpoints", json.dumps(list(config.connect)))
    if multicast is not None:
        z.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
    if lease_ms is not None:
        z.insert_json5("transport/link/tx/lease", json.dumps(lease_ms))
    for path, value in config.overrides:
        z.insert_json5(path, value)
    return z
