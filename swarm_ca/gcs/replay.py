"""Re-run a ground station's ticks from its tick log and compare them (``swarm-ca replay``)."""

from __future__ import annotations

from pathlib import Path

import msgspec

from swarm_ca.gcs.config import config_from_mapping
from swarm_ca.gcs.tick import GcsCore
from swarm_ca.gcs.ticklog import GCS_LOG_VERSION, GcsLogHeader, GcsLogTick, read_gcs_log


class GcsReplayResult(msgspec.Struct, frozen=True):
    """How a replay went."""

    ticks: int
    mismatches: int
    first_mismatch: int | None
    conflict_ticks: int
    """Ticks in which some aircraft was in conflict."""
    rejected: dict[str, int]
    """Bus samples the replayed core rejected, by reason (the live ground station's counts)."""


def replay_gcs(path: Path) -> GcsReplayResult:
    """Replay a ground-station tick log; every tick's record is compared byte for byte."""
    records = read_gcs_log(path)
    header = next(records, None)
    if not isinstance(header, GcsLogHeader):
        raise ValueError(f"{path}: not a ground-station tick log (no header record)")
    if header.version != GCS_LOG_VERSION:
        raise ValueError(
            f"{path}: log version {header.version}, this replay reads {GCS_LOG_VERSION}"
        )
    core = GcsCore(
        config_from_mapping(header.config, source=f"{path} header"), session=header.session
    )
    ticks = mismatches = conflicts = 0
    first: int | None = None
    encode = msgspec.msgpack.encode
    for record in records:
        if not isinstance(record, GcsLogTick):
            raise ValueError(f"{path}: a second header at tick {ticks}")
        again = GcsLogTick.of(record.input, core.tick(record.input))
        if encode(again) != encode(record):
            mismatches += 1
            if first is None:
                first = ticks
        conflicts += any(c.in_conflict for c in record.commands)
        ticks += 1
    stats = core.inbox.stats()
    rejected = {reason.value: n for reason, n in stats.rejected.items()}
    return GcsReplayResult(ticks, mismatches, first, conflicts, rejected)


def print_result(path: Path, res: GcsReplayResult) -> int:
    """Report a replay as ``swarm-ca replay`` does; the exit status (0: every tick reproduced)."""
    print(
        f"{path}: {res.ticks} ground-station ticks replayed, {res.conflict_ticks} with an aircraft "
        f"in conflict, {res.mismatches} ticks differ"
        + ("" if res.first_mismatch is None else f" (first at tick {res.first_mismatch})")
    )
    if res.rejected:
        print(f"bus samples rejected: {res.rejected}")
    return 0 if res.mismatches == 0 and res.ticks > 0 else 1
