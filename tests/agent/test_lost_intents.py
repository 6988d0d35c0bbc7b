"""Two agents flying a head-on through their own commands, with Intent messages lost at random.

Property (DESIGN.md §4): whatever the pattern of lost Intents, once both aircraft are in
conflict they fly opposite vertical senses, and each keeps its sense for the encounter.
"""

from __future__ import annotations

import math

import numpy as np
from agent_helpers import ORIGIN, T0_NS, config
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_ca.agent.tick import AgentCore, OwnReport, TickInput
from swarm_ca.io.capture import Sample
from swarm_ca.io.keys import Category, data_key

DT_S = 0.1
TICKS = 140


def report(pos: np.ndarray, course: float, fpa: float, speed: float, t: float) -> OwnReport:
    lat, lon, alt = ORIGIN.to_geodetic(pos[None, :])
    course, fpa, speed = float(course), float(fpa), float(speed)
    h = speed * math.cos(fpa)
    return OwnReport(
        lat_deg=float(lat[0]),
        lon_deg=float(lon[0]),
        alt_msl_m=float(alt[0]),
        vel_ned_mps=(h * math.cos(course), h * math.sin(course), -speed * math.sin(fpa)),
        stamp_ns=T0_NS + round(t * 1e9),
    )


@settings(max_examples=20, deadline=None)
@given(
    lost=st.lists(st.tuples(st.booleans(), st.booleans()), min_size=TICKS, max_size=TICKS),
    offset_rad=st.floats(-0.02, 0.02),
    dz_m=st.floats(-3.0, 3.0),
)
def test_opposite_senses_whatever_intents_are_lost(
    lost: list[tuple[bool, bool]], offset_rad: float, dz_m: float
) -> None:
    cores = [AgentCore(config(1), session=1), AgentCore(config(2), session=2)]
    pos = np.array([[0.0, -300.0, 50.0], [0.0, 300.0, 50.0 + dz_m]])
    course = np.array([0.0, math.pi + offset_rad])  # true course, clockwise from north
    fpa = np.zeros(2)
    speed = np.array([14.0, 14.0])
    inbox: list[list[Sample]] = [[], []]
    held: list[int | None] = [None, None]
    both_in_conflict = 0
    for k in range(TICKS):
        t = k * DT_S
        outs = []
        for i, core in enumerate(cores):
            inp = TickInput(
                now_ns=T0_NS + round(t * 1e9),
                own=report(pos[i], course[i], fpa[i], speed[i], t),
                samples=inbox[i],
            )
            outs.append(core.tick(inp))
        inbox = [[], []]
        for i, out in enumerate(outs):
            other = 1 - i
            for m in out.publish:
                if m.category == "intent" and lost[k][i]:
                    continue
                key = data_key("test", Category(m.category), m.entity_id)
                inbox[other].append(Sample(key, m.payload, T0_NS + round(t * 1e9)))
        d = [o.decision for o in outs]
        if d[0].in_conflict and d[1].in_conflict:
            both_in_conflict += 1
            assert d[0].sense == -d[1].sense != 0, (k, d[0].sense, d[1].sense)
        for i in range(2):
            if d[i].in_conflict:
                if held[i] is not None:
                    assert d[i].sense == held[i]
                held[i] = d[i].sense
            else:
                held[i] = None
        # Perfect tracking of each agent's own commands (ENU course counter-clockwise).
        for i in range(2):
            h = speed[i] * math.cos(fpa[i])
            pos[i] += DT_S * np.array(
                [h * math.sin(course[i]), h * math.cos(course[i]), speed[i] * math.sin(fpa[i])]
            )
            course[i] -= d[i].course_rate_radps * DT_S
            fpa[i] += d[i].fpa_rate_radps * DT_S
            speed[i] += d[i].accel_mps2 * DT_S
    assert both_in_conflict > 0
