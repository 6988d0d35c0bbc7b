"""``swarm-ca agent``'s options on top of a configuration file."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_ca.agent.cli import _parser, build_config

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "agent.example.toml"


def test_options_override_only_the_fields_they_name() -> None:
    file_only = build_config(_parser().parse_args(["--config", str(EXAMPLE)]))
    a = _parser().parse_args(
        [
            "--config",
            str(EXAMPLE),
            "--vehicle-id",
            "2",
            "--connect",
            "tcp/127.0.0.1:9999",
            "--rate-hz",
            "20",
            "--no-follow-gcs",
        ]
    )
    cfg = build_config(a)
    assert (cfg.vehicle_id, cfg.rate_hz, cfg.follow_gcs) == (2, 20.0, False)
    assert cfg.avoidance.dt_s == pytest.approx(0.05)  # follows the rate
    assert cfg.bus.connect == ("tcp/127.0.0.1:9999",)
    # Everything else is the file's: its log, the rest of its [zenoh] and [gcs] tables.
    assert cfg.log == file_only.log == Path("runs/agent-1.tlog")
    assert cfg.bus.mode == file_only.bus.mode == "client"
    assert cfg.bus.lease_ms == file_only.bus.lease_ms
    assert cfg.bus.overrides == file_only.bus.overrides != ()
    assert cfg.takeover_hysteresis_s == file_only.takeover_hysteresis_s
    assert cfg.mavlink == file_only.mavlink


def test_without_a_file_the_options_are_the_whole_configuration() -> None:
    a = _parser().parse_args(
        ["--vehicle-id", "3", "--fleet", "f", "--mavlink", "udpin:127.0.0.1:14553"]
    )
    cfg = build_config(a)
    assert (cfg.vehicle_id, cfg.fleet, cfg.log) == (3, "f", None)
    assert cfg.bus.mode == "client"
