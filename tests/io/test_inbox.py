from __future__ import annotations

import logging
import math
import threading

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from io_factories import EXAMPLES, FLEET, T0_NS, command, intent, pack, raw, report, state

from swarm_ca.io.inbox import CountsReporter, Inbox, InboxStats, RejectionReporter
from swarm_ca.io.keys import Category, cmd_key, intent_key, state_key, track_key
from swarm_ca.io.messages import Encoder, Reason, TimeLimits

MS = 1_000_000
LIMITS = TimeLimits(max_age_ns=1_000 * MS, max_future_ns=200 * MS)


def new_inbox(**kwargs: int) -> Inbox:
    return Inbox(fleet=FLEET, limits=LIMITS, **kwargs)


def assert_invariant(stats: InboxStats) -> None:
    for key, k in stats.keys.items():
        assert k.received == k.used + k.rejected_total + k.superseded + k.pending, key
        assert k.pending in (0, 1)
    assert stats.received == (
        stats.used + sum(stats.rejected.values()) + stats.superseded + stats.pending
    )


def test_a_valid_sample_is_used_and_held() -> None:
    inbox = new_inbox()
    message = state(7)
    inbox.put(state_key(FLEET, 7), pack(message), recv_ns=T0_NS + MS)
    snap = inbox.poll(now_ns=T0_NS + 2 * MS)
    assert snap.states[7].message == message
    assert snap.states[7].recv_ns == T0_NS + MS
    assert snap.states[7].key == "swarm/alpha/state/7"
    assert snap.fresh == {"swarm/alpha/state/7"}
    stats = inbox.stats()
    assert (stats.received, stats.used, stats.pending) == (1, 1, 0)
    assert_invariant(stats)


def test_every_category_lands_in_its_own_table() -> None:
    inbox = new_inbox()
    inbox.put(state_key(FLEET, 7), pack(state(7)), recv_ns=T0_NS)
    inbox.put(track_key(FLEET, 100), pack(report(100)), recv_ns=T0_NS)
    inbox.put(intent_key(FLEET, 7), pack(intent(7)), recv_ns=T0_NS)
    inbox.put(cmd_key(FLEET, 7), pack(command(7)), recv_ns=T0_NS)
    snap = inbox.poll(now_ns=T0_NS)
    assert (set(snap.states), set(snap.tracks), set(snap.intents), set(snap.commands)) == (
        {7},
        {100},
        {7},
        {7},
    )


def test_a_sample_replaced_before_the_tick_is_superseded() -> None:
    inbox = new_inbox()
    key = state_key(FLEET, 7)
    for i in range(3):
        inbox.put(key, pack(state(7, stamp_ns=T0_NS + i * MS, seq=i)), recv_ns=T0_NS + i * MS)
    inbox.put(state_key(FLEET, 8), pack(state(8)), recv_ns=T0_NS)
    assert_invariant(inbox.stats())
    assert inbox.stats().pending == 2
    snap = inbox.poll(now_ns=T0_NS + 3 * MS)
    assert snap.states[7].message.seq == 2  # the newest one
    stats = inbox.stats()
    assert (stats.keys[key].used, stats.keys[key].superseded) == (1, 2)
    assert stats.keys[state_key(FLEET, 8)].superseded == 0
    assert_invariant(stats)


def test_held_message_stays_until_stale_then_expires() -> None:
    inbox = new_inbox()
    inbox.put(state_key(FLEET, 7), pack(state(7)), recv_ns=T0_NS)
    assert 7 in inbox.poll(now_ns=T0_NS).states
    later = inbox.poll(now_ns=T0_NS + 900 * MS)
    assert 7 in later.states
    assert later.fresh == frozenset()
    gone = inbox.poll(now_ns=T0_NS + 1_001 * MS)
    assert 7 not in gone.states
    stats = inbox.stats()
    assert (stats.keys[state_key(FLEET, 7)].expired, stats.used) == (1, 1)
    assert_invariant(stats)


def test_command_leaves_the_snapshot_when_it_expires() -> None:
    inbox = new_inbox()
    message = command(7)
    inbox.put(cmd_key(FLEET, 7), pack(message), recv_ns=T0_NS)
    assert 7 in inbox.poll(now_ns=message.valid_until_ns).commands
    assert 7 not in inbox.poll(now_ns=message.valid_until_ns + 1).commands


def test_an_older_message_does_not_replace_a_newer_one() -> None:
    inbox = new_inbox()
    key = state_key(FLEET, 7)
    inbox.put(key, pack(state(7, stamp_ns=T0_NS + 50 * MS, seq=5)), recv_ns=T0_NS)
    inbox.poll(now_ns=T0_NS + 60 * MS)
    inbox.put(key, pack(state(7, stamp_ns=T0_NS + 10 * MS, seq=6)), recv_ns=T0_NS)
    snap = inbox.poll(now_ns=T0_NS + 60 * MS)
    assert snap.states[7].message.seq == 5
    assert inbox.stats().keys[key].rejected == {Reason.STALE: 1}


def _bad(category: Category, **changes: object) -> bytes:
    root = raw(EXAMPLES[category][0])
    root.update(changes)
    return pack(root)


# (key, payload, expected reason) for every reason, on every kind where it applies.
BAD_INPUTS: list[tuple[str, bytes, Reason]] = [
    ("swarm/alpha/state/007", pack(state(7)), Reason.BAD_KEY),
    ("swarm/beta/state/7", pack(state(7)), Reason.BAD_KEY),
    ("swarm/alpha/alive/agent/7", pack(state(7)), Reason.BAD_KEY),
    ("swarm/alpha/weather/7", pack(state(7)), Reason.BAD_KEY),
    (state_key(FLEET, 7), b"\xc1garbage", Reason.MALFORMED),
    (track_key(FLEET, 100), b"", Reason.MALFORMED),
    (intent_key(FLEET, 7), pack([1, 2, 3]), Reason.MALFORMED),
    (cmd_key(FLEET, 7), pack({"kind": "cmd", "schema": 1}), Reason.MALFORMED),
    (state_key(FLEET, 7), _bad(Category.STATE, schema=2), Reason.SCHEMA),
    (track_key(FLEET, 100), _bad(Category.TRACK, schema=0), Reason.SCHEMA),
    (intent_key(FLEET, 7), _bad(Category.INTENT, schema=3), Reason.SCHEMA),
    (cmd_key(FLEET, 7), _bad(Category.CMD, schema=2), Reason.SCHEMA),
    (state_key(FLEET, 7), pack(intent(7)), Reason.WRONG_KIND),
    (track_key(FLEET, 7), pack(state(7)), Reason.WRONG_KIND),
    (intent_key(FLEET, 7), pack(command(7)), Reason.WRONG_KIND),
    (cmd_key(FLEET, 7), pack(state(7)), Reason.WRONG_KIND),
    (state_key(FLEET, 7), _bad(Category.STATE, lat_deg=math.nan), Reason.NON_FINITE),
    (cmd_key(FLEET, 7), _bad(Category.CMD, pitch_cmd_rad=math.inf), Reason.NON_FINITE),
    (state_key(FLEET, 7), _bad(Category.STATE, lat_deg=91.0), Reason.RANGE),
    (track_key(FLEET, 100), _bad(Category.TRACK, sensor_id=0), Reason.RANGE),
    (intent_key(FLEET, 7), _bad(Category.INTENT, sense=5), Reason.RANGE),
    (cmd_key(FLEET, 7), _bad(Category.CMD, speed_cmd_mps=900.0), Reason.RANGE),
    (state_key(FLEET, 8), pack(state(7)), Reason.KEY_MISMATCH),
    (track_key(FLEET, 101), pack(report(100)), Reason.KEY_MISMATCH),
    (intent_key(FLEET, 8), pack(intent(7)), Reason.KEY_MISMATCH),
    (cmd_key(FLEET, 8), pack(command(7)), Reason.KEY_MISMATCH),
    (state_key(FLEET, 9), pack(state(9, stamp_ns=T0_NS - 5_000 * MS)), Reason.STALE),
    (state_key(FLEET, 10), pack(state(10, stamp_ns=T0_NS + 5_000 * MS)), Reason.FUTURE),
    (track_key(FLEET, 102), pack(report(102, stamp_ns=T0_NS - 2_000 * MS)), Reason.STALE),
    (intent_key(FLEET, 11), pack(intent(11, stamp_ns=T0_NS + 300 * MS)), Reason.FUTURE),
    (cmd_key(FLEET, 12), pack(command(12, stamp_ns=T0_NS - 600 * MS)), Reason.STALE),
]


@pytest.mark.parametrize(("key", "payload", "reason"), BAD_INPUTS)
def test_each_bad_input_is_counted_with_its_reason(
    key: str, payload: bytes, reason: Reason
) -> None:
    inbox = new_inbox()
    inbox.put(key, payload, recv_ns=T0_NS)
    snap = inbox.poll(now_ns=T0_NS)
    assert (snap.states, snap.tracks, snap.intents, snap.commands) == ({}, {}, {}, {})
    stats = inbox.stats()
    assert stats.keys[key].rejected == {reason: 1}
    last_rejection = stats.keys[key].last_rejection
    assert last_rejection is not None
    assert last_rejection[0] is reason
    assert_invariant(stats)


def test_bad_inputs_never_disturb_good_ones() -> None:
    inbox = new_inbox()
    for key, payload, _ in BAD_INPUTS:
        inbox.put(key, payload, recv_ns=T0_NS)
        inbox.put(state_key(FLEET, 1), pack(state(1)), recv_ns=T0_NS)
        snap = inbox.poll(now_ns=T0_NS)
        assert snap.states[1].message == state(1)
    stats = inbox.stats()
    expected: dict[Reason, int] = {}
    for _, _, reason in BAD_INPUTS:
        expected[reason] = expected.get(reason, 0) + 1
    # A bad state on key 7 also counts there; key 1 only ever saw good ones.
    assert stats.rejected == expected
    assert stats.keys[state_key(FLEET, 1)].used == len(BAD_INPUTS)
    assert_invariant(stats)


ops = st.lists(
    st.one_of(
        st.tuples(
            st.just("put"),
            st.sampled_from([1, 2, 3]),
            st.sampled_from(["good", "garbage", "range", "spoof", "stale"]),
        ),
        st.tuples(st.just("poll"), st.integers(min_value=0, max_value=400), st.just("")),
    ),
    max_size=60,
)


@given(ops)
@settings(max_examples=200)
def test_invariant_holds_after_any_sequence(sequence: list[tuple[str, int, str]]) -> None:
    inbox = new_inbox()
    now_ns = T0_NS
    seq = 0
    for op, arg, payload_kind in sequence:
        if op == "poll":
            now_ns += arg * MS
            inbox.poll(now_ns=now_ns)
        else:
            seq += 1
            message = state(arg, stamp_ns=now_ns, seq=seq)
            payload = {
                "good": pack(message),
                "garbage": b"\x00\x01",
                "range": pack(msgspec.structs.replace(message, lat_deg=100.0)),
                "spoof": pack(state(arg + 10, stamp_ns=now_ns)),
                "stale": pack(state(arg, stamp_ns=now_ns - 2_000 * MS)),
            }[payload_kind]
            inbox.put(state_key(FLEET, arg), payload, recv_ns=now_ns)
        assert_invariant(inbox.stats())


def test_invariant_holds_under_concurrent_puts() -> None:
    inbox = new_inbox()
    n_threads, n_puts = 4, 2_000
    payload = pack(state(1))

    def hammer(thread_index: int) -> None:
        for i in range(n_puts):
            key = state_key(FLEET, 1 + (i + thread_index) % 5)
            inbox.put(key, payload if key.endswith("/1") else b"junk", recv_ns=T0_NS)

    threads = [threading.Thread(target=hammer, args=(t,)) for t in range(n_threads)]
    for thread in threads:
        thread.start()
    while any(t.is_alive() for t in threads):
        inbox.poll(now_ns=T0_NS)
        assert_invariant(inbox.stats())
    for thread in threads:
        thread.join()
    inbox.poll(now_ns=T0_NS)
    stats = inbox.stats()
    assert stats.received == n_threads * n_puts
    assert stats.pending == 0
    assert_invariant(stats)


# ----------------------------------------------------------------------------- duplicates


def feed(inbox: Inbox, key: str, payload: bytes, now_ns: int) -> None:
    inbox.put(key, payload, recv_ns=now_ns)
    inbox.poll(now_ns=now_ns)


def test_two_live_publishers_on_one_id_are_reported() -> None:
    inbox = new_inbox()
    a, b = Encoder(sender_id=7, session=111), Encoder(sender_id=7, session=222)
    key = state_key(FLEET, 7)
    for i, encoder in enumerate([a, b, a, b, a]):
        now_ns = T0_NS + i * 100 * MS
        feed(inbox, key, encoder.encode(state(7, stamp_ns=now_ns)), now_ns)
    duplicate = inbox.stats().duplicates[key]
    assert (duplicate.category, duplicate.entity_id) == (Category.STATE, 7)
    assert duplicate.sender_ids == (7,)
    assert duplicate.sessions == (111, 222)
    assert duplicate.detections == 3  # A->B is a possible restart; each switch back is not


def test_two_publishers_whose_samples_always_arrive_in_one_order_are_reported() -> None:
    # Both at the tick rate, B always just after A: every tick takes B and A is superseded.
    inbox = new_inbox()
    a, b = Encoder(sender_id=7, session=111), Encoder(sender_id=7, session=222)
    key = state_key(FLEET, 7)
    for i in range(5):
        now_ns = T0_NS + i * 100 * MS
        inbox.put(key, a.encode(state(7, stamp_ns=now_ns)), recv_ns=now_ns)
        inbox.put(key, b.encode(state(7, stamp_ns=now_ns + MS)), recv_ns=now_ns + MS)
        inbox.poll(now_ns=now_ns + 2 * MS)
    stats = inbox.stats()
    assert stats.duplicates[key].sessions == (111, 222)
    assert stats.duplicates[key].detections >= 4
    assert (stats.keys[key].used, stats.keys[key].superseded) == (5, 5)
    assert_invariant(stats)


def test_one_publisher_faster_than_the_tick_is_not_a_duplicate() -> None:
    inbox = new_inbox()
    a = Encoder(sender_id=7, session=111)
    key = state_key(FLEET, 7)
    for i in range(20):
        now_ns = T0_NS + i * 50 * MS
        inbox.put(key, a.encode(state(7, stamp_ns=now_ns)), recv_ns=now_ns)
        if i % 2:
            inbox.poll(now_ns=now_ns + MS)
    assert inbox.stats().duplicates == {}


def test_two_ground_stations_commanding_one_vehicle_are_reported() -> None:
    inbox = new_inbox()
    gcs_a, gcs_b = Encoder(sender_id=900), Encoder(sender_id=901)
    key = cmd_key(FLEET, 7)
    for i, encoder in enumerate([gcs_a, gcs_b, gcs_a]):
        now_ns = T0_NS + i * 100 * MS
        feed(inbox, key, encoder.encode(command(7, stamp_ns=now_ns)), now_ns)
    assert inbox.stats().duplicates[key].sender_ids == (900, 901)


def test_a_restarted_publisher_is_not_a_duplicate() -> None:
    inbox = new_inbox()
    old, new = Encoder(sender_id=7), Encoder(sender_id=7)
    key = state_key(FLEET, 7)
    for i, encoder in enumerate([old, old, new, new, new]):
        now_ns = T0_NS + i * 100 * MS
        feed(inbox, key, encoder.encode(state(7, stamp_ns=now_ns)), now_ns)
    assert inbox.stats().duplicates == {}


def test_a_session_forgotten_after_the_window_is_not_a_duplicate() -> None:
    inbox = new_inbox(duplicate_window_ns=1_000 * MS)
    a, b = Encoder(sender_id=7), Encoder(sender_id=7)
    key = state_key(FLEET, 7)
    for now_ns, encoder in [(T0_NS, a), (T0_NS + 1_500 * MS, b), (T0_NS + 3_000 * MS, a)]:
        feed(inbox, key, encoder.encode(state(7, stamp_ns=now_ns)), now_ns)
    assert inbox.stats().duplicates == {}


def test_keys_beyond_the_limit_only_count_as_overflow() -> None:
    inbox = new_inbox(max_keys=2)
    for vehicle_id in (1, 2, 3, 4):
        inbox.put(state_key(FLEET, vehicle_id), pack(state(vehicle_id)), recv_ns=T0_NS)
    inbox.put(state_key(FLEET, 1), pack(state(1)), recv_ns=T0_NS)
    snap = inbox.poll(now_ns=T0_NS)
    assert set(snap.states) == {1, 2}
    stats = inbox.stats()
    assert stats.overflow == 2
    assert_invariant(stats)


# ----------------------------------------------------------------------------- reporting


def test_reporter_is_silent_without_rejections() -> None:
    inbox = new_inbox()
    inbox.put(state_key(FLEET, 7), pack(state(7)), recv_ns=T0_NS)
    inbox.poll(now_ns=T0_NS)
    assert RejectionReporter().report(inbox.stats(), now_ns=T0_NS) is None


def test_reporter_rate_limits_and_reports_deltas(caplog: pytest.LogCaptureFixture) -> None:
    logger = logging.getLogger("test.bus.reporter")
    reporter = RejectionReporter(interval_ns=10_000 * MS, logger=logger)
    inbox = new_inbox()
    key = state_key(FLEET, 7)

    def bad_state(now_ns: int, n: int = 1) -> None:
        for _ in range(n):
            inbox.put(key, _bad(Category.STATE, lat_deg=91.0), recv_ns=now_ns)
            inbox.poll(now_ns=now_ns)

    bad_state(T0_NS, n=3)
    with caplog.at_level(logging.WARNING, logger="test.bus.reporter"):
        first = reporter.report(inbox.stats(), now_ns=T0_NS)
        bad_state(T0_NS + MS)
        assert reporter.report(inbox.stats(), now_ns=T0_NS + 5_000 * MS) is None
        bad_state(T0_NS + 6_000 * MS)
        second = reporter.report(inbox.stats(), now_ns=T0_NS + 10_000 * MS)
        assert reporter.report(inbox.stats(), now_ns=T0_NS + 30_000 * MS) is None
    assert first is not None
    assert "since start" in first
    assert "rejected 3 (range=3)" in first
    assert "swarm/alpha/state/7: range x3" in first
    assert "lat_deg=91.0" in first
    assert second is not None
    assert "in the last 10.0 s" in second
    assert "rejected 2 (range=2)" in second
    assert [r.getMessage() for r in caplog.records] == [first, second]
    assert all(r.levelno == logging.WARNING for r in caplog.records)


def test_reporter_names_duplicates_and_caps_the_key_list() -> None:
    inbox = new_inbox()
    for vehicle_id in range(1, 9):
        inbox.put(state_key(FLEET, vehicle_id), b"junk", recv_ns=T0_NS)
    a, b = Encoder(sender_id=20), Encoder(sender_id=20)
    for i, encoder in enumerate([a, b, a]):
        inbox.put(state_key(FLEET, 20), encoder.encode(state(20)), recv_ns=T0_NS + i)
        inbox.poll(now_ns=T0_NS)
    line = RejectionReporter(max_keys_listed=3).report(inbox.stats(), now_ns=T0_NS)
    assert line is not None
    assert "rejected 8 (malformed=8)" in line
    assert "+5 more keys" in line
    assert "two publishers on one id: swarm/alpha/state/20 (sender ids [20], 2 sessions)" in line


def test_counts_reporter_names_what_grew_at_most_once_per_interval(
    caplog: pytest.LogCaptureFixture,
) -> None:
    logger = logging.getLogger("test.counts.reporter")
    reporter = CountsReporter("vehicle 1: autopilot inputs", interval_ns=10_000 * MS, logger=logger)
    with caplog.at_level(logging.WARNING, logger="test.counts.reporter"):
        assert reporter.report({}, now_ns=T0_NS) is None
        first = reporter.report({"message position_out_of_range": 2}, now_ns=T0_NS)
        too_soon = {"message position_out_of_range": 5, "own state range": 1}
        assert reporter.report(too_soon, now_ns=T0_NS + 5_000 * MS) is None
        second = reporter.report(too_soon, now_ns=T0_NS + 10_000 * MS)
        assert reporter.report(too_soon, now_ns=T0_NS + 30_000 * MS) is None  # nothing new
    assert first == (
        "vehicle 1: autopilot inputs rejected since start: message position_out_of_range x2"
    )
    assert second == (
        "vehicle 1: autopilot inputs rejected in the last 10.0 s: "
        "message position_out_of_range x3, own state range x1"
    )
    assert [r.getMessage() for r in caplog.records] == [first, second]
    assert all(r.levelno == logging.WARNING for r in caplog.records)
