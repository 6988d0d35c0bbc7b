"""Latest-only streaming: no setpoint older than one period, none after the conflict ended."""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np
import pytest
from autopilot_helpers import PERSONALITY, vehicle
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.vehicle.loopback import CoreTransport
from swarm_ca.io.autopilot import AvoidanceState, StreamSchedule, VelocityNed
from swarm_ca.io.autopilot.pymavlink_link import MavlinkHub


def test_new_setpoint_is_due_at_once_then_repeated_at_the_period() -> None:
    s: StreamSchedule[str] = StreamSchedule(period_s=0.1, hold_s=1.0)
    s.start()
    seq = s.offer("a", 0.0)
    due = s.due(0.0)
    assert due is not None
    assert due.first
    assert due.setpoint == "a"
    s.sent(seq, 0.002)
    assert s.due(0.05) is None
    rep = s.due(0.102)
    assert rep is not None
    assert not rep.first
    assert s.latency.samples() == [pytest.approx(0.002)]


def test_hold_expires_a_stale_setpoint_and_stop_stops_at_once() -> None:
    s: StreamSchedule[str] = StreamSchedule(period_s=0.1, hold_s=0.5)
    s.start()
    s.sent(s.offer("a", 0.0), 0.0)
    assert s.due(0.45) is not None
    assert s.due(0.6) is None
    assert s.latency.expired == 1
    seq = s.offer("b", 1.0)
    s.stop()
    assert s.due(1.0) is None
    assert not s.is_current(seq)
    s.offer("c", 2.0)
    s.start()
    assert s.due(2.7) is None  # never written, and now too old


def test_superseded_setpoint_is_never_written() -> None:
    s: StreamSchedule[str] = StreamSchedule(period_s=0.1)
    s.start()
    first = s.offer("a", 0.0)
    s.offer("b", 0.05)
    assert not s.is_current(first)
    assert s.latency.superseded == 1
    due = s.due(0.05)
    assert due is not None
    assert due.setpoint == "b"


@given(
    write_s=st.lists(st.floats(0.0, 0.6), min_size=5, max_size=40),
    jitter=st.lists(st.floats(0.0, 0.03), min_size=40, max_size=40),
)
@settings(max_examples=100, deadline=None)
def test_virtual_slow_transport_never_sends_stale(
    write_s: list[float], jitter: list[float]
) -> None:
    """Decisions every 100 ms; each write takes an arbitrary time; the stream ends at 3 s."""
    period = 0.1
    s: StreamSchedule[float] = StreamSchedule(period_s=period, hold_s=1.0)
    s.start()
    offers = [k * period + jitter[k] for k in range(30)]
    end_s = 3.0
    t, k, w = 0.0, 0, 0
    written: list[tuple[float, float]] = []
    while t < 4.0:
        while k < len(offers) and offers[k] <= t:
            s.offer(offers[k], offers[k])
            k += 1
        if t >= end_s:
            s.stop()
        due = s.due(t)
        if due is not None and s.is_current(due.seq):
            written.append((t, due.setpoint))
            t += write_s[w % len(write_s)]  # the transport is busy meanwhile
            w += 1
            s.sent(due.seq, t)
        else:
            t += 0.001
    for at, offered in written:
        newest = max(o for o in offers if o <= at)
        assert offered == newest  # always the latest
        assert at < end_s  # nothing after the conflict ended
        assert at - offered <= period + 0.03 + 1e-9 or at - newest < 1.0


@pytest.mark.parametrize(("delay_s", "loss"), [(0.25, 0.0), (0.15, 0.3)])
def test_hub_over_a_slow_lossy_transport_sends_only_fresh_setpoints(
    delay_s: float, loss: float
) -> None:
    asyncio.run(_slow_link(delay_s, loss))


async def _slow_link(delay_s: float, loss: float) -> None:
    period = 0.1
    core = vehicle(PERSONALITY["copter"], now_s=time.monotonic())
    transport = CoreTransport(
        core, write_delay_s=delay_s, write_loss=loss, rng=np.random.default_rng(1)
    )
    hub = MavlinkHub(transport)
    await hub.start()
    try:
        link = await hub.wait_vehicle(timeout_s=5.0)
        link.set_setpoint(VelocityNed((0.0, 0.0, 0.0)))
        out = await link.enter_avoidance(timeout_s=5.0)
        assert out.state is AvoidanceState.ACTIVE
        offered: list[tuple[float, float]] = []
        for k in range(1, 21):  # 2 s of decisions at 10 Hz, each identifiable by vn
            vn = k * 0.01
            offered.append((time.monotonic(), vn))
            link.set_setpoint(VelocityNed((vn, 0.0, 0.0)))
            await asyncio.sleep(period)
        t_end = time.monotonic()
        await link.end_avoidance(timeout_s=5.0)
        await asyncio.sleep(0.5)
    finally:
        await hub.close()
    sp_writes = [
        (start, m.vx)
        for start, _, m in transport.writes
        if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT" and m.vx > 0.001
    ]
    assert len(sp_writes) >= 3
    slack = 0.05  # scheduling on a loaded machine
    for start, vx in sp_writes:
        t_offered = next(t for t, vn in offered if math.isclose(vn, vx, abs_tol=1e-4))
        assert start - t_offered <= period + slack, (start - t_offered, vx)
        assert start <= t_end + slack  # none after the conflict ended (one may be in flight)
    lat = link.latency()  # every written setpoint has its latency, plus the initial one
    assert lat.count == len({vx for _, vx in sp_writes}) + 1
    # To the end of the write: at most its own write plus one command write before it, as the
    # transport timed them (a loaded machine's sleep overruns the nominal delay_s). A queue
    # would lag by a write per decision it kept: over 20 decisions, more than a second.
    write_s = max(end - start for start, end, _ in transport.writes)
    assert lat.percentile(99) <= 2 * write_s + 2 * slack, (lat.percentile(99), write_s)
