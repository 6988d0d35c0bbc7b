"""Several agents in one process sharing one bus inbox (simulations and benchmarks).

On a companion computer there is one agent per process. A simulation host that runs many agents
decodes every bus sample once for all of them: one :class:`~swarm_ca.io.inbox.Inbox` is polled per
tick and each :class:`~swarm_ca.agent.tick.AgentCore` decides from that snapshot with its own
memory, encoder and autopilot report. The decisions are those each agent would take alone on the
same inputs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from swarm_ca.agent.config import AgentConfig
from swarm_ca.agent.tick import AgentCore, OwnReport, TickInput, TickOutput
from swarm_ca.io.capture import Outgoing, Sample
from swarm_ca.io.inbox import Inbox
from swarm_ca.io.messages import TimeLimits
from swarm_ca.io.world import aircraft_traffic, fresh_states


class AgentGroup:
    """Agents of one fleet sharing an inbox; :meth:`tick` runs every one of them."""

    def __init__(self, configs: Sequence[AgentConfig], *, sessions: Sequence[int]) -> None:
        if not configs:
            raise ValueError("an agent group needs at least one agent")
        fleets = {c.fleet for c in configs}
        if len(fleets) != 1:
            raise ValueError(f"agents of one group share a fleet, got {sorted(fleets)}")
        if len({c.origin for c in configs}) != 1 or len({c.max_age_s for c in configs}) != 1:
            raise ValueError("agents of one group share their origin and max_age_s")
        first = configs[0]
        self.inbox = Inbox(
            fleet=first.fleet,
            limits=TimeLimits(
                max_age_ns=round(first.max_age_s * 1e9),
                max_future_ns=round(first.max_future_s * 1e9),
            ),
        )
        self.cores = {
            c.vehicle_id: AgentCore(c, session=s) for c, s in zip(configs, sessions, strict=True)
        }

    def tick(
        self,
        now_ns: int,
        samples: Sequence[Sample],
        own: Mapping[int, OwnReport | None],
        *,
        on_state: Callable[[Outgoing], None] | None = None,
    ) -> dict[int, TickOutput]:
        """One tick of every agent: ``own`` maps each vehicle id to its autopilot report.

        ``on_state`` receives every agent's own state first, before any agent decides (see
        :meth:`AgentCore.prepare`); without it the states are in each agent's output.
        """
        for s in samples:
            self.inbox.put(s.key, s.payload, recv_ns=s.recv_ns)
        bus = self.inbox.poll(now_ns=now_ns)
        first = next(iter(self.cores.values()))
        others = None
        if first.config.origin is not None:
            # Every agent of the group uses the configured origin: convert the bus once.
            states = fresh_states(
                {v: r.message for v, r in bus.states.items()},
                now_ns=now_ns,
                max_age_s=first.config.max_age_s,
            )
            others = aircraft_traffic(states, now_ns=now_ns, origin=first.config.origin)
        inputs = {vid: TickInput(now_ns=now_ns, own=own.get(vid), samples=[]) for vid in self.cores}
        # Every state goes out before anyone decides: none waits for the others' decisions.
        if on_state is not None:
            for vid, core in self.cores.items():
                state = core.prepare(inputs[vid])
                if state is not None:
                    on_state(state)
        return {
            vid: core.decide(bus, inputs[vid], others=others, on_state=on_state)
            for vid, core in self.cores.items()
        }
