"""The track receivers' one MAVLink parse step: good frames out, bad bytes counted, no raise."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tracks_helpers import adsb_bytes

from swarm_ca.io.tracks.mavlink_frames import MavlinkFrames
from swarm_ca.io.tracks.scan import RejectionCounter, TrackReason


def test_frames_pass_and_noise_is_counted_once_per_run() -> None:
    frames = MavlinkFrames(RejectionCounter())
    noise = bytes(b for b in range(256) if b not in (0xFD, 0xFE))
    msgs = frames.parse(adsb_bytes(icao=1) + noise + adsb_bytes(icao=2))
    assert [m.get_type() for m in msgs] == ["ADSB_VEHICLE", "ADSB_VEHICLE"]
    assert [m.ICAO_address for m in msgs] == [1, 2]
    assert frames.rejections.totals() == {TrackReason.MALFORMED: 1}


def test_a_frame_split_across_calls_is_parsed_when_complete() -> None:
    frames = MavlinkFrames(RejectionCounter())
    data = adsb_bytes(icao=7)
    assert frames.parse(data[:10]) == []
    (msg,) = frames.parse(data[10:])
    assert msg.ICAO_address == 7
    assert frames.rejections.totals() == {}


def test_a_failing_parser_is_counted_not_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    frames = MavlinkFrames(RejectionCounter())

    def boom(data: bytes) -> Any:
        raise Exception("corrupt frame")  # pymavlink raises bare exceptions

    monkeypatch.setattr(frames._parser, "parse_buffer", boom)
    assert frames.parse(b"\xfd") == []
    assert frames.rejections.totals() == {TrackReason.MALFORMED: 1}


@given(st.binary(max_size=600))
@settings(max_examples=200, deadline=None)
def test_no_bytes_make_it_raise(data: bytes) -> None:
    frames = MavlinkFrames(RejectionCounter())
    for msg in frames.parse(data):
        assert msg.get_type() != "BAD_DATA"
