"""``swarm-ca gcs``: the centralised ground station (commands for every aircraft of a fleet)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarm_ca.gcs.config import ConfigError, GcsConfig, config_from_mapping
from swarm_ca.gcs.shell import run_gcs
from swarm_ca.io.autopilot import LinkError
from swarm_ca.io.bus import BusOpenError
from swarm_ca.io.shell_config import add_bus_options, bus_table, origin_option, read_toml


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swarm-ca gcs",
        description="Run the ground station: read every aircraft's state and every sensor track "
        "from the bus, decide avoidance for all of them in one step, publish one command per "
        "aircraft; optionally command aircraft without a companion computer over one MAVLink "
        "link and show everything in the rerun viewer.",
    )
    p.add_argument("--config", type=Path, help="configuration (TOML); options override it")
    p.add_argument("--fleet", help="fleet name (the bus key segment)")
    p.add_argument("--gcs-id", type=int, help="the ground station's id (default 1)")
    add_bus_options(p)
    p.add_argument("--rate-hz", type=float, help="decision rate (default 10)")
    p.add_argument("--origin", help="local frame origin LAT,LON[,ALT_M]")
    p.add_argument(
        "--command-ids", help="comma-separated vehicle ids to command (default: every aircraft)"
    )
    p.add_argument(
        "--mavlink",
        help="ground-station MAVLink link serving aircraft without an agent, "
        "e.g. udpin:0.0.0.0:14550 or /dev/ttyUSB0,57600",
    )
    p.add_argument(
        "--mavlink-vehicles",
        help="SYSID=VEHICLE_ID pairs served on --mavlink, e.g. 7=7,8=8 (default: every system)",
    )
    p.add_argument(
        "--adsb-sensor-id",
        type=int,
        help="publish the ADS-B traffic the --mavlink autopilots hear as this sensor's tracks",
    )
    p.add_argument("--view-port", type=int, help="serve the rerun web viewer on 127.0.0.1:PORT")
    p.add_argument("--save-view", type=Path, help="save the operator's view to a .rrd file")
    p.add_argument("--log", type=Path, help="write a tick log for `swarm-ca replay`")
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return p


def _pairs(text: str) -> dict[str, int]:
    out: dict[str, int] = {}
    for item in text.split(","):
        if not item.strip():
            continue
        sysid, sep, vid = item.partition("=")
        if not sep:
            raise ConfigError(f"--mavlink-vehicles: expected SYSID=VEHICLE_ID, got {item!r}")
        try:
            out[sysid.strip()] = int(vid)
        except ValueError as exc:
            raise ConfigError(f"--mavlink-vehicles: {vid!r} is not an integer") from exc
    return out


def build_config(a: argparse.Namespace) -> GcsConfig:
    """The configuration from the file (if any) and the options."""
    data: dict[str, Any] = {} if a.config is None else read_toml(a.config)
    source = "options" if a.config is None else f"{a.config} with options"
    for name in ("fleet", "gcs_id", "rate_hz"):
        if getattr(a, name) is not None:
            data[name] = getattr(a, name)
    if a.origin is not None:
        data["origin"] = origin_option(a.origin)
    if a.log is not None:
        data["log"] = str(a.log)
    if a.command_ids is not None:
        try:
            data["command_ids"] = [int(v) for v in a.command_ids.split(",") if v.strip()]
        except ValueError as exc:
            raise ConfigError(f"--command-ids: expected ids, got {a.command_ids!r}") from exc
    data["zenoh"] = bus_table(a, data.get("zenoh"))
    if a.mavlink is not None or a.mavlink_vehicles is not None or a.adsb_sensor_id is not None:
        mav = dict(data.get("mavlink", {}))
        if a.adsb_sensor_id is not None:
            mav["adsb_sensor_id"] = a.adsb_sensor_id
        if a.mavlink is not None:
            mav["url"] = a.mavlink
        if a.mavlink_vehicles is not None:
            mav["vehicles"] = _pairs(a.mavlink_vehicles)
        data["mavlink"] = mav
    if a.view_port is not None or a.save_view is not None:
        view = dict(data.get("view", {}))
        if a.view_port is not None:
            view["web_port"] = a.view_port
        if a.save_view is not None:
            view["save"] = str(a.save_view)
        data["view"] = view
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
        print(f"swarm-ca gcs: {exc}", file=sys.stderr)
        return 2
    try:
        return asyncio.run(run_gcs(config))
    except BusOpenError as exc:
        print(f"swarm-ca gcs: bus: {exc}", file=sys.stderr)
        return 3
    except LinkError as exc:
        print(f"swarm-ca gcs: MAVLink: {exc}", file=sys.stderr)
        return 3
