"""MAVLink bytes to messages for the track receivers, with what does not frame counted.

ADS-B (ADSB_VEHICLE) and Remote ID (OPEN_DRONE_ID_*) both arrive as MAVLink on a link or in
datagrams; this is their one parse step. Sans I/O: bytes in, pymavlink messages out.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from swarm_ca.io.tracks.scan import InputRejected, RejectionCounter, TrackReason


class MavlinkFrames:
    """A robust pymavlink parser that counts malformed bytes in a receiver's rejections."""

    def __init__(self, rejections: RejectionCounter) -> None:
        self.rejections = rejections
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True

    def parse(self, data: bytes) -> list[Any]:
        """The well-framed messages in ``data``, in order; never raises for any bytes.

        Bytes that do not frame as MAVLink (pymavlink's BAD_DATA, or its parser failing) are
        counted ``malformed`` with pymavlink's reason.
        """
        try:
            msgs = self._parser.parse_buffer(data) or []
        except Exception as err:  # pymavlink raises bare exceptions on some corrupt frames
            self.rejections.add(InputRejected(TrackReason.MALFORMED, f"MAVLink parser: {err!r}"))
            return []
        good = []
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.rejections.add(InputRejected(TrackReason.MALFORMED, f"MAVLink: {msg.reason}"))
            else:
                good.append(msg)
        return good
