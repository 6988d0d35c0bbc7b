from __future__ import annotations

import asyncio

import pytest
import zenoh
from io_factories import FLEET, T0_NS, FakeClock, command, pack, state

from swarm_ca.io.bus import (
    QOS,
    Bus,
    InMemoryBus,
    InMemoryNetwork,
    Member,
    PresenceEvent,
    ZenohBus,
    key_matches,
)
from swarm_ca.io.inbox import Inbox
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Encoder, Reason


def test_both_buses_satisfy_the_protocol() -> None:
    def accepts(bus: Bus) -> Bus:
        return bus

    network = InMemoryNetwork(clock_ns=FakeClock())
    assert accepts(network.bus(fleet=FLEET)).fleet == FLEET
    assert callable(ZenohBus.open)  # the Zenoh one is exercised in test_zenoh_integration


@pytest.mark.parametrize(
    ("expr", "key", "matches"),
    [
        ("swarm/alpha/state/*", "swarm/alpha/state/7", True),
        ("swarm/alpha/state/*", "swarm/alpha/state/abc", True),
        ("swarm/alpha/state/*", "swarm/alpha/state/7/x", False),
        ("swarm/alpha/state/*", "swarm/alpha/intent/7", False),
        ("swarm/alpha/state/7", "swarm/alpha/state/7", True),
        ("swarm/alpha/state/7", "swarm/alpha/state/8", False),
        ("swarm/alpha/**", "swarm/alpha/alive/agent/7", True),
        ("swarm/alpha/**", "swarm/alpha", True),
        ("swarm/**/7", "swarm/alpha/state/7", True),
    ],
)
def test_key_matching(expr: str, key: str, matches: bool) -> None:
    assert key_matches(expr, key) is matches


def test_publications_reach_matching_subscriptions_only() -> None:
    clock = FakeClock(T0_NS + 5)
    network = InMemoryNetwork(clock_ns=clock)
    agent_a, agent_b, gcs = (network.bus(fleet=FLEET) for _ in range(3))
    other_fleet = network.bus(fleet="beta")
    inbox_b, inbox_gcs, inbox_beta = Inbox(fleet=FLEET), Inbox(fleet=FLEET), Inbox(fleet="beta")
    agent_b.subscribe(inbox_b, category=Category.STATE)
    agent_b.subscribe(inbox_b, category=Category.CMD, entity_id=8)
    gcs.subscribe(inbox_gcs, category=Category.STATE)
    other_fleet.subscribe(inbox_beta, category=Category.STATE)

    agent_a.publish(Encoder(sender_id=7).encode(state(7)), category=Category.STATE, entity_id=7)
    gcs.publish(pack(command(7)), category=Category.CMD, entity_id=7)  # not for b
    gcs.publish(pack(command(8)), category=Category.CMD, entity_id=8)

    snap = inbox_b.poll(now_ns=clock.now_ns)
    assert set(snap.states) == {7}
    assert snap.states[7].recv_ns == T0_NS + 5
    assert set(snap.commands) == {8}
    assert set(inbox_gcs.poll(now_ns=clock.now_ns).states) == {7}
    assert inbox_beta.stats().received == 0
    assert agent_a.published[0][0] == "swarm/alpha/state/7"


def test_a_bus_receives_its_own_publications() -> None:
    network = InMemoryNetwork(clock_ns=FakeClock())
    bus = network.bus(fleet=FLEET)
    inbox = Inbox(fleet=FLEET)
    bus.subscribe(inbox, category=Category.STATE)
    bus.publish(pack(state(7)), category=Category.STATE, entity_id=7)
    assert 7 in inbox.poll(now_ns=T0_NS).states


def test_injected_garbage_is_rejected_and_the_stream_goes_on() -> None:
    network = InMemoryNetwork(clock_ns=FakeClock())
    bus = network.bus(fleet=FLEET)
    inbox = Inbox(fleet=FLEET)
    bus.subscribe(inbox, category=Category.STATE)
    network.inject("swarm/alpha/state/7", b"\xff\xfe")
    network.inject("swarm/alpha/state/0007", pack(state(7)))
    network.inject("swarm/alpha/state/8", pack(state(7)))  # spoofed id
    inbox.poll(now_ns=T0_NS)
    network.inject("swarm/alpha/state/7", pack(state(7)))
    assert 7 in inbox.poll(now_ns=T0_NS).states
    assert inbox.stats().rejected == {
        Reason.MALFORMED: 1,
        Reason.BAD_KEY: 1,
        Reason.KEY_MISMATCH: 1,
    }


def test_alive_is_not_a_data_subscription() -> None:
    bus = InMemoryNetwork(clock_ns=FakeClock()).bus(fleet=FLEET)
    with pytest.raises(ValueError, match="presence"):
        bus.subscribe(Inbox(fleet=FLEET), category=Category.ALIVE)


def test_presence_with_history_leave_and_crash() -> None:
    network = InMemoryNetwork(clock_ns=FakeClock())
    gcs = network.bus(fleet=FLEET)
    gcs.declare_presence(role="gcs", entity_id=900)
    agent = network.bus(fleet=FLEET)
    agent.declare_presence(role="agent", entity_id=7)
    assert agent.presence() == {Member("gcs", 900), Member("agent", 7)}  # history + own
    late = network.bus(fleet=FLEET)
    assert late.presence() == {Member("gcs", 900), Member("agent", 7)}
    network.crash(gcs)
    assert agent.presence() == {Member("agent", 7)}
    asyncio.run(agent.close())
    assert late.presence() == frozenset()


@pytest.mark.asyncio
async def test_watch_presence_streams_events_and_ends_on_close() -> None:
    clock = FakeClock()
    network = InMemoryNetwork(clock_ns=clock)
    watcher = network.bus(fleet=FLEET)
    watch = watcher.watch_presence()
    agent = network.bus(fleet=FLEET)
    agent.declare_presence(role="agent", entity_id=7)
    clock.advance(1_000)
    await agent.close()
    events: list[PresenceEvent] = []

    async def collect() -> None:
        async for event in watch:
            events.append(event)

    task = asyncio.create_task(collect())
    await asyncio.sleep(0)
    await watcher.close()
    await asyncio.wait_for(task, timeout=5.0)
    assert [(e.member, e.alive, e.recv_ns) for e in events] == [
        (Member("agent", 7), True, T0_NS),
        (Member("agent", 7), False, T0_NS + 1_000),
    ]


@pytest.mark.asyncio
async def test_watch_on_a_closed_bus_ends_at_once() -> None:
    bus = InMemoryNetwork(clock_ns=FakeClock()).bus(fleet=FLEET)
    await bus.close()
    await bus.close()  # idempotent
    events = [event async for event in bus.watch_presence()]
    assert events == []
    with pytest.raises(RuntimeError, match="closed"):
        bus.publish(b"", category=Category.STATE, entity_id=1)


@pytest.mark.asyncio
async def test_a_closed_watch_ends_without_the_bus_closing() -> None:
    network = InMemoryNetwork(clock_ns=FakeClock())
    bus = network.bus(fleet=FLEET)
    watch = bus.watch_presence()
    watch.close()
    assert [event async for event in watch] == []
    other = network.bus(fleet=FLEET)
    other.declare_presence(role="agent", entity_id=1)
    assert bus.presence() == {Member("agent", 1)}


def test_qos_per_category() -> None:
    assert {c: q.congestion_control for c, q in QOS.items()} == dict.fromkeys(
        QOS, zenoh.CongestionControl.DROP
    )
    assert QOS[Category.CMD].priority == zenoh.Priority.INTERACTIVE_HIGH
    assert not QOS[Category.CMD].express
    assert not QOS[Category.STATE].express
    assert isinstance(InMemoryNetwork(clock_ns=FakeClock()).bus(fleet=FLEET), InMemoryBus)
