"""The agent's tick log: every tick's inputs and decision, replayable bit for bit.

A log is a sequence of length-prefixed msgpack records: one :class:`LogHeader` (the agent's
configuration and session nonce), then one :class:`LogTick` per decision tick. ``swarm-ca
replay LOG`` feeds the recorded inputs to a fresh :class:`~swarm_ca.agent.tick.AgentCore` and
compares every decision with the recorded one, byte for byte.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import fields
from pathlib import Path
from typing import Any, BinaryIO

import msgspec

from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.tick import TickDecision, TickInput

LOG_VERSION = 1
_LEN = struct.Struct("<I")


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
    p = cfg.avoidance
    avoidance = {f.name: getattr(p, f.name) for f in fields(p) if f.name != "limits"}
    avoidance["limits"] = (
        False if p.limits is None else {f.name: getattr(p.limits, f.name) for f in fields(p.limits)}
    )
    if avoidance["prune_radius_m"] is None:
        avoidance["prune_radius_m"] = False
    out: dict[str, Any] = {
        "vehicle_id": cfg.vehicle_id,
        "fleet": cfg.fleet,
        "mavlink": cfg.mavlink,
        "rate_hz": cfg.rate_hz,
        "max_age_s": cfg.max_age_s,
        "max_future_s": cfg.max_future_s,
        "clear_hysteresis_s": cfg.clear_hysteresis_s,
        "gcs": {"follow": cfg.follow_gcs, "takeover_hysteresis_s": cfg.takeover_hysteresis_s},
        "avoidance": avoidance,
        "tracks": {f.name: getattr(cfg.tracks, f.name) for f in fields(cfg.tracks)},
    }
    if cfg.system_id is not None:
        out["system_id"] = cfg.system_id
    if cfg.origin is not None:
        out["origin"] = [cfg.origin.lat_deg, cfg.origin.lon_deg, cfg.origin.alt_msl_m]
    return out


class TickLogWriter:
    """Appends records to a log file (flushed every second record batch by the OS)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._fh: BinaryIO = path.open("wb")

    def _write(self, record: Record) -> None:
        data = _ENCODER.encode(record)
        self._fh.write(_LEN.pack(len(data)))
        self._fh.write(data)

    def header(self, cfg: AgentConfig, session: int) -> None:
        """Write the header record."""
        self._write(LogHeader(LOG_VERSION, config_to_mapping(cfg), session))
        self._fh.flush()

    def tick(self, inp: TickInput, decision: TickDecision) -> None:
        """Write one tick."""
        self._write(LogTick(inp, decision))

    def close(self) -> None:
        """Flush and close."""
        self._fh.close()


def read_log(path: Path) -> Iterator[Record]:
    """The records of a log, in order; a truncated last record (a killed agent) is dropped."""
    with path.open("rb") as fh:
        while True:
            head = fh.read(_LEN.size)
            if len(head) < _LEN.size:
                return
            (n,) = _LEN.unpack(head)
            data = fh.read(n)
            if len(data) < n:
                return
            yield _DECODER.decode(data)
