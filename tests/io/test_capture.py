"""The bus callback's store: latest per key, the last one it replaced, drained once per tick."""

from __future__ import annotations

from io_factories import FLEET, T0_NS, state

from swarm_ca.io.capture import Capture, Sample
from swarm_ca.io.inbox import Inbox
from swarm_ca.io.keys import state_key
from swarm_ca.io.messages import Encoder, TimeLimits

MS = 1_000_000


def test_the_newest_per_key_is_drained_after_the_last_one_it_replaced() -> None:
    c = Capture()
    for i, (key, payload) in enumerate(
        [("a", b"a1"), ("b", b"b1"), ("a", b"a2"), ("a", b"a3"), ("c", b"c1")]
    ):
        c.put(key, payload, recv_ns=i)
    assert c.drain() == [
        Sample("a", b"a2", 2),  # a1 was replaced by a2, a2 by a3: the last replaced is kept
        Sample("b", b"b1", 1),
        Sample("a", b"a3", 3),
        Sample("c", b"c1", 4),
    ]
    assert (c.received, c.superseded) == (5, 2)
    assert c.drain() == []


def test_a_key_replaced_in_one_tick_only_is_drained_once_in_the_next() -> None:
    c = Capture()
    c.put("a", b"a1", recv_ns=0)
    c.put("a", b"a2", recv_ns=1)
    assert [s.payload for s in c.drain()] == [b"a1", b"a2"]
    c.put("a", b"a3", recv_ns=2)
    assert [s.payload for s in c.drain()] == [b"a3"]


def test_keys_beyond_the_limit_are_counted_as_overflow() -> None:
    c = Capture(max_keys=2)
    for key in ("a", "b", "c", "a"):
        c.put(key, b"x", recv_ns=0)
    assert sorted(s.key for s in c.drain() if s.payload) == ["a", "a", "b"]
    assert (c.overflow, c.superseded) == (1, 1)


def test_two_publishers_in_a_fixed_order_reach_the_inbox_and_are_reported() -> None:
    # What a shell does every tick: the bus callback fills the capture, the tick drains it into
    # the inbox. Publisher B always arrives just after A, at the same rate.
    capture = Capture()
    inbox = Inbox(fleet=FLEET, limits=TimeLimits(max_age_ns=1_000 * MS, max_future_ns=200 * MS))
    a, b = Encoder(sender_id=7, session=111), Encoder(sender_id=7, session=222)
    key = state_key(FLEET, 7)
    for i in range(5):
        now = T0_NS + i * 100 * MS
        capture.put(key, a.encode(state(7, stamp_ns=now)), recv_ns=now)
        capture.put(key, b.encode(state(7, stamp_ns=now + MS)), recv_ns=now + MS)
        for s in capture.drain():
            inbox.put(s.key, s.payload, recv_ns=s.recv_ns)
        inbox.poll(now_ns=now + 2 * MS)
    assert inbox.stats().duplicates[key].sessions == (111, 222)
