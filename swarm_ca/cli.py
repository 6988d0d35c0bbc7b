"""The ``swarm-ca`` command line: one sub-command per job."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence


def _scenarios(argv: Sequence[str]) -> int:
    from sim.cli import main as scenarios_main

    return scenarios_main(argv)


def _agent(argv: Sequence[str]) -> int:
    from swarm_ca.agent.cli import main as agent_main

    return agent_main(argv)


def _replay(argv: Sequence[str]) -> int:
    """An agent's tick log, or a ground station's (told apart by the header record)."""
    from pathlib import Path

    from swarm_ca.gcs.ticklog import is_gcs_log

    if len(argv) == 1 and not argv[0].startswith("-") and Path(argv[0]).is_file():
        path = Path(argv[0])
        if is_gcs_log(path):
            import msgspec

            from swarm_ca.gcs.replay import print_result, replay_gcs

            try:
                res = replay_gcs(path)
            except (OSError, ValueError, msgspec.MsgspecError) as exc:
                print(f"swarm-ca replay: {exc}", file=sys.stderr)
                return 2
            return print_result(path, res)
    from swarm_ca.agent.replay import main as replay_main

    return replay_main(argv)


def _demo(argv: Sequence[str]) -> int:
    from sim.demo import main as demo_main

    return demo_main(argv)


def _gcs(argv: Sequence[str]) -> int:
    from swarm_ca.gcs.cli import main as gcs_main

    return gcs_main(argv)


def _router(argv: Sequence[str]) -> int:
    from swarm_ca.io.router import main as router_main

    return router_main(argv)


COMMANDS: dict[str, tuple[str, Callable[[Sequence[str]], int]]] = {
    "demo": ("a multi-process trial: router, simulated copters, one agent each", _demo),
    "scenarios": ("fly the thesis's ideal encounters (or a file) and report", _scenarios),
    "agent": ("run one aircraft's avoidance agent (MAVLink + Zenoh)", _agent),
    "gcs": ("run the ground station: commands for every aircraft (centralised)", _gcs),
    "replay": ("re-run an agent's or a ground station's decisions from its tick log", _replay),
    "router": ("run a Zenoh router for the swarm bus", _router),
    "bridge": (
        "publish ADS-B or Remote ID traffic as sensor tracks",
        lambda argv: __import__("swarm_ca.io.tracks.bridge", fromlist=["main"]).main(argv),
    ),
    "view": (
        "watch a fleet's bus in the rerun viewer (web viewer on 127.0.0.1 and/or a .rrd file)",
        lambda argv: __import__("swarm_ca.gcs.view_cli", fromlist=["main"]).main(argv),
    ),
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``swarm-ca <command> ...``; returns the process exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="swarm-ca",
        description="Collision avoidance for small-UAS swarms (Smith 2009 aggregate cones + PN).",
    )
    sub = parser.add_subparsers(dest="command", metavar="<command>")
    for name, (help_text, _) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not args or args[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        parser.error(f"unknown command {name!r}")
    return COMMANDS[name][1](rest)
