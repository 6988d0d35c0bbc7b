from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh

from swarm_ca.io.bus_config import BusConfig, to_zenoh_config

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"
FILES = sorted(DEPLOY.glob("*.json5"))


def get(config: zenoh.Config, path: str) -> Any:
    return json.loads(config.get_json(path))


def test_the_deploy_examples_exist() -> None:
    assert {f.name for f in FILES} >= {
        "peer.json5",
        "client.json5",
        "router.json5",
        "router-secure.json5",
        "client-secure.json5",
    }


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_deploy_file_parses(path: Path) -> None:
    # Config.from_file checks the schema (unknown fields and values are errors) but not
    # whether certificate files exist: the secure files are opened, with real certificates,
    # in test_zenoh_secure.py.
    config = zenoh.Config.from_file(path)
    assert get(config, "scouting/multicast/enabled") is False
    assert get(config, "transport/link/tx/lease") == 1000
    assert get(config, "mode") in ("peer", "client", "router")
    endpoints = get(config, "listen/endpoints") if get(config, "mode") != "client" else []
    for endpoint in [*endpoints, *get(config, "connect/endpoints")]:
        assert "127.0.0.1" in endpoint or "localhost" in endpoint


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_deploy_file_loads_through_bus_config(path: Path) -> None:
    # What a shell does with `config_file`: the file is the base and, with no option set,
    # nothing of ours is laid over it (module rule 2).
    loaded = to_zenoh_config(BusConfig(config_file=str(path)))
    plain = zenoh.Config.from_file(path)
    for key in (
        "mode",
        "scouting/multicast/enabled",
        "transport/link/tx/lease",
        "listen",
        "connect",
    ):
        assert get(loaded, key) == get(plain, key), key


@pytest.mark.parametrize("name", ["router-secure.json5", "client-secure.json5"])
def test_secure_files_use_mutual_tls_only(name: str) -> None:
    config = zenoh.Config.from_file(DEPLOY / name)
    assert get(config, "transport/link/protocols") == ["tls"]
    assert get(config, "transport/link/tls/enable_mtls") is True
    assert get(config, "transport/link/tls/root_ca_certificate")


def test_secure_router_acl_is_deny_by_default_and_consistent() -> None:
    acl = get(zenoh.Config.from_file(DEPLOY / "router-secure.json5"), "access_control")
    assert acl["enabled"] is True
    assert acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    subjects = {s["id"] for s in acl["subjects"]}
    for policy in acl["policies"]:
        assert set(policy["rules"]) <= set(rules)
        assert set(policy["subjects"]) <= subjects
    publishers_of_commands = {
        subject
        for policy in acl["policies"]
        for rule in policy["rules"]
        if "put" in rules[rule]["messages"]
        and rules[rule]["flows"] == ["ingress"]
        and any("/cmd/" in k for k in rules[rule]["key_exprs"])
        for subject in policy["subjects"]
    }
    assert publishers_of_commands == {"gcs"}


def test_defaults_without_a_file() -> None:
    config = to_zenoh_config(BusConfig())
    assert get(config, "mode") == "peer"
    assert get(config, "scouting/multicast/enabled") is False
    assert get(config, "transport/link/tx/lease") == 1000


def test_options_override_a_file_and_nothing_else_does(tmp_path: Path) -> None:
    path = tmp_path / "z.json5"
    path.write_text(
        "{ mode: 'client', connect: { endpoints: ['tcp/127.0.0.1:1'] },"
        " scouting: { multicast: { enabled: true } },"
        " transport: { link: { tx: { lease: 5000 } } } }"
    )
    plain = to_zenoh_config(BusConfig(config_file=str(path)))
    assert get(plain, "mode") == "client"
    assert get(plain, "scouting/multicast/enabled") is True  # the file's, not our default
    assert get(plain, "transport/link/tx/lease") == 5000
    overridden = to_zenoh_config(
        BusConfig(
            config_file=str(path),
            mode="peer",
            listen=("tcp/127.0.0.1:2",),
            connect=("tcp/127.0.0.1:3",),
            multicast_scouting=False,
            lease_ms=1500,
            overrides=(("scouting/delay", "0"),),
        )
    )
    assert get(overridden, "mode") == "peer"
    assert get(overridden, "listen/endpoints") == ["tcp/127.0.0.1:2"]
    assert get(overridden, "connect/endpoints") == ["tcp/127.0.0.1:3"]
    assert get(overridden, "scouting/multicast/enabled") is False
    assert get(overridden, "transport/link/tx/lease") == 1500
    assert get(overridden, "scouting/delay") == 0


def test_bus_config_decodes_from_an_application_config() -> None:
    text = b'{"mode": "client", "connect": ["tcp/127.0.0.1:7447"], "lease_ms": 2000}'
    config = msgspec.json.decode(text, type=BusConfig)
    assert config == BusConfig(mode="client", connect=("tcp/127.0.0.1:7447",), lease_ms=2000)


@pytest.mark.parametrize("kwargs", [{"mode": "rooter"}, {"lease_ms": 0}])
def test_bus_config_is_validated(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError, match=r"mode|lease"):
        BusConfig(**kwargs)


def test_an_invalid_file_raises_zerror(tmp_path: Path) -> None:
    path = tmp_path / "bad.json5"
    path.write_text("{ transport: { link: { tx: { leese: 5 } } } }")
    with pytest.raises(zenoh.ZError, match="leese"):
        to_zenoh_config(BusConfig(config_file=str(path)))
