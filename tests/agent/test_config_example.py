"""deploy/agent.example.toml: it loads, names every field and holds the documented values."""

from __future__ import annotations

import json
import tomllib
from dataclasses import fields
from pathlib import Path

from swarm_ca.agent.config import AgentConfig, load_config
from swarm_ca.core import AvoidanceParams
from swarm_ca.core.params import CommandLimits
from swarm_ca.io.bus_config import BusConfig, to_zenoh_config
from swarm_ca.io.world import Origin, TrackPolicy

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "deploy" / "agent.example.toml"
ZENOH_FILE_LINE = '# config = "deploy/zenoh/client.json5"'
DT_LINE = "# dt_s = 0.1 "
PRUNE_LINE = "# prune_radius_m = 600.0 "


def test_the_example_loads_with_the_demo_values() -> None:
    cfg = load_config(EXAMPLE)
    assert cfg.vehicle_id == 1
    assert cfg.fleet == "demo"
    assert cfg.mavlink == "udpin:127.0.0.1:14551"
    assert cfg.system_id == 1
    assert cfg.origin == Origin(39.78, -84.08, 300.0)  # sim.demo.ORIGIN
    assert cfg.log == Path("runs/agent-1.tlog")
    assert cfg.bus == BusConfig(
        mode="client",
        connect=("tcp/127.0.0.1:7447",),
        listen=(),
        multicast_scouting=False,
        lease_ms=1000,
        overrides=(("transport/link/tx/keep_alive", "4"),),
    )


def test_the_example_shows_the_defaults() -> None:
    cfg = load_config(EXAMPLE)
    defaults = AgentConfig(vehicle_id=1, fleet="demo", mavlink="udpin:127.0.0.1:14551")
    for name in (
        "rate_hz",
        "max_age_s",
        "max_future_s",
        "clear_hysteresis_s",
        "follow_gcs",
        "takeover_hysteresis_s",
        "avoidance",
        "tracks",
    ):
        assert getattr(cfg, name) == getattr(defaults, name), name
    assert cfg.avoidance.dt_s == 1.0 / cfg.rate_hz


def test_the_example_names_every_field() -> None:
    data = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    in_tables = {"follow_gcs": "gcs", "takeover_hysteresis_s": "gcs", "bus": "zenoh"}
    top = {in_tables.get(f.name, f.name) for f in fields(AgentConfig)}
    assert set(data) == top
    assert set(data["gcs"]) == {"follow", "takeover_hysteresis_s"}
    # dt_s and prune_radius_m are shown commented out: they follow rate_hz and dmax_m unless
    # given (dt_s, given, must equal 1 / rate_hz).
    followers = {"dt_s", "prune_radius_m"}
    assert set(data["avoidance"]) == {f.name for f in fields(AvoidanceParams)} - followers
    assert DT_LINE in EXAMPLE.read_text(encoding="utf-8")
    assert PRUNE_LINE in EXAMPLE.read_text(encoding="utf-8")
    assert set(data["avoidance"]["limits"]) == {f.name for f in fields(CommandLimits)}
    assert set(data["tracks"]) == {f.name for f in fields(TrackPolicy)}
    # The Zenoh file (config_file, spelt `config`) is shown commented out: it changes what the
    # other fields mean (BusConfig rule 2) and its path depends on the working directory.
    assert set(data["zenoh"]) == set(BusConfig.__struct_fields__) - {"config_file"}
    assert ZENOH_FILE_LINE in EXAMPLE.read_text(encoding="utf-8")


def test_the_zenoh_table_makes_a_zenoh_configuration() -> None:
    z = to_zenoh_config(load_config(EXAMPLE).bus)
    assert json.loads(z.get_json("mode")) == "client"
    assert json.loads(z.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(z.get_json("transport/link/tx/lease")) == 1000


def test_the_commented_zenoh_file_works_when_enabled(tmp_path: Path) -> None:
    client = REPO / "deploy" / "zenoh" / "client.json5"
    text = EXAMPLE.read_text(encoding="utf-8").replace(
        ZENOH_FILE_LINE, f"config = {json.dumps(str(client))}"
    )
    path = tmp_path / "agent.toml"
    path.write_text(text, encoding="utf-8")
    cfg = load_config(path)
    assert cfg.bus.config_file == str(client)
    z = to_zenoh_config(cfg.bus)
    assert json.loads(z.get_json("mode")) == "client"
    assert json.loads(z.get_json("connect/exit_on_failure")) is True  # the file's, kept


def test_options_override_the_file() -> None:
    cfg = load_config(EXAMPLE, vehicle_id=2, rate_hz=None)
    assert cfg.vehicle_id == 2
    assert cfg.rate_hz == 10.0
    assert cfg.bus == load_config(EXAMPLE).bus
