"""The ground station's tick log: every tick's inputs and commands, replayable bit for bit.

The same framing as the agent's (``swarm_ca.io.recordlog``): one :class:`GcsLogHeader` (what
the decision core depends on, ``swarm_ca.gcs.config.core_mapping``, and the session nonce), then
one :class:`GcsLogTick` per tick. ``swarm-ca replay LOG`` feeds the recorded inputs to a fresh
:class:`~swarm_ca.gcs.tick.GcsCore` and compares every tick's commands and messages with the
recorded ones, byte for byte. At N = 1000 a tick's record is about 1.1 MB (2000 input samples
of about 270 bytes, a command and a message per aircraft) and takes about 1 ms to encode.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec

from swarm_ca.gcs.config import GcsConfig, core_mapping
from swarm_ca.gcs.tick import GcsTickInput, GcsTickOutput, VehicleCommand
from swarm_ca.io.capture import Outgoing
from swarm_ca.io.recordlog import RecordWriter, read_records

GCS_LOG_VERSION = 1


class GcsLogHeader(msgspec.Struct, frozen=True, tag="gcs-header"):
    """First record: what a replay needs to rebuild the core."""

    version: int
    config: dict[str, Any]
    session: int


class GcsLogTick(msgspec.Struct, frozen=True, tag="gcs-tick"):
    """One tick's inputs and what it decided: commands by vehicle id, messages to publish."""

    input: GcsTickInput
    commands: list[VehicleCommand]
    publish: list[Outgoing]

    @staticmethod
    def of(inp: GcsTickInput, out: GcsTickOutput) -> GcsLogTick:
        """The record of one tick (commands in vehicle-id order)."""
        return GcsLogTick(inp, [out.commands[v] for v in sorted(out.commands)], list(out.publish))


GcsRecord = GcsLogHeader | GcsLogTick
_ENCODER = msgspec.msgpack.Encoder()
_DECODER = msgspec.msgpack.Decoder(GcsRecord)


class GcsTickLogWriter:
    """Writes a ground-station tick log."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._out = RecordWriter(path)

    def header(self, cfg: GcsConfig, session: int) -> None:
        """Write the header record."""
        record = GcsLogHeader(GCS_LOG_VERSION, core_mapping(cfg), session)
        self._out.write(_ENCODER.encode(record), flush=True)

    def tick(self, inp: GcsTickInput, out: GcsTickOutput) -> None:
        """Write one tick."""
        self._out.write(_ENCODER.encode(GcsLogTick.of(inp, out)))

    def close(self) -> None:
        """Flush and close."""
        self._out.close()


def read_gcs_log(path: Path) -> Iterator[GcsRecord]:
    """The records of a log, in order; a truncated last record (a killed process) is dropped."""
    for data in read_records(path):
        yield _DECODER.decode(data)


def is_gcs_log(path: Path) -> bool:
    """Whether the file's first record is a ground-station log header."""
    first = next(read_records(path), None)
    if first is None:
        return False
    try:
        return isinstance(_DECODER.decode(first), GcsLogHeader)
    except msgspec.MsgspecError:
        return False
