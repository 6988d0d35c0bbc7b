"""Real Zenoh sessions on loopback (multicast scouting off), separate processes where it matters."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import pytest
import zenoh
from conftest import FAST_OPEN
from io_factories import FLEET, command, eventually, free_port, pack

from swarm_ca.io.bus import Member, PresenceEvent, ZenohBus
from swarm_ca.io.bus_config import BusConfig
from swarm_ca.io.inbox import Inbox, Snapshot
from swarm_ca.io.keys import Category
from swarm_ca.io.messages import Encoder, Reason, TimeLimits, VehicleState

pytestmark = [pytest.mark.integration, pytest.mark.asyncio]

LEASE_S = 1.0
CHILD = Path(__file__).with_name("zenoh_child.py")


def client(endpoint: str) -> BusConfig:
    return BusConfig(mode="client", connect=(endpoint,), lease_ms=int(LEASE_S * 1000))


def peer(endpoint: str) -> BusConfig:
    return BusConfig(mode="peer", listen=(), connect=(endpoint,), overrides=FAST_OPEN)


@contextlib.asynccontextmanager
async def opened(config: BusConfig) -> AsyncIterator[ZenohBus]:
    bus = await ZenohBus.open(fleet=FLEET, config=config)
    try:
        yield bus
    finally:
        await bus.close()


def now_state(vehicle_id: int, encoder: Encoder, **changes: object) -> bytes:
    message = VehicleState(
        stamp_ns=time.time_ns(),
        vehicle_id=vehicle_id,
        lat_deg=39.78,
        lon_deg=-84.05,
        alt_msl_m=300.0,
        vel_ned_mps=(20.0, 0.0, 0.0),
        mode=str(changes.get("mode", "AUTO")),
    )
    return encoder.encode(message)


async def poll_until(inbox: Inbox, done: Callable[[Snapshot], bool], **kwargs: float) -> Snapshot:
    latest: list[Snapshot] = []

    def check() -> bool:
        latest[:] = [inbox.poll(now_ns=time.time_ns())]
        return done(latest[0])

    await eventually(check, **kwargs)
    return latest[0]


async def next_event(events: AsyncIterator[PresenceEvent], timeout_s: float) -> PresenceEvent:
    return await asyncio.wait_for(anext(events), timeout=timeout_s)


async def until_event(
    events: AsyncIterator[PresenceEvent], member: Member, *, alive: bool, timeout_s: float
) -> float:
    """Seconds until ``member`` joins (or leaves), skipping other members' events."""
    start = time.monotonic()
    while True:
        remaining = timeout_s - (time.monotonic() - start)
        event = await next_event(events, max(remaining, 0.001))
        if event.member == member and event.alive is alive:
            return time.monotonic() - start


async def test_states_flow_both_ways_through_a_router(router_endpoint: str) -> None:
    async with opened(client(router_endpoint)) as a, opened(peer(router_endpoint)) as b:
        inbox_a, inbox_b = Inbox(fleet=FLEET), Inbox(fleet=FLEET)
        a.subscribe(inbox_a, category=Category.STATE)
        b.subscribe(inbox_b, category=Category.STATE)
        enc_a, enc_b = Encoder(sender_id=1), Encoder(sender_id=2)

        snapshots: dict[str, Snapshot] = {}

        def both_seen() -> bool:
            snapshots["a"] = inbox_a.poll(now_ns=time.time_ns())
            snapshots["b"] = inbox_b.poll(now_ns=time.time_ns())
            return 2 in snapshots["a"].states and 1 in snapshots["b"].states

        async def publish_until_seen() -> None:
            # Until both subscriptions have reached the router, either side may miss samples.
            while not both_seen():
                a.publish(now_state(1, enc_a), category=Category.STATE, entity_id=1)
                b.publish(now_state(2, enc_b), category=Category.STATE, entity_id=2)
                await asyncio.sleep(0.05)

        await asyncio.wait_for(publish_until_seen(), timeout=20.0)
        snap_b = snapshots["b"]
        received = snap_b.states[1]
        assert received.message.sender_id == 1
        assert received.message.session == enc_a.session
        assert 0 <= received.recv_ns - received.message.stamp_ns < 1_000_000_000
        for inbox in (inbox_a, inbox_b):
            stats = inbox.stats()
            assert stats.rejected_total == 0
            assert stats.received == stats.used + stats.superseded + stats.pending


async def test_bad_payloads_over_zenoh_are_counted_and_never_stop_the_stream(
    router_endpoint: str,
) -> None:
    async with opened(client(router_endpoint)) as sender, opened(client(router_endpoint)) as rx:
        inbox = Inbox(fleet=FLEET)
        rx.subscribe(inbox, category=Category.STATE)
        rx.subscribe(inbox, category=Category.CMD)
        encoder = Encoder(sender_id=3)

        def bad_burst() -> None:
            session = sender.session
            session.put("swarm/alpha/state/5", b"\xc1 not msgpack")
            session.put("swarm/alpha/state/4", now_state(3, Encoder(sender_id=3)))  # spoofed
            session.put("swarm/alpha/state/03", now_state(3, Encoder(sender_id=3)))
            session.put("swarm/alpha/cmd/7", pack(command(7)))  # stamped in 2023: stale

        async def stream() -> None:
            while True:
                bad_burst()
                sender.publish(now_state(3, encoder), category=Category.STATE, entity_id=3)
                await asyncio.sleep(0.05)

        task = asyncio.create_task(stream())
        try:
            await poll_until(
                inbox,
                lambda s: 3 in s.states and len(inbox.stats().rejected) == 4,
            )
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        rejected = inbox.stats().rejected
        assert set(rejected) == {
            Reason.MALFORMED,
            Reason.KEY_MISMATCH,
            Reason.BAD_KEY,
            Reason.STALE,
        }


async def test_commands_and_states_carry_their_qos_on_the_wire(router_endpoint: str) -> None:
    async with opened(client(router_endpoint)) as gcs, opened(client(router_endpoint)) as rx:
        seen: dict[str, zenoh.Sample] = {}
        subscriber = rx.session.declare_subscriber(
            "swarm/alpha/**", lambda sample: seen.setdefault(str(sample.key_expr), sample)
        )
        try:
            encoder = Encoder(sender_id=900)

            async def publish() -> None:
                while len(seen) < 2:
                    cmd = command(7, stamp_ns=time.time_ns())
                    gcs.publish(encoder.encode(cmd), category=Category.CMD, entity_id=7)
                    gcs.publish(now_state(5, encoder), category=Category.STATE, entity_id=5)
                    await asyncio.sleep(0.05)

            await asyncio.wait_for(publish(), timeout=15.0)
        finally:
            subscriber.undeclare()
        cmd_sample, state_sample = seen["swarm/alpha/cmd/7"], seen["swarm/alpha/state/5"]
        assert cmd_sample.priority == zenoh.Priority.INTERACTIVE_HIGH
        assert cmd_sample.express is False
        assert cmd_sample.congestion_control == zenoh.CongestionControl.DROP
        assert state_sample.priority == zenoh.Priority.DATA
        assert state_sample.congestion_control == zenoh.CongestionControl.DROP


async def test_presence_join_and_leave_on_close(router_endpoint: str) -> None:
    async with opened(client(router_endpoint)) as watcher:
        events = watcher.watch_presence()
        agent = await ZenohBus.open(fleet=FLEET, config=client(router_endpoint))
        try:
            agent.declare_presence(role="agent", entity_id=11)
            member = Member("agent", 11)
            await until_event(events, member, alive=True, timeout_s=15.0)
            assert member in watcher.presence()
        finally:
            await agent.close()
        leave_s = await until_event(events, member, alive=False, timeout_s=LEASE_S + 5.0)
        assert member not in watcher.presence()
        assert leave_s < LEASE_S + 2.0


async def test_presence_history_shows_members_that_joined_before(router_endpoint: str) -> None:
    async with opened(client(router_endpoint)) as early:
        early.declare_presence(role="gcs", entity_id=900)
        await eventually(lambda: Member("gcs", 900) in early.presence())
        async with opened(client(router_endpoint)) as late:
            await eventually(lambda: Member("gcs", 900) in late.presence())


async def test_watch_ends_when_the_bus_closes(router_endpoint: str) -> None:
    bus = await ZenohBus.open(fleet=FLEET, config=client(router_endpoint))
    events = bus.watch_presence()

    async def drain() -> list[PresenceEvent]:
        return [event async for event in events]

    task = asyncio.create_task(drain())
    await asyncio.sleep(0.05)
    await bus.close()
    await bus.close()
    assert await asyncio.wait_for(task, timeout=5.0) == []
    with pytest.raises(RuntimeError, match="closed"):
        bus.publish(b"", category=Category.STATE, entity_id=1)


@contextlib.asynccontextmanager
async def child_agent(
    endpoint: str, *extra: str, vehicle_id: int = 42
) -> AsyncIterator[asyncio.subprocess.Process]:
    """A separate agent process; killed by its PID (and reaped) whatever the test does."""
    process = await asyncio.create_subprocess_exec(
        sys.executable,
        str(CHILD),
        "--connect",
        endpoint,
        "--id",
        str(vehicle_id),
        *extra,
        stdout=asyncio.subprocess.PIPE,
    )
    try:
        assert process.stdout is not None
        line = await asyncio.wait_for(process.stdout.readline(), timeout=30.0)
        assert line.strip() == b"ready", line
        yield process
    finally:
        if process.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(process.pid, signal.SIGKILL)
        await asyncio.wait_for(process.wait(), timeout=10.0)


async def test_a_killed_process_leaves_within_the_lease(router_endpoint: str) -> None:
    async with opened(client(router_endpoint)) as watcher:
        events = watcher.watch_presence()
        inbox = Inbox(fleet=FLEET)
        watcher.subscribe(inbox, category=Category.STATE)
        member = Member("agent", 42)
        async with child_agent(router_endpoint) as process:
            await until_event(events, member, alive=True, timeout_s=15.0)
            await poll_until(inbox, lambda s: 42 in s.states)
            os.kill(process.pid, signal.SIGKILL)
            leave_s = await until_event(events, member, alive=False, timeout_s=LEASE_S + 5.0)
            assert await asyncio.wait_for(process.wait(), timeout=5.0) == -signal.SIGKILL
        print(f"leave seen {leave_s * 1000:.0f} ms after SIGKILL")
        assert leave_s < LEASE_S + 2.0
        assert member not in watcher.presence()


async def test_a_frozen_process_leaves_when_its_lease_expires(router_endpoint: str) -> None:
    # SIGSTOP freezes every thread, Zenoh's too, and the socket stays open: only the lease
    # can tell. (kill -9 closes the socket, which the router notices at once.)
    async with opened(client(router_endpoint)) as watcher:
        events = watcher.watch_presence()
        member = Member("agent", 43)
        async with child_agent(router_endpoint, vehicle_id=43) as process:
            await until_event(events, member, alive=True, timeout_s=15.0)
            os.kill(process.pid, signal.SIGSTOP)
            try:
                leave_s = await until_event(events, member, alive=False, timeout_s=LEASE_S + 5.0)
            finally:
                os.kill(process.pid, signal.SIGCONT)
        print(f"leave seen {leave_s * 1000:.0f} ms after SIGSTOP")
        assert LEASE_S * 0.5 < leave_s < LEASE_S + 2.5


async def test_a_hung_interpreter_keeps_its_token_so_state_age_decides(
    router_endpoint: str,
) -> None:
    limits = TimeLimits(max_age_ns=500_000_000)
    async with opened(client(router_endpoint)) as watcher:
        inbox = Inbox(fleet=FLEET, limits=limits)
        watcher.subscribe(inbox, category=Category.STATE)
        member = Member("agent", 44)
        async with child_agent(router_endpoint, vehicle_id=44) as process:
            assert process.stdout is not None
            await poll_until(inbox, lambda s: 44 in s.states)
            os.kill(process.pid, signal.SIGUSR1)
            line = await asyncio.wait_for(process.stdout.readline(), timeout=15.0)
            assert line.strip() == b"hanging"
            await poll_until(inbox, lambda s: 44 not in s.states, timeout_s=10.0)
            await asyncio.sleep(2 * LEASE_S)  # two leases: a dead process would be gone
            assert member in watcher.presence()
            assert 44 not in inbox.poll(now_ns=time.time_ns()).states
            assert inbox.stats().keys["swarm/alpha/state/44"].expired == 1


async def exchange_one_state(sender: ZenohBus, receiver: ZenohBus) -> None:
    inbox = Inbox(fleet=FLEET)
    receiver.subscribe(inbox, category=Category.STATE)
    encoder = Encoder(sender_id=1)

    async def publish() -> None:
        while 1 not in inbox.poll(now_ns=time.time_ns()).states:
            sender.publish(now_state(1, encoder), category=Category.STATE, entity_id=1)
            await asyncio.sleep(0.05)

    await asyncio.wait_for(publish(), timeout=15.0)


async def test_the_router_command_serves_clients_and_stops_on_signals() -> None:
    deploy = Path(__file__).resolve().parents[2] / "deploy" / "zenoh" / "router.json5"
    for sig, extra in ((signal.SIGINT, ()), (signal.SIGTERM, ("--config", str(deploy)))):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        process = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "swarm_ca.io.router",
            "--listen",
            endpoint,
            *extra,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )
        try:
            assert process.stdout is not None
            line = await asyncio.wait_for(process.stdout.readline(), timeout=30.0)
            assert f"listening on {endpoint}" in line.decode(), line
            async with opened(client(endpoint)) as a, opened(client(endpoint)) as b:
                await exchange_one_state(a, b)
            os.kill(process.pid, sig)
            assert await asyncio.wait_for(process.wait(), timeout=10.0) == 0
            rest = await process.stdout.read()
            assert b"stopped" in rest
        finally:
            if process.returncode is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(process.pid, signal.SIGKILL)
                await asyncio.wait_for(process.wait(), timeout=10.0)
