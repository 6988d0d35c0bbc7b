"""Vertical coordination by id order: the rules block of swarm_ca.core.coordination.

Thesis rule (mult_uas_aa "Coordinate Commands"): every aircraft in conflict, in index order, each
call. Production rule: per conflict cluster, by vehicle id, latched for the encounter.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_ca.core import (
    AircraftMemory,
    AvoidanceParams,
    FleetMemory,
    Snapshot,
    Traffic,
    decide_own,
    fleet_step,
)
from swarm_ca.core.coordination import clusters, coordinate_vertical

DEFAULT = AvoidanceParams()
DT_S = 0.1
PROPERTY = settings(max_examples=60, deadline=None)
# (ids, in_conflict, cmd, edges, latched), the arguments of _coordinate and production_rule.
Graph = tuple[list[int], list[bool], list[float], list[tuple[int, int]], list[int]]


def _sign(x: float) -> int:
    return (x > 0.0) - (x < 0.0)


# ------------------------------------------------------------------------- literal ports
def thesis_rule(in_conflict: list[bool], cmd: list[float]) -> list[float]:
    """mult_uas_aa.m, "Coordinate Commands", line by line."""
    out = list(cmd)
    idx = [k for k, c in enumerate(in_conflict) if c]
    for jj in range(len(idx) - 1):
        primary = idx[jj]
        for other in idx[jj + 1 :]:
            if _sign(out[primary]) == _sign(out[other]):
                out[other] = -out[other]
    return out


def components(n: int, in_conflict: list[bool], edges: list[tuple[int, int]]) -> list[int]:
    """Connected components over the aircraft in conflict, by union-find (smallest index)."""
    parent = list(range(n))

    def root(a: int) -> int:
        while parent[a] != a:
            a = parent[a]
        return a

    for a, b in edges:
        if in_conflict[a] and in_conflict[b]:
            ra, rb = root(a), root(b)
            parent[max(ra, rb)] = min(ra, rb)
    return [root(i) if in_conflict[i] else -1 for i in range(n)]


def production_rule(
    ids: list[int],
    in_conflict: list[bool],
    cmd: list[float],
    edges: list[tuple[int, int]],
    latched: list[int],
) -> tuple[list[float], list[int]]:
    """The rules of coordination.py, scalar: clusters, latched first then by id, latches kept."""
    n = len(ids)
    out = list(cmd)
    sense = [latched[i] if latched[i] != 0 else _sign(cmd[i]) for i in range(n)]
    for i in range(n):
        if latched[i] != 0 and _sign(out[i]) == -latched[i]:
            out[i] = -out[i]
    label = components(n, in_conflict, edges)
    for g in sorted({v for v in label if v >= 0}):
        members = sorted(
            (i for i in range(n) if label[i] == g), key=lambda i: (latched[i] == 0, ids[i])
        )
        for a, primary in enumerate(members):
            for other in members[a + 1 :]:
                if sense[other] == sense[primary] and latched[other] == 0:
                    sense[other] = -sense[other]
                    out[other] = -out[other]
    return out, [sense[i] if in_conflict[i] else 0 for i in range(n)]


def _coordinate(
    ids: list[int],
    in_conflict: list[bool],
    cmd: list[float],
    edges: list[tuple[int, int]] | None,
    latched: list[int] | None,
) -> tuple[list[float], list[int], list[int]]:
    c = coordinate_vertical(
        np.array(ids, dtype=np.int64),
        np.array(in_conflict, dtype=np.bool_),
        np.array(cmd, dtype=np.float64),
        edges=None if edges is None else np.array(edges, dtype=np.int64).reshape(-1, 2),
        latched_sense=None if latched is None else np.array(latched, dtype=np.int64),
    )
    return c.fpa_rate_radps.tolist(), c.sense.tolist(), c.cluster.tolist()


# ------------------------------------------------------------------------------ thesis rule
@pytest.mark.parametrize(
    ("in_conflict", "cmd", "want"),
    [
        # Three aircraft all climbing: the first keeps it, then each later one alternates.
        ([True, True, True], [0.1, 0.2, 0.3], [0.1, -0.2, 0.3]),
        ([True, True, True], [-0.1, -0.2, -0.3], [-0.1, 0.2, -0.3]),
        ([True, True, True], [0.1, -0.2, 0.3], [0.1, -0.2, 0.3]),
        ([True, True, True], [0.1, 0.2, -0.3], [0.1, -0.2, 0.3]),
        ([True, True], [0.1, 0.1], [0.1, -0.1]),
        ([True, True], [0.1, -0.1], [0.1, -0.1]),
        # Aircraft not in conflict take no part and keep their command.
        ([True, False, True], [0.1, 0.2, 0.3], [0.1, 0.2, -0.3]),
        ([False, True, True, True], [0.5, -0.1, -0.1, -0.1], [0.5, -0.1, 0.1, -0.1]),
        # A zero command has sense 0: it flips only other zeros (which stay zero).
        ([True, True, True], [0.0, 0.2, 0.0], [0.0, 0.2, -0.0]),
    ],
)
def test_thesis_rule_examples(in_conflict: list[bool], cmd: list[float], want: list[float]) -> None:
    n = len(cmd)
    fpa, sense, _ = _coordinate(list(range(n)), in_conflict, cmd, None, None)
    assert fpa == want
    assert sense == [_sign(v) if c else 0 for v, c in zip(want, in_conflict, strict=True)]


def test_thesis_rule_is_recomputed_every_call() -> None:
    # Nothing is remembered: the same input gives the same output, another input its own.
    first = _coordinate([0, 1, 2], [True] * 3, [0.1, 0.2, 0.3], None, None)
    _coordinate([0, 1, 2], [True] * 3, [-0.1, -0.2, 0.3], None, None)
    assert _coordinate([0, 1, 2], [True] * 3, [0.1, 0.2, 0.3], None, None) == first
    assert _coordinate([0, 1, 2], [True] * 3, [-0.1, -0.2, 0.3], None, None)[0] == [
        -0.1,
        0.2,
        -0.3,
    ]


commands = st.floats(-1.0, 1.0, allow_subnormal=False) | st.just(0.0)


@PROPERTY
@given(st.lists(st.tuples(st.booleans(), commands), min_size=0, max_size=9))
def test_thesis_rule_matches_the_listing(rows: list[tuple[bool, float]]) -> None:
    in_conflict = [r[0] for r in rows]
    cmd = [r[1] for r in rows]
    fpa, sense, _ = _coordinate(list(range(len(rows))), in_conflict, cmd, None, None)
    want = thesis_rule(in_conflict, cmd)
    assert fpa == want
    assert sense == [_sign(v) if c else 0 for v, c in zip(want, in_conflict, strict=True)]


# -------------------------------------------------------------------------- production rule
@st.composite
def conflict_graphs(draw: st.DrawFn) -> Graph:
    n = draw(st.integers(0, 9))
    ids = draw(st.lists(st.integers(1, 2**32 - 1), min_size=n, max_size=n, unique=True))
    in_conflict = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    cmd = draw(st.lists(commands, min_size=n, max_size=n))
    pairs = [(a, b) for a in range(n) for b in range(n) if a != b]
    edges = draw(st.lists(st.sampled_from(pairs), max_size=12)) if pairs else []
    latched = draw(st.lists(st.sampled_from([0, 0, 0, 1, -1]), min_size=n, max_size=n))
    return ids, in_conflict, cmd, edges, latched


@PROPERTY
@given(conflict_graphs())
def test_clusters_are_connected_components(graph: Graph) -> None:
    _, in_conflict, _, edges, _ = graph
    n = len(in_conflict)
    got = clusters(
        np.array(in_conflict, dtype=np.bool_), np.array(edges, dtype=np.int64).reshape(-1, 2)
    )
    assert got.tolist() == components(n, in_conflict, edges)


@PROPERTY
@given(conflict_graphs())
def test_production_rule_matches_its_rules_block(graph: Graph) -> None:
    ids, in_conflict, cmd, edges, latched = graph
    fpa, sense, _ = _coordinate(ids, in_conflict, cmd, edges, latched)
    want_fpa, want_sense = production_rule(ids, in_conflict, cmd, edges, latched)
    assert fpa == want_fpa
    assert sense == want_sense


@st.composite
def large_clusters(draw: st.DrawFn) -> Graph:
    """Up to 60 aircraft, mostly in conflict, in a few dense clusters.

    Zero commands of both signs, and many zero and latched senses.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(0, 60))
    ids = (rng.permutation(10 * n + 1)[:n] + 1).tolist()
    in_conflict = (rng.random(n) < 0.85).tolist()
    cmd = rng.normal(0.0, 0.1, n)
    cmd[rng.random(n) < 0.3] = 0.0
    cmd[rng.random(n) < 0.15] = -0.0
    group = rng.integers(0, max(1, n // 15), n)
    edges = [
        (int(a), int(b))
        for a in range(n)
        for b in range(n)
        if a != b and group[a] == group[b] and rng.random() < 0.2
    ]
    latched = rng.choice([0, 0, 0, 1, -1], n).tolist()
    return ids, in_conflict, cmd.tolist(), edges, latched


@settings(max_examples=100, deadline=None)
@given(large_clusters())
def test_production_rule_matches_its_rules_block_bit_for_bit_in_large_clusters(
    graph: Graph,
) -> None:
    # One pass per cluster against the listing's visit of every pair: the same senses, and
    # the same commands down to the sign of a zero.
    ids, in_conflict, cmd, edges, latched = graph
    fpa, sense, _ = _coordinate(ids, in_conflict, cmd, edges, latched)
    want_fpa, want_sense = production_rule(ids, in_conflict, cmd, edges, latched)
    assert [math.copysign(1.0, v) for v in fpa] == [math.copysign(1.0, v) for v in want_fpa]
    assert fpa == want_fpa
    assert sense == want_sense


@PROPERTY
@given(conflict_graphs())
def test_final_sense_follows_from_own_command_and_lower_ids(graph: Graph) -> None:
    # Each aircraft's final sense is a function of its own command (or latch) and the final
    # senses of the members visited before it (the latched ones, then the lower-id unlatched
    # ones), and of nothing else.
    ids, in_conflict, cmd, edges, latched = graph
    _, sense, label = _coordinate(ids, in_conflict, cmd, edges, latched)

    def order(j: int) -> tuple[bool, int]:
        return (latched[j] == 0, ids[j])

    for i in range(len(ids)):
        if not in_conflict[i]:
            assert sense[i] == 0
            continue
        lower = sorted(
            (j for j in range(len(ids)) if label[j] == label[i] and order(j) < order(i)),
            key=order,
        )
        s = latched[i] if latched[i] != 0 else _sign(cmd[i])
        if latched[i] == 0:
            for j in lower:
                if sense[j] == s:
                    s = -s
        assert sense[i] == s
        # Changing the commands of every aircraft visited later leaves this one's sense alone.
        higher = {j for j in range(len(ids)) if order(j) > order(i)}
        cmd2 = [-v - 0.5 if j in higher else v for j, v in enumerate(cmd)]
        assert _coordinate(ids, in_conflict, cmd2, edges, latched)[1][i] == sense[i]


def test_clusters_are_visited_by_vehicle_id_not_by_row() -> None:
    # Rows hold ids 30, 10, 20; all climb. Id 10 keeps its climb, 20 flips, 30 flips back.
    fpa, sense, label = _coordinate(
        [30, 10, 20], [True] * 3, [0.3, 0.1, 0.2], [(0, 1), (2, 1)], [0, 0, 0]
    )
    assert sense == [1, 1, -1]
    assert fpa == [0.3, 0.1, -0.2]
    assert len(set(label)) == 1


def test_an_edge_listed_by_either_side_joins_a_cluster() -> None:
    # Only aircraft 0 lists 1 (one direction); 2 is in conflict with nobody cooperative.
    _, sense, label = _coordinate([1, 2, 3], [True] * 3, [0.1, 0.1, 0.1], [(0, 1)], [0, 0, 0])
    assert label[0] == label[1] != label[2]
    assert sense == [1, -1, 1]


def test_two_clusters_coordinate_independently() -> None:
    # Pairs (1, 3) and (2, 4), all climbing. The production coordinates each pair; the thesis
    # rule would take all four as one group in id order (+, -, +, -).
    ids, conflict, cmd = [1, 2, 3, 4], [True] * 4, [0.1, 0.2, 0.3, 0.4]
    _, sense, label = _coordinate(ids, conflict, cmd, [(0, 2), (3, 1)], [0, 0, 0, 0])
    assert sense == [1, 1, -1, -1]
    assert label[0] == label[2] != label[1] == label[3]
    assert _coordinate(ids, conflict, cmd, None, None)[1] == [1, -1, 1, -1]


def test_latched_senses_are_never_flipped() -> None:
    # Aircraft 2 has latched a climb; aircraft 1 climbs too. Neither flips aircraft 2.
    fpa, sense, _ = _coordinate([1, 2], [True, True], [0.1, 0.2], [(0, 1)], [0, 1])
    assert sense[1] == 1
    assert fpa[1] == 0.2
    # A latched aircraft flies its latched sense even when its own command turned round.
    fpa, sense, _ = _coordinate([1, 2], [True, True], [0.1, -0.2], [(0, 1)], [-1, 1])
    assert sense == [-1, 1]
    assert fpa == [-0.1, 0.2]


def test_a_non_finite_command_has_no_sense() -> None:
    # A NaN command (the step replaces it by zero later and counts it as degenerate) neither
    # latches a sense nor flips the others: it reads as "no sense", as the listing's sign does.
    ids = [1, 2, 3]
    cmd = [math.nan, 0.1, 0.1]
    fpa, sense, _ = _coordinate(ids, [True] * 3, cmd, [(0, 1), (1, 2)], [0, 0, 0])
    want_fpa, want_sense = production_rule(ids, [True] * 3, cmd, [(0, 1), (1, 2)], [0, 0, 0])
    assert sense == want_sense == [0, 1, -1]
    assert math.isnan(fpa[0])
    assert fpa[1:] == want_fpa[1:] == [0.1, -0.1]
    inf_cmd = [math.inf, -math.inf, 0.2]
    fpa, sense, _ = _coordinate(ids, [True] * 3, inf_cmd, None, None)
    assert fpa == thesis_rule([True] * 3, inf_cmd)
    assert sense == [_sign(v) for v in fpa] == [1, -1, 1]


def test_zero_vertical_commands() -> None:
    # In conflict with a zero vertical command: no sense, and nothing to flip for the others.
    fpa, sense, _ = _coordinate([1, 2, 3], [True] * 3, [0.0, 0.2, 0.0], [(0, 1), (1, 2)], [0] * 3)
    assert sense == [0, 1, 0]
    assert [abs(v) for v in fpa] == [0.0, 0.2, 0.0]


def test_pair_latched_at_different_times_keeps_opposite_senses() -> None:
    # Tick 1: aircraft 1 is in conflict without a vertical command (e.g. its vertical plane is
    # in conflict without a usable bound, CORRECTIONS K15), aircraft 2 climbs and latches.
    # Tick 2: aircraft 1 now has a climb command. DESIGN.md section 4: the lower id keeps its
    # sense and a higher id whose sense matches flips; latching is there so that a sense never
    # flip-flops. Either way the pair must not end up climbing together.
    ids, edges = [1, 2], [(0, 1)]
    _, sense1, _ = _coordinate(ids, [True, True], [0.0, 0.0016], edges, [0, 0])
    assert sense1 == [0, 1]
    _, sense2, _ = _coordinate(ids, [True, True], [0.0028, 0.0018], edges, sense1)
    assert sense2[0] == -sense2[1]


# ---------------------------------------------------------------- production over time
def _fly_pair(
    pos: np.ndarray,
    course: np.ndarray,
    speed: np.ndarray,
    ids: list[int],
    ticks: int,
    params: AvoidanceParams = DEFAULT,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Fly aircraft with fleet_step; per tick (in_conflict, senses, fpa commands)."""
    fpa = np.zeros(len(ids))
    memory = FleetMemory.empty()
    out = []
    for _ in range(ticks):
        snap = Snapshot.of(Traffic.create(ids, pos, speed, course, fpa))
        memory, fd = fleet_step(memory, snap, params)
        out.append((fd.in_conflict.copy(), fd.flags[:, 5].copy(), fd.fpa_rate_radps.copy()))
        cos_g = np.cos(fpa)
        vel = np.column_stack(
            (speed * cos_g * np.cos(course), speed * cos_g * np.sin(course), speed * np.sin(fpa))
        )
        pos = pos + DT_S * vel
        course = course + DT_S * fd.course_rate_radps
        fpa = fpa + DT_S * fd.fpa_rate_radps
        speed = speed + DT_S * fd.accel_mps2
    return out


PERTURBED_HEAD_ON = (np.array([[-180.0, 0.0, 0.0], [180.0, 4.0, 1.5]]), 0.01, (14.0, 15.0))


@pytest.mark.parametrize("ids", [[1, 2], [9, 4]])
def test_sense_is_latched_until_the_aircraft_leaves_conflict(ids: list[int]) -> None:
    # A slightly perturbed head-on (no exact tie), without the latch hold (fleet rule 9): each
    # aircraft keeps the sense it latched on entering the conflict, and drops it when the
    # conflict ends.
    pos, offset, speeds = PERTURBED_HEAD_ON
    hist = _fly_pair(
        pos,
        np.array([0.0, math.pi + offset]),
        np.array(speeds),
        ids,
        200,
        replace(DEFAULT, latch_hold_margin=None),
    )
    for k in range(2):
        assert any(c[k] for c, _, _ in hist), "no conflict"
        for t, (conflict, sense, fpa) in enumerate(hist):
            if not conflict[k]:
                assert sense[k] == 0
                continue
            # Within one stretch of conflict the sense never changes; commands follow it.
            assert sense[k] != 0
            if t > 0 and hist[t - 1][0][k]:
                assert sense[k] == hist[t - 1][1][k]
            assert fpa[k] == 0.0 or _sign(float(fpa[k])) == sense[k]
    # Opposite senses, the lower id keeping its own.
    both = [s for c, s, _ in hist if c.all()]
    assert both
    assert all(s[0] == -s[1] for s in both)


@pytest.mark.parametrize("ids", [[1, 2], [9, 4]])
def test_latch_hold_keeps_the_sense_until_the_encounter_is_over(ids: list[int]) -> None:
    # The same encounter with the default latch hold (fleet rule 9): once latched, a sense
    # outlasts the end of the conflict while the other aircraft is still to pass within the
    # hold band, never changes meanwhile, and is released once the encounter is over.
    pos, offset, speeds = PERTURBED_HEAD_ON
    hist = _fly_pair(pos, np.array([0.0, math.pi + offset]), np.array(speeds), ids, 300)
    for k in range(2):
        senses = [int(s[k]) for _, s, _ in hist]
        first = next(t for t, (c, _, _) in enumerate(hist) if c[k])
        assert all(v == 0 for v in senses[:first])
        latched = senses[first]
        assert latched != 0
        held = [t for t in range(first, len(hist)) if senses[t] != 0]
        # One stretch of the latched sense, released before the end of the run.
        assert held == list(range(first, held[-1] + 1))
        assert {senses[t] for t in held} == {latched}
        assert held[-1] < len(hist) - 1
        # It outlived the conflict: some tick holds the sense without being in conflict.
        assert any(not hist[t][0][k] for t in held)
        for t in held:
            fpa = hist[t][2]
            assert fpa[k] == 0.0 or _sign(float(fpa[k])) == latched
    both = [s for c, s, _ in hist if c.all()]
    assert both
    assert all(s[0] == -s[1] for s in both)


def test_crossing_pair_never_climbs_together() -> None:
    # A 60-degree crossing at 8 and 18 m/s, 2 m apart in height. Aircraft 1 enters the conflict
    # with a zero vertical command (aircraft 2 is 25 m behind its abeam line: the own-ship is
    # inside the projected vertical rectangle, K15), aircraft 2 latches a climb; 0.7 s later
    # aircraft 1 gets a climb command too. With a plain id order neither would flip (the lower
    # id keeps its sense, the latched higher id cannot flip); latched aircraft go first.
    ang = math.radians(60.0)
    pos = np.array([[-200.0, 0.0, 0.0], [-450.0 * math.cos(ang), -450.0 * math.sin(ang), -2.0]])
    hist = _fly_pair(pos, np.array([0.0, ang]), np.array([8.0, 18.0]), [1, 2], 60)
    same = [t for t, (c, s, _) in enumerate(hist) if c.all() and s[0] == s[1] != 0]
    assert same == [], f"both aircraft in conflict with the same vertical sense at ticks {same}"


# ---------------------------------------------------------------- decentralised, lost messages
N_TICKS = 100


@settings(max_examples=25, deadline=None)
@given(
    delivered=st.lists(st.tuples(st.booleans(), st.booleans()), min_size=N_TICKS, max_size=N_TICKS),
    heading_offset_rad=st.floats(-0.03, 0.03),
    lateral_m=st.floats(-8.0, 8.0),
    dz_m=st.floats(-4.0, 4.0),
    speeds_mps=st.tuples(st.floats(10.0, 18.0), st.floats(10.0, 18.0)),
    half_range_m=st.floats(150.0, 200.0),
    ids=st.sampled_from([(1, 2), (2, 1), (7, 3)]),
)
def test_head_on_pair_reaches_opposite_senses_despite_lost_intents(
    delivered: list[tuple[bool, bool]],
    heading_offset_rad: float,
    lateral_m: float,
    dz_m: float,
    speeds_mps: tuple[float, float],
    half_range_m: float,
    ids: tuple[int, int],
) -> None:
    # Two agents, each calling decide_own every tick; the other's flags (its Intent) are
    # delivered or lost at random.
    a, b = ids
    pos = np.array([[-half_range_m, 0.0, 0.0], [half_range_m, lateral_m, dz_m]])
    course = np.array([0.0, math.pi + heading_offset_rad])
    speed = np.array(speeds_mps)
    fpa = np.zeros(2)
    memory = {a: AircraftMemory(), b: AircraftMemory()}
    both = 0
    for tick in range(N_TICKS):
        snap = Snapshot.of(Traffic.create([a, b], pos, speed, course, fpa))
        out = {}
        for vid, other, ok in ((a, b, delivered[tick][0]), (b, a, delivered[tick][1])):
            neighbours = {other: memory[other].flags} if ok else {}
            out[vid] = decide_own(memory[vid], snap, vid, neighbours=neighbours, params=DEFAULT)
        memory = {vid: out[vid][0] for vid in (a, b)}
        da, db = out[a][1], out[b][1]
        if da.in_conflict and db.in_conflict:
            both += 1
            assert da.flags.sense != 0
            assert da.flags.sense == -db.flags.sense
        cmd = np.array([[d.course_rate_radps, d.fpa_rate_radps, d.accel_mps2] for d in (da, db)])
        cos_g = np.cos(fpa)
        vel = np.column_stack(
            (speed * cos_g * np.cos(course), speed * cos_g * np.sin(course), speed * np.sin(fpa))
        )
        pos = pos + DT_S * vel
        course = course + DT_S * cmd[:, 0]
        fpa = fpa + DT_S * cmd[:, 1]
        speed = speed + DT_S * cmd[:, 2]
    assert both > 0
