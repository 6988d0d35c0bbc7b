"""Length-prefixed record files: what the agent's and the ground station's tick logs are made of.

A file is a sequence of records, each a little-endian uint32 length and that many bytes (one
msgpack-encoded record). A process killed while writing leaves a truncated last record, which
reading drops: everything before it is intact.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

_LEN = struct.Struct("<I")


class RecordWriter:
    """Writes records to a new file (created with its folder; an existing one is replaced)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._fh: BinaryIO = path.open("wb")

    def write(self, record: bytes, *, flush: bool = False) -> None:
        """Append one record (``flush``: hand it to the OS now, as for a header)."""
        self._fh.write(_LEN.pack(len(record)))
        self._fh.write(record)
        if flush:
            self._fh.flush()

    def close(self) -> None:
        """Flush and close."""
        self._fh.close()


def read_records(path: Path) -> Iterator[bytes]:
    """The records of a file, in order; a truncated last record is dropped."""
    with path.open("rb") as fh:
        while True:
            head = fh.read(_LEN.size)
            if len(head) < _LEN.size:
                return
            (n,) = _LEN.unpack(head)
            data = fh.read(n)
            if len(data) < n:
                return
            yield data
