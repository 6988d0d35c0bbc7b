from __future__ import annotations

from collections.abc import Iterator

import pytest
import zenoh
from io_factories import free_port

from swarm_ca.io.bus_config import BusConfig, to_zenoh_config

# Peers and routers wait scouting/delay (500 ms) at open for discovery; with explicit
# endpoints and multicast off there is nothing to wait for.
FAST_OPEN = (("scouting/delay", "0"),)


@pytest.fixture
def router_endpoint() -> Iterator[str]:
    """A Zenoh router session on tcp/127.0.0.1:<free port>, closed after the test."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = BusConfig(mode="router", listen=(endpoint,), overrides=FAST_OPEN)
    session = zenoh.open(to_zenoh_config(config))
    try:
        yield endpoint
    finally:
        session.close()
