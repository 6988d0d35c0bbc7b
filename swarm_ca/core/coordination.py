"""Vertical coordination of cooperative aircraft by vehicle-id order (no units).

Rules (the only place they live; every entry point calls :func:`coordinate_vertical`):

1. Only cooperative aircraft in conflict take part. Non-cooperative intruders never do.
2. Aircraft are grouped into clusters. Thesis rule: every aircraft in conflict forms one group.
   Production rule: a cluster is a connected component of the graph whose edges join i and j
   when either lists the other as conflicting.
3. Within a group the aircraft are visited in order. Thesis: their index in the call.
   Production: first the aircraft whose sense is already latched, then the others, each part in
   increasing vehicle id. Each one in turn is the *primary*.
4. Every later aircraft of the group whose vertical sense equals the primary's flips its
   vertical command (the lower id keeps its sense), unless its sense is latched.
5. An aircraft's sense is its latched sense if it has one, else the sign of its own command.
6. Production only: a non-zero sense reached this way is latched and kept while the aircraft
   stays in conflict; it is never flipped. The thesis recomputes every call and latches nothing.

Why the latched aircraft go first (production): aircraft enter a conflict at different ticks,
and an aircraft may be in conflict with a zero vertical command (no sense yet). With a plain
id order, a lower id that takes its sense after a higher id latched the same one would keep it,
and the latched higher id could not flip: both would climb. Visiting the latched ones first
makes a newcomer take the opposite of what its cluster has already committed to.

Because each primary's sense is final when it is visited (rule 4 only changes later aircraft),
an aircraft's final sense follows from its own command and the final senses of the members
visited before it: the latched ones and the lower-id unlatched ones. This is what lets a
decentralised agent reach the ground station's sense from its neighbours' published (latched)
senses and a fresh evaluation of the others (see ``swarm_ca.core.fleet``).

References
----------
Smith 2009, Ch. III §2 (Table 3-3) and App. H ``mult_uas_aa`` ("Coordinate Commands").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Coordination:
    """Result of :func:`coordinate_vertical`, one entry per aircraft."""

    fpa_rate_radps: FloatArray
    """Vertical commands after the flips."""
    sense: IntArray
    """-1 descend, +1 climb, 0 none; for aircraft not in conflict 0."""
    cluster: IntArray
    """Cluster label (the smallest member's position in ``order_key`` order); -1 if none."""


def clusters(in_conflict: BoolArray, edges: IntArray) -> IntArray:
    """Connected components of the conflict graph over aircraft in conflict.

    Parameters
    ----------
    in_conflict : ndarray of bool, shape (n,)
    edges : ndarray of int, shape (E, 2)
        Aircraft index pairs (i lists j as conflicting, or j lists i).

    Returns
    -------
    ndarray of int, shape (n,)
        A label per aircraft in conflict (the smallest index of its component), -1 otherwise.
    """
    n = in_conflict.shape[0]
    label = np.where(in_conflict, np.arange(n), n).astype(np.int64)
    if edges.size:
        e = edges[in_conflict[edges[:, 0]] & in_conflict[edges[:, 1]]]
        a, b = e[:, 0], e[:, 1]
        # Min-label propagation with pointer jumping; converges in O(log diameter) rounds.
        while True:
            new = label.copy()
            np.minimum.at(new, a, label[b])
            np.minimum.at(new, b, label[a])
            inside = new < n
            new[inside] = new[new[inside]]
            if np.array_equal(new, label):
                break
            label = new
    return np.where(in_conflict, label, -1)


def coordinate_vertical(
    order_key: IntArray,
    in_conflict: BoolArray,
    fpa_rate_radps: FloatArray,
    *,
    edges: IntArray | None,
    latched_sense: IntArray | None,
) -> Coordination:
    """Apply the vertical-coordination rules of this module.

    Parameters
    ----------
    order_key : ndarray of int, shape (n,)
        Visiting order within a group (thesis: the index; production: the vehicle id).
    in_conflict : ndarray of bool, shape (n,)
    fpa_rate_radps : ndarray of float, shape (n,)
        Each aircraft's own vertical command before coordination.
    edges : ndarray of int, shape (E, 2), or None
        Conflict-graph edges (production rule 2); None puts every aircraft in conflict in one
        group (thesis).
    latched_sense : ndarray of int, shape (n,), or None
        Senses latched earlier in the encounter (0: none); None latches nothing (thesis).

    Returns
    -------
    Coordination
    """
    n = order_key.shape[0]
    cmd = fpa_rate_radps.astype(np.float64, copy=True)
    if edges is None:
        label = np.where(in_conflict, 0, -1).astype(np.int64)
    else:
        label = clusters(in_conflict, edges)
    latched = (
        np.zeros(n, dtype=np.int64) if latched_sense is None else latched_sense.astype(np.int64)
    )
    # The sign of each own command; a non-finite (NaN) command has none.
    own_sign = np.sign(np.where(np.isnan(cmd), 0.0, cmd)).astype(np.int64)
    sense = np.where(latched != 0, latched, own_sign)
    # A latched aircraft flies its latched sense (rule 5).
    flip_to_latch = (latched != 0) & (own_sign != 0) & (own_sign != latched)
    cmd = np.where(flip_to_latch, -cmd, cmd)
    # Every group's members in one sort: by group, then (rule 3) latched first (production),
    # each part by id; the thesis latches nothing.
    grouped = np.flatnonzero(label >= 0)
    grouped = grouped[
        np.lexsort((order_key[grouped], latched[grouped] == 0, label[grouped]))
    ].tolist()
    group_of = label[grouped].tolist()
    sense_l, latched_l, cmd_l = sense.tolist(), latched.tolist(), cmd.tolist()
    # Rule 4 in one pass per group. The primaries before a member have their final senses; an
    # unlatched member with a sense flips at each one equal to its current sense, so after any
    # non-zero primary its sense is that primary's opposite: its final sense is the opposite of
    # the last non-zero primary's (its own if there is none), its command flipped as often
    # (the sign of final over initial sense). A member without a sense "flips" (0 to 0, the
    # command's zero changing sign) at every primary without one. The same as visiting every
    # pair in order (tests/core/test_coordination.py), in O(members).
    last_nonzero, zeros_before = 0, 0
    for k, member in enumerate(grouped):
        if k and group_of[k] != group_of[k - 1]:
            last_nonzero, zeros_before = 0, 0
        s0 = sense_l[member]
        if latched_l[member] == 0:
            if s0 != 0:
                final = -last_nonzero if last_nonzero != 0 else s0
                if final != s0:
                    cmd_l[member] = -cmd_l[member]
                sense_l[member] = final
            elif zeros_before % 2:
                cmd_l[member] = -cmd_l[member]
        if sense_l[member] != 0:
            last_nonzero = sense_l[member]
        else:
            zeros_before += 1
    sense = np.where(in_conflict, np.array(sense_l, dtype=np.int64), 0)
    return Coordination(np.array(cmd_l, dtype=np.float64), sense.astype(np.int64), label)
