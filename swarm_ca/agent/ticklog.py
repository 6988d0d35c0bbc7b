"""The agent's tick log: every tick's inputs and decision, replayable bit for bit.

A log is a sequence of length-prefixed msgpack records: one :class:`LogHeader` (the agent's
configuration and session nonce), then one :class:`LogTick` per decision tick. ``swarm-ca
replay LOG`` feeds the recorded inputs to a fresh :class:`~swarm_ca.agent.tick.AgentCore` and
compares every decision with the recorded one, byte for byte.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec

from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.tick import TickDecision, TickInput
from swarm_ca.io.recordlog import RecordWriter, read_records
from swarm_ca.io.shell_config import avoidance_table, origin_list, tracks_table

LOG_VERSION = 1


class LogHeader(msgspec.Struct, frozen=True, tag="header"):
    """First record: what a replay needs to rebuild the agent."""

    version: int
    config: dict[str, Any]
    session: int


class LogTick(msgspec.Struct, frozen=True, tag="tick"):
    """One tick's inputs and decision."""

    input: TickInput
    decision: TickDecision


Record = LogHeader | LogTick
_ENCODER = msgspec.msgpack.Encoder()
_DECODER = msgspec.msgpack.Decoder(Record)


def config_to_mapping(cfg: AgentConfig) -> dict[str, Any]:
    """An agent configuration as the mapping :func:`config_from_mapping` reads back."""
    out: dict[str, Any] = {
        "vehicle_id": cfg.vehicle_id,
        "fleet": cfg.fleet,
        "mavlink": cfg.mavlink,
        "rate_hz": cfg.rate_hz,
        "max_age_s": cfg.max_age_s,
        "max_future_s": cfg.max_future_s,
        "clear_hysteresis_s": cfg.clear_hysteresis_s,
        "gcs": {"follow": cfg.follow_gcs, "takeover_hysteresis_s": cfg.takeover_hysteresis_s},
        "avoidance": avoidance_table(cfg.avoidance),
        "tracks": tracks_table(cfg.tracks),
    }
    if cfg.system_id is not None:
        out["system_id"] = cfg.system_id
    if cfg.origin is not None:
        out["origin"] = origin_list(cfg.origin)
    return out


class TickLogWriter:
    """Writes a tick log (``swarm_ca.io.recordlog`` records; the OS flushes the ticks)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._out = RecordWriter(path)

    def header(self, cfg: AgentConfig, session: int) -> None:
        """Write the header record."""
        self._out.write(
            _ENCODER.encode(LogHeader(LOG_VERSION, config_to_mapping(cfg), session)), flush=True
        )

    def tick(self, inp: TickInput, decision: TickDecision) -> None:
        """Write one tick."""
        self._out.write(_ENCODER.encode(LogTick(inp, decision)))

    def close(self) -> None:
        """Flush and close."""
        self._out.close()


def read_log(path: Path) -> Iterator[Record]:
    """The records of a log, in order; a truncated last record (a killed agent) is dropped."""
    for data in read_records(path):
        yield _DECODER.decode(data)
