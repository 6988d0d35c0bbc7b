"""``swarm-ca router``: a Zenoh router in a Python session (no ``zenohd`` needed), until a signal.

A Python session in router mode is a full Zenoh router (DESIGN.md §3): it routes between its
clients and peers, enforces ``access_control`` and terminates TLS. The configuration comes
from a JSON5 file and/or options; the mode is always ``router``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType
from typing import Final

import zenoh

from swarm_ca.io.bus_config import BusConfig, to_zenoh_config

_POLL_S: Final = 0.2
_ADMIN_TIMEOUT_S: Final = 1.0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm-ca router",
        description="Run a Zenoh router for the swarm bus until SIGINT or SIGTERM.",
    )
    parser.add_argument("--config", metavar="FILE", help="Zenoh JSON5 configuration file")
    parser.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable; replaces the file's)",
    )
    parser.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="another router to connect to (repeatable; replaces the file's)",
    )
    parser.add_argument(
        "--lease-ms", type=int, help="link lease in ms (default 1000 without a file)"
    )
    parser.add_argument(
        "--multicast-scouting",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="UDP multicast discovery (default off without a file)",
    )
    return parser


def _listen_endpoints(config: zenoh.Config) -> list[str]:
    """The configured listen endpoints (a list, or Zenoh's per-mode form)."""
    endpoints = json.loads(config.get_json("listen/endpoints"))
    if isinstance(endpoints, dict):
        endpoints = endpoints.get("router", [])
    return [str(e) for e in endpoints]


def _bound_locators(session: zenoh.Session, config: zenoh.Config) -> list[str] | None:
    """The locators actually bound (port 0 resolved), if the config enables the admin space."""
    if json.loads(config.get_json("adminspace/enabled")) is not True:
        return None
    for reply in session.get(f"@/{session.zid()}/router", timeout=_ADMIN_TIMEOUT_S):
        if reply.ok is not None:
            locators = json.loads(reply.ok.payload.to_string()).get("locators")
            if isinstance(locators, list):
                return [str(loc) for loc in locators]
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the router; returns 0 after SIGINT/SIGTERM, 1 if the session cannot open, 2 on usage."""
    args = _parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    config = BusConfig(
        config_file=args.config,
        mode="router",
        listen=None if args.listen is None else tuple(args.listen),
        connect=None if args.connect is None else tuple(args.connect),
        multicast_scouting=args.multicast_scouting,
        lease_ms=args.lease_ms,
    )
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    # Installed before the session opens, so a signal during start-up is a clean stop too.
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            z_config = to_zenoh_config(config)
            session = zenoh.open(z_config)
        except zenoh.ZError as err:
            print(f"swarm-ca router: cannot start: {err}", file=sys.stderr, flush=True)
            return 1
        try:
            where = _bound_locators(session, z_config) or _listen_endpoints(z_config)
            print(f"swarm-ca router {session.zid()} listening on {', '.join(where)}", flush=True)
            # A timed wait keeps the main thread returning to the interpreter, where the
            # signal handler runs.
            while not stop.wait(_POLL_S):
                pass
        finally:
            session.close()
        print("swarm-ca router stopped", flush=True)
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    raise SystemExit(main())
