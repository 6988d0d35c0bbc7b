"""What an operator is shown of a decision: each own-ship's active aggregate cone (local ENU, rad).

Nothing here builds a cone: the bounds are read from the production pipeline itself
(:func:`swarm_ca.core.fleet.evaluate`, whose :class:`~swarm_ca.core.avoidance.Decisions` carry the
aggregated cones of both planes in ``horizontal``/``vertical``), so what is drawn is what decided.

Rules
-----
1. An own-ship has active bounds only while the evaluation finds it in conflict (after the DMAX
   gate, the same ``in_conflict`` as :func:`~swarm_ca.core.fleet.fleet_step`); an own-ship that is
   clear has none, whatever cones it has.
2. A plane's active cone is the aggregate (union) cone that contains the own velocity in that
   plane: the course in the horizontal plane, the flight-path angle in the vertical plane of the
   own heading. Since the aggregate is the union of its members, it contains the velocity exactly
   when one of its members does, which is the pipeline's own per-cone test
   (``PlaneTrace.own_cone_has_heading``). Aggregate cones are disjoint, so there is at most one;
   on touching bounds the first in the pipeline's order is taken.
3. A plane can be in conflict without a usable cone (inside the protection circle or rectangle,
   or a cone covering the whole circle, CORRECTIONS O2/K7/K15), and a latched evasion keeps a
   plane evading after its cone has let the velocity go: that plane then has no bounds (NaN).
4. Bounds are the counter-clockwise arc from ``dn`` to ``up``: ``dn`` is wrapped into
   [-pi, pi) and ``up = dn + width`` with the width in [0, 2*pi), so ``dn <= up`` always and an
   angle a lies in the cone iff ``(a - dn) mod 2*pi <= up - dn``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core.angles import TWO_PI
from swarm_ca.core.avoidance import PlaneTrace
from swarm_ca.core.fleet import AvoidanceFlags, Snapshot, evaluate, flag_row, target_ids
from swarm_ca.core.params import AvoidanceParams

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class ActiveCones:
    """Active aggregate cone bounds of k own-ships, one row each, sorted by vehicle id.

    Attributes
    ----------
    ids : ndarray of int, shape (k,)
        The own-ships' vehicle ids, sorted.
    in_conflict : ndarray of bool, shape (k,)
        The pipeline's conflict decision (rule 1).
    course_dn_rad, course_up_rad : ndarray of float, shape (k,)
        Bounds of the active horizontal cone as courses, counter-clockwise from east (the core's
        alpha), rule 4; NaN where there is none.
    fpa_dn_rad, fpa_up_rad : ndarray of float, shape (k,)
        Bounds of the active vertical cone as flight-path angles (up positive) in the vertical
        plane of the own course, rule 4; NaN where there is none. Beyond +-pi/2 a bound points
        backwards in that plane.
    partner_owner, partner_id, partner_kind : ndarray of int, shape (m,)
        The intruders responsible for each conflict, as in
        :class:`~swarm_ca.core.fleet.FleetDecision`: row of ``ids``, intruder id, and kind
        (0 aircraft, 1 track; a track's id is its id in ``snapshot.tracks``).
    """

    ids: IntArray
    in_conflict: BoolArray
    course_dn_rad: FloatArray
    course_up_rad: FloatArray
    fpa_dn_rad: FloatArray
    fpa_up_rad: FloatArray
    partner_owner: IntArray
    partner_id: IntArray
    partner_kind: IntArray

    @staticmethod
    def empty() -> ActiveCones:
        """No own-ships."""
        f = np.zeros(0)
        i = np.zeros(0, dtype=np.int64)
        return ActiveCones(i, np.zeros(0, dtype=np.bool_), f, f, f, f, i, i, i)

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @property
    def has_horizontal(self) -> BoolArray:
        """Per own-ship: an active horizontal cone exists (shape (k,))."""
        return np.asarray(np.isfinite(self.course_dn_rad), dtype=np.bool_)

    @property
    def has_vertical(self) -> BoolArray:
        """Per own-ship: an active vertical cone exists (shape (k,))."""
        return np.asarray(np.isfinite(self.fpa_dn_rad), dtype=np.bool_)


def active_cone_bounds(
    snapshot: Snapshot,
    own_ids: Iterable[int],
    *,
    flags: Mapping[int, AvoidanceFlags] | None = None,
    params: AvoidanceParams,
) -> ActiveCones:
    """The active aggregate cone bounds of some own-ships of a snapshot (module rules 1-4).

    Parameters
    ----------
    snapshot : Snapshot
        Aircraft and tracks at the decision time, as given to the step being shown.
    own_ids : iterable of int
        Vehicle ids of the own-ships to report (each must be in ``snapshot.aircraft``);
        duplicates are reported once.
    flags : mapping of vehicle id to AvoidanceFlags, optional
        Each own-ship's flags from its previous decision (the memory the step was given); a
        missing id is a fresh encounter. With the memory the step used, the evaluation is the
        step's own; with a later memory (an agent's published ``Intent``) it is a close replay.
    params : AvoidanceParams
        The parameters of the step being shown.

    Returns
    -------
    ActiveCones
        One row per distinct own id, sorted by id.

    Raises
    ------
    ValueError
        If an id is not an aircraft of the snapshot.

    References
    ----------
    Smith 2009, Ch. III Fig. 3-4 (aggregate cones) and App. H ``cc_pn_aa``.
    """
    ids = np.unique(np.fromiter((int(v) for v in own_ids), dtype=np.int64))
    if ids.shape[0] == 0:
        return ActiveCones.empty()
    aircraft = snapshot.aircraft
    rows = np.array([aircraft.index_of(int(v)) for v in ids], dtype=np.int64)
    known = {} if flags is None else flags
    flag_rows = np.array(
        [flag_row(known.get(int(v), AvoidanceFlags())) for v in ids], dtype=np.int64
    ).reshape(-1, 6)
    ev = evaluate(snapshot, rows, flag_rows, params)
    conflict = np.asarray(ev.conflict, dtype=np.bool_)
    course_dn, course_up = _active_bounds(ev.decisions.horizontal, conflict)
    fpa_dn, fpa_up = _active_bounds(ev.decisions.vertical, conflict)

    listed = ev.listed
    kind = ev.pair_kind[listed]
    partner_id = target_ids(snapshot, ev)[listed]
    return ActiveCones(
        ids=ids,
        in_conflict=conflict,
        course_dn_rad=course_dn,
        course_up_rad=course_up,
        fpa_dn_rad=fpa_dn,
        fpa_up_rad=fpa_up,
        partner_owner=ev.pair_seg[listed].astype(np.int64),
        partner_id=partner_id,
        partner_kind=kind.astype(np.int64),
    )


def _active_bounds(trace: PlaneTrace, conflict: BoolArray) -> tuple[FloatArray, FloatArray]:
    """Per own-ship: the (dn, up) bounds of the aggregate cone holding the velocity (rules 2, 4)."""
    n = conflict.shape[0]
    dn_out = np.full(n, np.nan)
    up_out = np.full(n, np.nan)
    cones = trace.cones
    hit = np.flatnonzero(trace.own_cone_has_heading & conflict[cones.seg])
    if hit.size == 0:
        return dn_out, up_out
    # The first containing cone of each own-ship (cones are grouped by own-ship).
    seg, first = np.unique(cones.seg[hit], return_index=True)
    pick = hit[first]
    dn = cones.dn_rad[pick]
    width = np.mod(cones.up_rad[pick] - dn, TWO_PI)
    dn_wrapped = np.mod(dn + math.pi, TWO_PI) - math.pi
    dn_out[seg] = dn_wrapped
    up_out[seg] = dn_wrapped + width
    return dn_out, up_out
