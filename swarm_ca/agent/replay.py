"""``swarm-ca replay LOG``: re-run an agent's decisions from its tick log and compare them."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import msgspec

from swarm_ca.agent.config import ConfigError, config_from_mapping
from swarm_ca.agent.tick import AgentCore
from swarm_ca.agent.ticklog import LOG_VERSION, LogHeader, LogTick, read_log


class ReplayResult(msgspec.Struct, frozen=True):
    """How a replay went."""

    ticks: int
    mismatches: int
    first_mismatch: int | None
    conflict_ticks: int
    rejected: dict[str, int]
    """Bus samples the replayed agent rejected, by reason (the live agent's counts)."""


def replay(path: Path) -> ReplayResult:
    """Replay a tick log; every decision is compared byte for byte with the recorded one."""
    records = read_log(path)
    header = next(records, None)
    if not isinstance(header, LogHeader):
        raise ValueError(f"{path}: not a swarm_ca tick log (no header record)")
    if header.version != LOG_VERSION:
        raise ValueError(f"{path}: log version {header.version}, this replay reads {LOG_VERSION}")
    core = AgentCore(
        config_from_mapping(header.config, source=f"{path} header"), session=header.session
    )
    ticks = mismatches = conflicts = 0
    first: int | None = None
    encode = msgspec.msgpack.encode
    for record in records:
        if not isinstance(record, LogTick):
            raise ValueError(f"{path}: a second header at tick {ticks}")
        out = core.tick(record.input)
        if encode(out.decision) != encode(record.decision):
            mismatches += 1
            if first is None:
                first = ticks
        conflicts += record.decision.in_conflict
        ticks += 1
    stats = core.inbox.stats()
    rejected = {reason.value: n for reason, n in stats.rejected.items()}
    return ReplayResult(ticks, mismatches, first, conflicts, rejected)


def main(argv: Sequence[str]) -> int:
    """Run the command; exit status 0 when every decision is reproduced."""
    ap = argparse.ArgumentParser(
        prog="swarm-ca replay",
        description="Re-run an agent's decisions from its tick log (the agent's `log` option), "
        "or a ground station's ticks from its (`swarm-ca gcs --log`), and check that every one "
        "is reproduced bit for bit.",
    )
    ap.add_argument("log", type=Path)
    a = ap.parse_args(list(argv))
    try:
        res = replay(a.log)
    except (OSError, ValueError, ConfigError, msgspec.DecodeError) as exc:
        print(f"swarm-ca replay: {exc}", file=sys.stderr)
        return 2
    print(
        f"{a.log}: {res.ticks} ticks replayed, {res.conflict_ticks} in conflict, "
        f"{res.mismatches} decisions differ"
        + ("" if res.first_mismatch is None else f" (first at tick {res.first_mismatch})")
    )
    if res.rejected:
        print(f"bus samples rejected: {res.rejected}")
    return 0 if res.mismatches == 0 and res.ticks > 0 else 1
