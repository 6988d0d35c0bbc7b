"""``swarm-ca agent``: one aircraft's avoidance process (companion computer)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarm_ca.agent.config import AgentConfig, ConfigError, config_from_mapping, read_toml
from swarm_ca.agent.shell import run_agent
from swarm_ca.io.autopilot import LinkError
from swarm_ca.io.bus import BusOpenError
from swarm_ca.io.shell_config import add_bus_options, bus_table, origin_option


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swarm-ca agent",
        description="Run one aircraft's collision-avoidance agent: read its autopilot over "
        "MAVLink, share its state over Zenoh, decide its own avoidance, command the autopilot.",
    )
    p.add_argument("--config", type=Path, help="agent configuration (TOML); options override it")
    p.add_argument("--vehicle-id", type=int, help="fleet-unique vehicle id, 1..4294967295")
    p.add_argument("--fleet", help="fleet name (the bus key segment)")
    p.add_argument(
        "--mavlink",
        help="autopilot connection, e.g. udpin:127.0.0.1:14551, "
        "tcp:127.0.0.1:5760, /dev/ttyACM0,115200, mavsdk+udpin://127.0.0.1:14540",
    )
    p.add_argument("--system-id", type=int, help="MAVLink system id on a shared link")
    add_bus_options(p)
    p.add_argument("--rate-hz", type=float, help="decision rate (default 10)")
    p.add_argument("--origin", help="local frame origin LAT,LON[,ALT_M]")
    p.add_argument("--log", type=Path, help="write a tick log for `swarm-ca replay`")
    p.add_argument(
        "--no-follow-gcs",
        action="store_true",
        help="never fly the ground station's commands (decide alone even when one is present)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def build_config(a: argparse.Namespace) -> AgentConfig:
    """The configuration from the file (if any) with the options on top, table by table."""
    data: dict[str, Any] = {} if a.config is None else read_toml(a.config)
    source = "options" if a.config is None else f"{a.config} with options"
    for name in ("vehicle_id", "fleet", "mavlink", "system_id", "rate_hz"):
        if getattr(a, name) is not None:
            data[name] = getattr(a, name)
    if a.log is not None:
        data["log"] = str(a.log)
    if a.origin is not None:
        data["origin"] = origin_option(a.origin)
    if a.no_follow_gcs:
        data["gcs"] = {**data.get("gcs", {}), "follow": False}
    data["zenoh"] = bus_table(a, data.get("zenoh"))
    return config_from_mapping(data, source=source)


def main(argv: Sequence[str]) -> int:
    """Run the command; returns the exit status."""
    a = _parser().parse_args(list(argv))
    logging.basicConfig(
        level=logging.DEBUG if a.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        config = build_config(a)
    except ConfigError as exc:
        print(f"swarm-ca agent: {exc}", file=sys.stderr)
        return 2
    try:
        return asyncio.run(run_agent(config))
    except BusOpenError as exc:
        print(f"swarm-ca agent: bus: {exc}", file=sys.stderr)
        return 3
    except LinkError as exc:
        print(f"swarm-ca agent: autopilot: {exc}", file=sys.stderr)
        return 3
    except TimeoutError:
        print(f"swarm-ca agent: no autopilot heard on {config.mavlink}", file=sys.stderr)
        return 3
