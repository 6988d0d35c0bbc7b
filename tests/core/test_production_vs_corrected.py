"""The production layer with every option off is the corrected algorithm (oracle vectors).

``AvoidanceParams.options_off`` switches off pruning, the tie rule, the minimum-speed rule and the
command limits. What is left must reproduce the oracle's corrected mode (``ccaa_fixes('all')``,
``outputs_corrected`` of ``tests/oracle/vectors``) on every robust case (``fragile_corrected ==
0``), with the oracle's comparison rules: discrete fields exactly, everything else within
1e-9 + 1e-9 |ref|.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from oracle_vectors import load_cases

from swarm_ca.core import (
    AvoidanceParams,
    FleetMemory,
    Snapshot,
    Traffic,
    evaluate,
    fleet_step,
)

CC_PN_AA = load_cases("cc_pn_aa.json")
MULT_RANDOM = load_cases("mult_uas_aa_random.json")


def _robust(cases: list[dict[str, Any]]) -> list[int]:
    return [k for k, c in enumerate(cases) if not c["fragile_corrected"]]


def _vec(x: Any) -> np.ndarray:
    """A vector field of the oracle files (a bare number is a length-1 vector)."""
    return np.atleast_1d(np.asarray(x, dtype=float)).ravel()


def _close(got: np.ndarray | float, ref: np.ndarray | float) -> bool:
    g, r = np.asarray(got, dtype=float), np.asarray(ref, dtype=float)
    return bool(g.shape == r.shape and np.all(np.abs(g - r) <= 1e-9 + 1e-9 * np.abs(r)))


def test_the_robust_cases_are_most_of_the_files() -> None:
    # The filter below must not silently drop the files (the vendored sample: 375 cases each,
    # none fragile in the corrected mode).
    for cases in (CC_PN_AA, MULT_RANDOM):
        assert len(cases) >= 100
        assert len(_robust(cases)) >= 0.9 * len(cases)


# --------------------------------------------------------------------------- cc_pn_aa
@pytest.mark.parametrize("case_no", _robust(CC_PN_AA))
def test_decision_before_coordination_is_corrected_cc_pn_aa(case_no: int) -> None:
    case = CC_PN_AA[case_no]
    inp, ref = case["inputs"], case["outputs_corrected"]
    n_int = _vec(inp["x_F"]).shape[0]
    # The own-ship is aircraft 1; the intruders are tracks 1..Ni in vector order (the production
    # orders each own-ship's intruders aircraft first, then tracks, each by id). cc_pn_aa takes
    # psi = -alpha + pi/2 (clockwise from north) and psidot = -alphadot.
    own = Traffic.create(
        [1],
        [[inp["x_O"], inp["y_O"], inp["z_O"]]],
        [inp["V_O"]],
        [-inp["psi0"] + math.pi / 2.0],
        [inp["gamma0"]],
        [inp["vdot"]],
    )
    tracks = Traffic.create(
        np.arange(1, n_int + 1),
        np.stack((_vec(inp["x_F"]), _vec(inp["y_F"]), _vec(inp["z_F"])), axis=1),
        _vec(inp["V_F"]),
        -_vec(inp["psiF"]) + math.pi / 2.0,
        _vec(inp["gammaF"]),
        _vec(inp["vfdot"]),
        -_vec(inp["psidF"]),
        _vec(inp["gammadF"]),
    )
    flags = np.array(
        [[int(inp[k]) for k in ("Fv", "Fe", "Fev", "Ff", "Ffv")] + [0]], dtype=np.int64
    )
    params = AvoidanceParams.options_off(
        dmax_m=1e12, r_lat_m=float(inp["Rl"]), vo_m=float(inp["VO"])
    )
    d = evaluate(Snapshot.of(own, tracks), np.array([0]), flags, params).decisions

    assert _close(-d.course_rate_radps[0], ref["psidotc"])
    assert _close(d.fpa_rate_radps[0], ref["gamdotc"])
    assert _close(d.accel_mps2[0], ref["acc"])
    got_flags = [int(v[0]) for v in (d.violation, d.evasion_h, d.evasion_v, d.bound_h, d.bound_v)]
    ref_flags = [int(ref[k]) for k in ("violation", "evasion", "evasionv", "flag", "flagv")]
    assert got_flags == ref_flags
    assert int(d.conflict[0]) == int(ref["conflict"])
    assert (np.flatnonzero(d.listed_h) + 1).tolist() == _vec(ref["cflct_int"]).astype(int).tolist()
    assert (np.flatnonzero(d.listed_v) + 1).tolist() == (
        _vec(ref["cflct_intv"]).astype(int).tolist()
    )


# --------------------------------------------------------------------------- mult_uas_aa
# What can be compared with the corrected mult_uas_aa, on single calls from cleared state:
#
# - The horizontal command and the acceleration (alphadotc, vdotc), the conflict flag after the
#   DMAX gate, the Kestrel heading-rate and speed commands (pdcK, vcK) and the conflict lists
#   (cflct_array, cflct_arrayv): exactly, for every case. The production gate is the corrected
#   K4 gate, and coordination changes none of these.
# - The flight-path-angle command before coordination: coordination only flips signs, so its
#   magnitude equals |gammadotc| for every aircraft.
# - The coordinated gammadotc and the pitch command tcK: exactly where the two coordination rules
#   coincide. The thesis coordinates every aircraft in conflict as one group in index order; the
#   production coordinates each conflict cluster (a connected component of "lists as
#   conflicting") by vehicle id, and latches. From cleared state nothing is latched, and with
#   vehicle id = index + 1 the two rules give the same result whenever the aircraft in conflict
#   form at most one cluster. Clusters here are computed from the oracle's own lists.
# - Where there are several clusters, the production must equal the thesis rule applied to each
#   cluster separately (checked with a literal port of the rule, below).
# - The partners reported by fleet_step: the oracle keeps cc_pn_aa's lists even when the DMAX
#   gate then clears the conflict (CORRECTIONS "Not corrected"); the production reports partners
#   only for aircraft still in conflict. Before the gate, the production may screen out an
#   aircraft whose conflicts all lie beyond DMAX (its decision then reads "clear"), so the lists
#   of gated aircraft are compared only where the production built them.


def _mult_snapshot(case: dict[str, Any]) -> tuple[Snapshot, AvoidanceParams]:
    inp = case["inputs"]
    n, m = int(case["nuas"]), int(case["nnoncoop"])
    aircraft = Traffic.create(
        np.arange(1, n + 1),
        np.stack((_vec(inp["x_ALL"]), _vec(inp["y_ALL"]), _vec(inp["z_ALL"])), axis=1),
        _vec(inp["V_ALL"]),
        _vec(inp["alpha_ALL"]),
        _vec(inp["gamma_ALL"]),
        _vec(inp["vdot_ALL"]),
        _vec(inp["alphadot_ALL"]),
        _vec(inp["gammadot_ALL"]),
    )
    if m:
        nc = inp["noncoop"]
        tracks = Traffic.create(
            np.arange(1, m + 1),
            np.stack((_vec(nc["x"]), _vec(nc["y"]), _vec(nc["z"])), axis=1),
            _vec(nc["V"]),
            _vec(nc["beta"]),
            _vec(nc["chi"]),
            _vec(nc["vdot"]),
            _vec(nc["betadot"]),
            _vec(nc["chidot"]),
        )
    else:
        tracks = Traffic.empty()
    params = AvoidanceParams.options_off(
        dmax_m=float(inp["DMAX"]),
        r_lat_m=float(inp["Rl"]),
        vo_m=float(inp["VO"]),
        dt_s=float(inp["dt"]),
    )
    return Snapshot(aircraft, tracks), params


def _oracle_lists(case: dict[str, Any], key: str) -> list[list[int]]:
    """Per UAS, its block of ``cflct_array``/``cflct_arrayv`` without the zero padding."""
    n, m = int(case["nuas"]), int(case["nnoncoop"])
    block = n - 1 + m
    flat = _vec(case["outputs_corrected"][key]).astype(int).tolist()
    return [[v for v in flat[j * block : (j + 1) * block] if v != 0] for j in range(n)]


def _oracle_entry(kind: int, target_row: int, target_id: int) -> int:
    """A production pair in the oracle's terms: UAS as 1-based index, intruder m as -m."""
    return target_row + 1 if kind == 0 else -target_id


def _clusters(in_conflict: list[bool], lists: list[list[int]]) -> list[int]:
    """Connected components over the aircraft in conflict (edges: either lists the other)."""
    n = len(in_conflict)
    parent = list(range(n))

    def root(a: int) -> int:
        while parent[a] != a:
            a = parent[a]
        return a

    for i, lst in enumerate(lists):
        for v in lst:
            j = v - 1
            if v > 0 and in_conflict[i] and in_conflict[j]:
                parent[root(i)] = root(j)
    return [root(i) if in_conflict[i] else -1 for i in range(n)]


def _thesis_rule(cmds: list[float]) -> list[float]:
    """mult_uas_aa "Coordinate Commands", literally: sequential flips in index order."""
    out = list(cmds)
    for a in range(len(out) - 1):
        for b in range(a + 1, len(out)):
            if np.sign(out[a]) == np.sign(out[b]):
                out[b] = -out[b]
    return out


@pytest.mark.parametrize("case_no", _robust(MULT_RANDOM))
def test_fleet_step_options_off_is_corrected_mult_uas_aa(case_no: int) -> None:
    case = MULT_RANDOM[case_no]
    ref = case["outputs_corrected"]
    snap, params = _mult_snapshot(case)
    n = len(snap.aircraft)
    rows = np.arange(n)
    memory, fd = fleet_step(FleetMemory.empty(), snap, params)
    ev = evaluate(snap, rows, np.zeros((n, 6), dtype=np.int64), params)

    assert fd.degenerate == 0
    assert _close(fd.course_rate_radps, _vec(ref["alphadotc"]))
    assert _close(fd.accel_mps2, _vec(ref["vdotc"]))
    assert fd.in_conflict.tolist() == (_vec(ref["conflict"]) >= 1).tolist()
    assert _close(fd.kestrel[:, 0], _vec(ref["pdcKOUT"]))
    assert _close(fd.kestrel[:, 2], _vec(ref["vcKOUT"]))
    # Coordination flips signs only.
    assert _close(np.abs(ev.fpa_rate), np.abs(_vec(ref["gammadotc"])))
    assert _close(np.abs(fd.fpa_rate_radps), np.abs(_vec(ref["gammadotc"])))

    # Conflict lists before the gate, in the oracle's terms and order. An aircraft whose command
    # the DMAX gate cancels may have been screened out before its cones were built
    # (GuidanceOptions.screen_range_m): its decision before the gate then reads "clear".
    d = ev.decisions
    conflict = _vec(ref["conflict"]) >= 1
    for key, listed in (("cflct_array", d.listed_h), ("cflct_arrayv", d.listed_v)):
        got: list[list[int]] = [[] for _ in range(n)]
        for k in np.flatnonzero(listed).tolist():
            i = int(ev.pair_seg[k])
            kind, target = int(ev.pair_kind[k]), int(ev.pair_target[k])
            tid = int(snap.tracks.ids[target]) if kind == 1 else 0
            got[i].append(_oracle_entry(kind, target, tid))
        want = _oracle_lists(case, key)
        for i in range(n):
            if conflict[i] or got[i]:
                assert got[i] == want[i], (key, i)

    # Partners reported after the gate: the union of both lists, for aircraft in conflict only.
    lists_h, lists_v = _oracle_lists(case, "cflct_array"), _oracle_lists(case, "cflct_arrayv")
    for i in range(n):
        dec = fd.for_vehicle(i + 1)
        want_p = sorted(set(lists_h[i]) | set(lists_v[i])) if conflict[i] else []
        got_p = sorted([*dec.conflict_vehicle_ids, *(-t for t in dec.conflict_track_ids)])
        assert got_p == want_p

    # Coordinated commands.
    lists = [sorted(set(lists_h[i]) | set(lists_v[i])) for i in range(n)]
    label = _clusters(conflict.tolist(), lists)
    groups = sorted({g for g in label if g >= 0})
    gamma_ref = _vec(ref["gammadotc"])
    if len(groups) <= 1:
        assert _close(fd.fpa_rate_radps, gamma_ref)
        assert _close(fd.kestrel[:, 1], _vec(ref["tcKOUT"]))
    else:
        # Several clusters: the thesis rule within each one, on the uncoordinated commands.
        want_fpa = ev.fpa_rate.copy()
        for g in groups:
            members = [i for i in range(n) if label[i] == g]
            for i, v in zip(
                members, _thesis_rule([float(ev.fpa_rate[i]) for i in members]), strict=True
            ):
                want_fpa[i] = v
        np.testing.assert_array_equal(fd.fpa_rate_radps, want_fpa)
        gamma0 = snap.aircraft.fpa_rad
        assert _close(fd.kestrel[conflict, 1], (gamma0 + want_fpa * params.dt_s)[conflict])
    # Non-conflicting aircraft fly on: no command, pitch = their flight-path angle.
    free = ~conflict
    assert np.all(fd.fpa_rate_radps[free] == 0.0)
    assert _close(fd.kestrel[free, 1], _vec(ref["tcKOUT"])[free])
    assert memory.flags[free, 5].tolist() == [0] * int(free.sum())


def test_multi_cluster_cases_exist() -> None:
    # The several-cluster branch above must be exercised by the stored cases.
    count = 0
    for k in _robust(MULT_RANDOM):
        case = MULT_RANDOM[k]
        conflict = (_vec(case["outputs_corrected"]["conflict"]) >= 1).tolist()
        lh, lv = _oracle_lists(case, "cflct_array"), _oracle_lists(case, "cflct_arrayv")
        lists = [sorted(set(a) | set(b)) for a, b in zip(lh, lv, strict=True)]
        count += len({g for g in _clusters(conflict, lists) if g >= 0}) > 1
    assert count >= 3
