"""deploy/zenoh/*-secure.json5 opened for real: mutual TLS and the router's ACL.

Per-vehicle certificates are made with the openssl command line for each run; the ACL must let
a vehicle publish only its own state/intent and only the ground station command.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import shutil
import subprocess
import time
from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest
import zenoh
from conftest import FAST_OPEN
from io_factories import eventually, free_port

from swarm_ca.io.bus import Member, ZenohBus
from swarm_ca.io.bus_config import BusConfig, to_zenoh_config
from swarm_ca.io.inbox import Inbox
from swarm_ca.io.keys import Category, cmd_key, state_key
from swarm_ca.io.messages import Command, Encoder, VehicleState

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command"),
]

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"
FLEET = "alpha"  # the fleet router-secure.json5 is written for
NAMES = ("router", "vehicle-1", "vehicle-2", "gcs-1")


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def _issue(pki: Path, name: str, *, ca: str, san: str) -> None:
    _openssl(
        "req",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:P-256",
        "-nodes",
        "-keyout",
        f"{name}.key",
        "-out",
        f"{name}.csr",
        "-subj",
        f"/CN={name}",
        cwd=pki,
    )
    (pki / f"{name}.ext").write_text(
        "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\n"
        f"extendedKeyUsage=serverAuth,clientAuth\nsubjectAltName={san}\n"
    )
    _openssl(
        "x509",
        "-req",
        "-in",
        f"{name}.csr",
        "-CA",
        f"{ca}.pem",
        "-CAkey",
        f"{ca}.key",
        "-CAcreateserial",
        "-out",
        f"{name}.pem",
        "-days",
        "2",
        "-extfile",
        f"{name}.ext",
        cwd=pki,
    )


def _new_ca(pki: Path, name: str) -> None:
    _openssl(
        "req",
        "-x509",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:P-256",
        "-nodes",
        "-keyout",
        f"{name}.key",
        "-out",
        f"{name}.pem",
        "-days",
        "2",
        "-subj",
        f"/CN={name}",
        "-addext",
        "basicConstraints=critical,CA:TRUE",
        "-addext",
        "keyUsage=critical,keyCertSign,cRLSign",
        cwd=pki,
    )


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The fleet CA, the router's and each client's certificate, and an impostor."""
    pki = tmp_path_factory.mktemp("pki")
    _new_ca(pki, "ca")
    _issue(pki, "router", ca="ca", san="DNS:localhost,IP:127.0.0.1")
    for name in NAMES[1:]:
        _issue(pki, name, ca="ca", san=f"DNS:{name}")
    _new_ca(pki, "rogue-ca")
    _issue(pki, "gcs-1-forged", ca="rogue-ca", san="DNS:gcs-1")
    return pki


def _tls(**paths: Path | None) -> tuple[tuple[str, str], ...]:
    return tuple(
        (f"transport/link/tls/{key}", json.dumps(None if p is None else str(p)))
        for key, p in paths.items()
    )


@pytest.fixture
def secure_router(pki: Path) -> Iterator[int]:
    port = free_port()
    config = BusConfig(
        config_file=str(DEPLOY / "router-secure.json5"),
        listen=(f"tls/127.0.0.1:{port}",),
        overrides=FAST_OPEN
        + _tls(
            root_ca_certificate=pki / "ca.pem",
            listen_certificate=pki / "router.pem",
            listen_private_key=pki / "router.key",
        ),
    )
    session = zenoh.open(to_zenoh_config(config))
    try:
        yield port
    finally:
        session.close()


def client_config(pki: Path, port: int, name: str, *, cert: str | None = None) -> BusConfig:
    cert_name = name if cert is None else cert
    return BusConfig(
        config_file=str(DEPLOY / "client-secure.json5"),
        connect=(f"tls/localhost:{port}",),
        overrides=_tls(
            root_ca_certificate=pki / "ca.pem",
            connect_certificate=pki / f"{cert_name}.pem",
            connect_private_key=pki / f"{cert_name}.key",
        ),
    )


@contextlib.asynccontextmanager
async def secure_bus(pki: Path, port: int, name: str) -> AsyncIterator[ZenohBus]:
    bus = await ZenohBus.open(fleet=FLEET, config=client_config(pki, port, name))
    try:
        yield bus
    finally:
        await bus.close()


def _state(vehicle_id: int, encoder: Encoder) -> bytes:
    return encoder.encode(
        VehicleState(
            stamp_ns=time.time_ns(),
            vehicle_id=vehicle_id,
            lat_deg=39.78,
            lon_deg=-84.05,
            alt_msl_m=300.0,
            vel_ned_mps=(20.0, 0.0, 0.0),
        )
    )


def _command(vehicle_id: int, encoder: Encoder) -> bytes:
    now_ns = time.time_ns()
    return encoder.encode(
        Command(
            stamp_ns=now_ns,
            vehicle_id=vehicle_id,
            valid_until_ns=now_ns + 10**9,
            in_conflict=False,
            course_rate_radps=0.0,
            fpa_rate_radps=0.0,
            accel_mps2=0.0,
            heading_rate_cmd_radps=0.0,
            pitch_cmd_rad=0.0,
            speed_cmd_mps=20.0,
            vel_setpoint_ned_mps=(20.0, 0.0, 0.0),
            sense=0,
            bound_h=0,
            bound_v=0,
            violation=0,
            evasion_h=0,
            evasion_v=0,
        )
    )


@pytest.mark.asyncio
async def test_acl_lets_each_vehicle_publish_only_its_own_and_only_the_gcs_command(
    pki: Path, secure_router: int
) -> None:
    port = secure_router
    async with (
        secure_bus(pki, port, "vehicle-1") as v1,
        secure_bus(pki, port, "vehicle-2") as v2,
        secure_bus(pki, port, "gcs-1") as gcs,
    ):
        gcs_inbox, v1_inbox, v2_inbox = (Inbox(fleet=FLEET) for _ in range(3))
        gcs.subscribe(gcs_inbox, category=Category.STATE)
        v1.subscribe(v1_inbox, category=Category.CMD, entity_id=1)
        v2.subscribe(v2_inbox, category=Category.CMD, entity_id=2)
        v2.subscribe(v2_inbox, category=Category.STATE)
        v1.declare_presence(role="gcs", entity_id=9)  # forged: denied at the router
        v1.declare_presence(role="agent", entity_id=1)
        gcs.declare_presence(role="gcs", entity_id=900)
        v1_enc, gcs_enc = Encoder(sender_id=1), Encoder(sender_id=900)

        async def exchange() -> None:
            # The forgeries go first on v1's one link, so they would arrive before the
            # legitimate message that ends the loop.
            while not (
                1 in gcs_inbox.poll(now_ns=time.time_ns()).states
                and 1 in v1_inbox.poll(now_ns=time.time_ns()).commands
                and 2 in v2_inbox.poll(now_ns=time.time_ns()).commands
                and 1 in v2_inbox.poll(now_ns=time.time_ns()).states
            ):
                v1.session.put(state_key(FLEET, 2), _state(2, Encoder(sender_id=2)))
                v1.session.put(cmd_key(FLEET, 2), _command(2, v1_enc))
                v1.publish(_state(1, v1_enc), category=Category.STATE, entity_id=1)
                gcs.publish(_command(1, gcs_enc), category=Category.CMD, entity_id=1)
                gcs.publish(_command(2, gcs_enc), category=Category.CMD, entity_id=2)
                await asyncio.sleep(0.05)

        await asyncio.wait_for(exchange(), timeout=20.0)
        await eventually(lambda: Member("agent", 1) in gcs.presence())
        await eventually(lambda: Member("gcs", 900) in v2.presence())
        await asyncio.sleep(0.3)

        assert state_key(FLEET, 2) not in gcs_inbox.stats().keys  # v1 posing as vehicle 2
        assert v2_inbox.poll(now_ns=time.time_ns()).commands[2].message.sender_id == 900
        assert all(
            r.message.sender_id == 900
            for r in v2_inbox.poll(now_ns=time.time_ns()).commands.values()
        )
        assert Member("gcs", 9) not in gcs.presence()
        assert Member("gcs", 9) not in v2.presence()
        for inbox in (gcs_inbox, v1_inbox, v2_inbox):
            assert inbox.stats().rejected_total == 0  # the router filtered, not the inbox


@pytest.mark.parametrize("cert", [None, "gcs-1-forged"], ids=["no-certificate", "rogue-ca"])
def test_a_client_without_a_fleet_certificate_is_refused(
    pki: Path, secure_router: int, cert: str | None
) -> None:
    config = client_config(pki, secure_router, "gcs-1", cert=cert)
    if cert is None:
        config = BusConfig(
            config_file=config.config_file,
            connect=config.connect,
            overrides=_tls(
                root_ca_certificate=pki / "ca.pem",
                connect_certificate=None,
                connect_private_key=None,
            ),
        )
    with pytest.raises(zenoh.ZError):
        zenoh.open(to_zenoh_config(config))
