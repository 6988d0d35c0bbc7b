"""The bus adapter: a small ``Bus`` Protocol, a Zenoh implementation and an in-memory fake.

Rules
-----
1. Subscribing means one subscriber per category (a wildcard, or one exact key) whose
   callback hands ``(key, payload bytes, receive time)`` to a :class:`Sink` (the
   :class:`~swarm_ca.io.inbox.Inbox`) and does nothing else: no decoding, no asyncio, no
   locks beyond the sink's dict write. A slow callback would back up every message on the
   session (DESIGN.md §3).
2. Quality of service is set per category, in :data:`QOS` only. Everything is
   congestion-control DROP: inputs are latest-value, so a message that cannot be sent now is
   superseded by the next one, and a publisher must never block the decision loop. Commands
   go at a higher priority, so they never wait behind states and tracks (the thesis's flight
   tests were cut short by commands that queued behind other traffic). They are *not*
   express: a ground station sends a burst of one command per aircraft each tick, and
   unbatched puts measured 50 us each and lost commands in bursts through a router at
   N = 1000 (``benchmarks/bench_gcs.py``); batched, the burst goes out in a few frames.
3. Presence comes from one liveliness subscriber *with history* on ``swarm/{fleet}/alive``,
   declared when the bus opens (never from ``liveliness().get()``). Its callback updates the
   member set under a lock and forwards the event to the asyncio loop with
   ``call_soon_threadsafe``; :class:`PresenceWatch` iterators end when the bus closes.
4. ``close`` is idempotent and ordered so that nothing can hang: mark closed (late callbacks
   become no-ops), end every presence watch, then in a worker thread undeclare tokens,
   subscribers and publishers and close the session.
5. ``publish`` and ``subscribe`` are called from the loop thread; only callbacks run elsewhere.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Final, NamedTuple, Protocol, Self

import msgspec
import zenoh

from swarm_ca.io.bus_config import BusConfig, to_zenoh_config
from swarm_ca.io.keys import (
    Category,
    alive_key,
    category_wildcard,
    data_key,
    parse_key,
    validate_name,
)

_LOG: Final = logging.getLogger(__name__)

ClockNs = Callable[[], int]


class BusOpenError(Exception):
    """The Zenoh session could not be opened (bad configuration, nobody to connect to)."""


class Sink(Protocol):
    """Where a subscription delivers samples; :class:`~swarm_ca.io.inbox.Inbox` is one."""

    def put(self, key: str, payload: bytes, *, recv_ns: int) -> None:
        """Store one sample; called from a bus thread, must not block or raise."""


class Member(msgspec.Struct, frozen=True):
    """A presence: the role (``agent``, ``gcs``, ``sensor``, ...) and id of a live session."""

    role: str
    entity_id: int


class PresenceEvent(msgspec.Struct, frozen=True, kw_only=True):
    """A member joined (``alive``) or left (its token was undeclared or its lease expired)."""

    member: Member
    alive: bool
    recv_ns: int


class Bus(Protocol):
    """What the shells need from a bus; :class:`ZenohBus` and :class:`InMemoryBus` provide it."""

    @property
    def fleet(self) -> str:
        """The fleet whose keys this bus uses."""

    def publish(self, payload: bytes, *, category: Category, entity_id: int) -> None:
        """Publish one payload on ``swarm/{fleet}/{category}/{entity_id}``."""

    def subscribe(self, sink: Sink, *, category: Category, entity_id: int | None = None) -> None:
        """Deliver every sample of ``category`` (or of one id) to ``sink`` (rule 1)."""

    def declare_presence(self, *, role: str, entity_id: int) -> None:
        """Hold a liveliness token on ``swarm/{fleet}/alive/{role}/{entity_id}`` until close."""

    def presence(self) -> frozenset[Member]:
        """The members whose token is currently seen, this bus's own included."""

    def watch_presence(self) -> PresenceWatch:
        """An async iterator of presence events from now on, ending when the bus closes."""

    async def close(self) -> None:
        """Release everything (rule 4); idempotent."""


class Qos(NamedTuple):
    """The Zenoh quality of service of one category's publishers."""

    congestion_control: zenoh.CongestionControl
    priority: zenoh.Priority
    express: bool


QOS: Final[dict[Category, Qos]] = {
    Category.STATE: Qos(zenoh.CongestionControl.DROP, zenoh.Priority.DATA, express=False),
    Category.TRACK: Qos(zenoh.CongestionControl.DROP, zenoh.Priority.DATA, express=False),
    Category.INTENT: Qos(zenoh.CongestionControl.DROP, zenoh.Priority.DATA_HIGH, express=False),
    Category.CMD: Qos(zenoh.CongestionControl.DROP, zenoh.Priority.INTERACTIVE_HIGH, express=False),
}


class PresenceWatch:
    """Async iterator of :class:`PresenceEvent`; ends when its bus closes or on :meth:`close`."""

    def __init__(self, on_close: Callable[[PresenceWatch], None]) -> None:
        self._queue: asyncio.Queue[PresenceEvent | None] = asyncio.Queue()
        self._on_close = on_close
        self._ended = False

    def __aiter__(self) -> Self:
        return self

    async def __anext__(self) -> PresenceEvent:
        if self._ended and self._queue.empty():
            raise StopAsyncIteration
        event = await self._queue.get()
        if event is None:
            raise StopAsyncIteration
        return event

    def close(self) -> None:
        """Stop watching; a pending ``__anext__`` returns once the queued events are read."""
        self._on_close(self)
        self._end()

    def _push(self, event: PresenceEvent) -> None:
        if not self._ended:
            self._queue.put_nowait(event)

    def _end(self) -> None:
        if not self._ended:
            self._ended = True
            self._queue.put_nowait(None)


class _PresenceView:
    """The member set and the watches of one bus; ``apply`` is thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._members: set[Member] = set()
        self._watches: list[PresenceWatch] = []

    def members(self) -> frozenset[Member]:
        with self._lock:
            return frozenset(self._members)

    def apply(self, member: Member, *, alive: bool) -> bool:
        """Record a join or leave; whether it changed the set."""
        with self._lock:
            if alive == (member in self._members):
                return False
            if alive:
                self._members.add(member)
            else:
                self._members.discard(member)
            return True

    def watch(self) -> PresenceWatch:
        watch = PresenceWatch(self._forget)
        self._watches.append(watch)
        return watch

    def dispatch(self, event: PresenceEvent) -> None:
        """Hand an event to every watch; on the loop thread."""
        for watch in list(self._watches):
            watch._push(event)

    def end(self) -> None:
        for watch in self._watches:
            watch._end()
        self._watches.clear()

    def _forget(self, watch: PresenceWatch) -> None:
        with contextlib.suppress(ValueError):
            self._watches.remove(watch)


def _member_of(key: str, *, fleet: str) -> Member | None:
    parsed = parse_key(key, fleet=fleet)
    if parsed is None or parsed.category is not Category.ALIVE or parsed.role is None:
        return None
    return Member(parsed.role, parsed.entity_id)


# ------------------------------------------------------------------------------------- Zenoh


class ZenohBus:
    """The bus over a Zenoh session (module rules 1-5); create it with :meth:`open`."""

    def __init__(
        self,
        session: zenoh.Session,
        *,
        fleet: str,
        loop: asyncio.AbstractEventLoop,
        clock_ns: ClockNs,
    ) -> None:
        self._session = session
        self._fleet = validate_name(fleet)
        self._loop = loop
        self._clock_ns = clock_ns
        self._closed = False
        # One declared publisher per stream, found by (category, entity id): a ground station
        # publishes a command per aircraft every tick, and building and validating each key
        # string again cost more than the put (benchmarks/bench_gcs.py).
        self._publishers: dict[tuple[Category, int], zenoh.Publisher] = {}
        self._subscribers: list[zenoh.Subscriber[None]] = []
        self._tokens: list[zenoh.LivelinessToken] = []
        self._presence = _PresenceView()
        self._liveliness_subscriber: zenoh.Subscriber[None] | None = None

    @classmethod
    async def open(
        cls,
        *,
        fleet: str,
        config: BusConfig | None = None,
        clock_ns: ClockNs = time.time_ns,
    ) -> ZenohBus:
        """Open a Zenoh session (in a worker thread) and start watching presence.

        Parameters
        ----------
        fleet : str
            The fleet segment of every key.
        config : BusConfig, optional
            Session configuration; peer mode, multicast off, 1000 ms lease by default.
        clock_ns : callable, optional
            UTC clock in ns for receive times; ``time.time_ns`` by default.
        """
        validate_name(fleet)
        cfg = BusConfig() if config is None else config
        try:
            z_config = to_zenoh_config(cfg)
            session = await asyncio.to_thread(zenoh.open, z_config)
        except zenoh.ZError as err:
            where = ", ".join(cfg.connect or ()) or cfg.config_file or "the configured endpoints"
            raise BusOpenError(
                f"cannot open the Zenoh session ({cfg.mode or 'peer'} mode, {where}): {err}. "
                "Is a router listening there (swarm-ca router --listen ENDPOINT)?"
            ) from err
        bus = cls(session, fleet=fleet, loop=asyncio.get_running_loop(), clock_ns=clock_ns)
        try:
            bus._liveliness_subscriber = session.liveliness().declare_subscriber(
                category_wildcard(fleet, Category.ALIVE), bus._on_liveliness, history=True
            )
        except BaseException:
            await bus.close()
            raise
        return bus

    @property
    def fleet(self) -> str:
        """The fleet whose keys this bus uses."""
        return self._fleet

    @property
    def session(self) -> zenoh.Session:
        """The underlying session, for diagnostics (``session.info``)."""
        return self._session

    def publish(self, payload: bytes, *, category: Category, entity_id: int) -> None:
        """Publish on ``swarm/{fleet}/{category}/{entity_id}`` with the category's QoS."""
        self._check_open()
        publisher = self._publishers.get((category, entity_id))
        if publisher is None:
            key = data_key(self._fleet, category, entity_id)  # validates category and id
            qos = QOS[category]
            publisher = self._session.declare_publisher(
                key,
                congestion_control=qos.congestion_control,
                priority=qos.priority,
                express=qos.express,
            )
            self._publishers[(category, entity_id)] = publisher
        publisher.put(payload)

    def subscribe(self, sink: Sink, *, category: Category, entity_id: int | None = None) -> None:
        """Feed ``sink`` from one subscriber on the category (or one key) (rule 1)."""
        self._check_open()
        if category is Category.ALIVE:
            raise ValueError("presence is watched with presence()/watch_presence()")
        key_expr = (
            category_wildcard(self._fleet, category)
            if entity_id is None
            else data_key(self._fleet, category, entity_id)
        )
        clock_ns = self._clock_ns

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            try:
                sink.put(str(sample.key_expr), sample.payload.to_bytes(), recv_ns=clock_ns())
            except Exception:
                # Nothing may escape into Zenoh's thread; the sink is not supposed to raise.
                _LOG.exception("bus sink failed on %s", sample.key_expr)

        self._subscribers.append(self._session.declare_subscriber(key_expr, on_sample))

    def declare_presence(self, *, role: str, entity_id: int) -> None:
        """Hold a liveliness token on ``swarm/{fleet}/alive/{role}/{entity_id}`` until close."""
        self._check_open()
        key = alive_key(self._fleet, role, entity_id)
        self._tokens.append(self._session.liveliness().declare_token(key))

    def presence(self) -> frozenset[Member]:
        """The members whose token is currently seen, this bus's own included."""
        return self._presence.members()

    def watch_presence(self) -> PresenceWatch:
        """An async iterator of presence events from now on, ending when the bus closes."""
        watch = self._presence.watch()
        if self._closed:
            watch._end()
        return watch

    async def close(self) -> None:
        """Release everything in the order of rule 4; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._presence.end()
        await asyncio.to_thread(self._release)

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the bus is closed")

    def _release(self) -> None:
        entities: list[zenoh.LivelinessToken | zenoh.Subscriber[None] | zenoh.Publisher] = [
            *self._tokens,
            *self._subscribers,
            *self._publishers.values(),
        ]
        if self._liveliness_subscriber is not None:
            entities.append(self._liveliness_subscriber)
        for entity in entities:
            try:
                entity.undeclare()  # type: ignore[no-untyped-call]  # zenoh's stub lacks "-> None"
            except zenoh.ZError as err:
                _LOG.debug("undeclare failed during close: %s", err)
        self._tokens.clear()
        self._subscribers.clear()
        self._publishers.clear()
        self._liveliness_subscriber = None
        self._session.close()

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        # A Zenoh thread: update the set, hand the event to the loop, never raise.
        if self._closed:
            return
        member = _member_of(str(sample.key_expr), fleet=self._fleet)
        if member is None:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        if not self._presence.apply(member, alive=alive):
            return
        event = PresenceEvent(member=member, alive=alive, recv_ns=self._clock_ns())
        # The loop may already be closed at interpreter or test teardown: nobody listens then.
        with contextlib.suppress(RuntimeError):
            self._loop.call_soon_threadsafe(self._presence.dispatch, event)


# ------------------------------------------------------------------------------------- in memory


def key_matches(key_expr: str, key: str) -> bool:
    """Whether a Zenoh key expression (``*`` one chunk, ``**`` any chunks) matches ``key``."""
    return _match(key_expr.split("/"), key.split("/"))


def _match(pattern: list[str], chunks: list[str]) -> bool:
    if not pattern:
        return not chunks
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        return any(_match(rest, chunks[i:]) for i in range(len(chunks) + 1))
    if not chunks:
        return False
    return (head in ("*", chunks[0])) and _match(rest, chunks[1:])


class InMemoryNetwork:
    """A fake Zenoh network for unit tests: synchronous, deterministic, no threads.

    Every bus attached with :meth:`bus` sees every publication (its own included) and every
    liveliness token, like peers of one Zenoh network; a new bus gets the current tokens as
    history. Receive times come from ``clock_ns``.
    """

    def __init__(self, *, clock_ns: ClockNs) -> None:
        self._clock_ns = clock_ns
        self._buses: list[InMemoryBus] = []
        self._tokens: dict[str, InMemoryBus] = {}

    def bus(self, *, fleet: str) -> InMemoryBus:
        """Attach a new bus."""
        bus = InMemoryBus(self, fleet=fleet)
        self._buses.append(bus)
        for key in self._tokens:
            bus._on_token(key, alive=True)
        return bus

    def inject(self, key: str, payload: bytes) -> None:
        """Publish raw bytes on any key, as a misbehaving or hostile publisher would."""
        recv_ns = self._clock_ns()
        for bus in list(self._buses):
            bus._deliver(key, payload, recv_ns=recv_ns)

    def crash(self, bus: InMemoryBus) -> None:
        """Make ``bus`` vanish without closing: its tokens drop as when its lease expires."""
        bus._detach()

    @property
    def clock_ns(self) -> ClockNs:
        """The clock receive times are read from."""
        return self._clock_ns

    def _declare_token(self, key: str, owner: InMemoryBus) -> None:
        self._tokens[key] = owner
        for bus in list(self._buses):
            bus._on_token(key, alive=True)

    def _drop(self, owner: InMemoryBus) -> None:
        if owner in self._buses:
            self._buses.remove(owner)
        for key in [k for k, b in self._tokens.items() if b is owner]:
            del self._tokens[key]
            for bus in list(self._buses):
                bus._on_token(key, alive=False)


class InMemoryBus:
    """The :class:`Bus` of an :class:`InMemoryNetwork`."""

    def __init__(self, network: InMemoryNetwork, *, fleet: str) -> None:
        self._network = network
        self._fleet = validate_name(fleet)
        self._subscriptions: list[tuple[str, Sink]] = []
        self._presence = _PresenceView()
        self._attached = True
        self.published: list[tuple[str, bytes]] = []

    @property
    def fleet(self) -> str:
        """The fleet whose keys this bus uses."""
        return self._fleet

    def publish(self, payload: bytes, *, category: Category, entity_id: int) -> None:
        """Deliver to every matching subscription on the network, synchronously."""
        self._check_open()
        key = data_key(self._fleet, category, entity_id)
        self.published.append((key, payload))
        self._network.inject(key, payload)

    def subscribe(self, sink: Sink, *, category: Category, entity_id: int | None = None) -> None:
        """Deliver samples of ``category`` (or of one id) to ``sink``."""
        self._check_open()
        if category is Category.ALIVE:
            raise ValueError("presence is watched with presence()/watch_presence()")
        key_expr = (
            category_wildcard(self._fleet, category)
            if entity_id is None
            else data_key(self._fleet, category, entity_id)
        )
        self._subscriptions.append((key_expr, sink))

    def declare_presence(self, *, role: str, entity_id: int) -> None:
        """Declare a token; every bus on the network sees the join."""
        self._check_open()
        self._network._declare_token(alive_key(self._fleet, role, entity_id), self)

    def presence(self) -> frozenset[Member]:
        """The members whose token is currently seen, this bus's own included."""
        return self._presence.members()

    def watch_presence(self) -> PresenceWatch:
        """An async iterator of presence events from now on, ending when the bus closes."""
        watch = self._presence.watch()
        if not self._attached:
            watch._end()
        return watch

    async def close(self) -> None:
        """Leave the network: the others see this bus's tokens go."""
        self._detach()

    def _check_open(self) -> None:
        if not self._attached:
            raise RuntimeError("the bus is closed")

    def _detach(self) -> None:
        if not self._attached:
            return
        self._attached = False
        self._network._drop(self)
        self._presence.end()

    def _deliver(self, key: str, payload: bytes, *, recv_ns: int) -> None:
        for key_expr, sink in self._subscriptions:
            if key_matches(key_expr, key):
                sink.put(key, payload, recv_ns=recv_ns)

    def _on_token(self, key: str, *, alive: bool) -> None:
        member = _member_of(key, fleet=self._fleet)
        if member is None or not self._presence.apply(member, alive=alive):
            return
        event = PresenceEvent(member=member, alive=alive, recv_ns=self._network.clock_ns())
        self._presence.dispatch(event)
