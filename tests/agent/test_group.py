"""AgentGroup: several agents in one process decide as each would alone."""

from __future__ import annotations

from agent_helpers import T0_NS, Flyer, config, state_sample

from swarm_ca.agent.group import AgentGroup
from swarm_ca.agent.tick import AgentCore, TickInput
from swarm_ca.io.capture import Outgoing
from swarm_ca.io.messages import Encoder

DT_S = 0.1


def _fleet() -> list[Flyer]:
    return [
        Flyer(1, (0.0, -300.0, 50.0), 0.0),
        Flyer(2, (0.0, 300.0, 50.0), 180.0),
        Flyer(3, (-300.0, 0.0, 52.0), 90.0),
        Flyer(4, (2000.0, 0.0, 50.0), 270.0),
    ]


def test_a_group_decides_exactly_as_its_agents_alone_and_publishes_states_first() -> None:
    fleet = _fleet()
    ids = [f.vehicle_id for f in fleet]
    group = AgentGroup([config(v) for v in ids], sessions=ids)
    alone = {v: AgentCore(config(v), session=v) for v in ids}
    enc = {v: Encoder(sender_id=v, session=100 + v) for v in ids}
    in_conflict = 0
    for k in range(120):
        t = k * DT_S
        now = T0_NS + round(t * 1e9)
        samples = [state_sample(f, enc[f.vehicle_id], t) for f in fleet]
        order: list[str] = []

        def publish(m: Outgoing, order: list[str] = order) -> None:
            order.append(m.category)

        outs = group.tick(
            now, samples, {f.vehicle_id: f.report(t) for f in fleet}, on_state=publish
        )
        # Every agent's state before any agent's decision.
        assert order == ["state"] * len(ids)
        for f in fleet:
            solo = alone[f.vehicle_id].tick(TickInput(now_ns=now, own=f.report(t), samples=samples))
            assert outs[f.vehicle_id].decision == solo.decision
            assert [m.category for m in outs[f.vehicle_id].publish] == ["intent"]
            in_conflict += solo.decision.in_conflict
    assert in_conflict > 10
