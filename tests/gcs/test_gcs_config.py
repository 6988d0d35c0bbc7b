"""The ground station's configuration: the example file, the options, and bad input."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_ca.gcs.cli import _parser, build_config
from swarm_ca.gcs.config import ConfigError, config_from_mapping, load_config

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "gcs.example.toml"


def test_the_example_file_loads() -> None:
    cfg = config_from_mapping(load_config(EXAMPLE), source=str(EXAMPLE))
    assert cfg.fleet == "demo"
    assert cfg.hub is not None
    assert dict(cfg.hub.vehicles) == {7: 7}
    assert cfg.hub.adsb_sensor_id == 910
    assert cfg.view.web_port == 9090
    assert cfg.bus.mode == "client"
    assert cfg.avoidance.dt_s == pytest.approx(0.1)


def test_options_override_the_file_table_by_table() -> None:
    a = _parser().parse_args(
        ["--config", str(EXAMPLE), "--rate-hz", "20", "--connect", "tcp/127.0.0.1:9999"]
    )
    cfg = build_config(a)
    assert cfg.rate_hz == 20.0
    assert cfg.avoidance.dt_s == pytest.approx(0.05)  # follows the rate
    assert cfg.bus.connect == ("tcp/127.0.0.1:9999",)
    assert cfg.bus.mode == "client"  # kept from the file's table
    assert cfg.hub is not None


@pytest.mark.parametrize(
    ("data", "text"),
    [
        ({}, "fleet is missing"),
        ({"fleet": "a b"}, "fleet"),
        ({"fleet": "f", "bogus": 1}, "unknown field"),
        ({"fleet": "f", "mavlink": {"url": "udpin:0.0.0.0:1", "vehicles": {"300": 1}}}, "1..255"),
        ({"fleet": "f", "mavlink": {"url": "udpin:0.0.0.0:1", "speed": 1}}, "unknown field"),
        ({"fleet": "f", "view": {"web_port": 70000}}, "TCP port"),
        ({"fleet": "f", "avoidance": {"dt_s": 0.5}}, "decision period"),
        ({"fleet": "f", "origin": [95.0, 0.0]}, "origin"),
    ],
)
def test_bad_configuration_stops_with_what_to_fix(data: dict[str, object], text: str) -> None:
    with pytest.raises(ConfigError, match=text):
        config_from_mapping(data)
