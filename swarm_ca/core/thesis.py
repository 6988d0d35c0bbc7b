"""Thesis-shaped adapters: ``f_collisioncone4``, ``cc_pn_aa`` and ``mult_uas_aa`` (SI, rad).

These mirror the MATLAB functions of Smith (2009), App. H, with their names, argument order and
output conventions, so that the project's core can be compared with the Octave transcription in
``../shared/oracle`` (``compare.py``). They run the same geometry, aggregation and guidance as the
rest of swarm_ca (:mod:`swarm_ca.core.avoidance`); what lives only here is the thesis's index
bookkeeping (FIXES K3, K4, K6, K11's positions) and the thesis's frames (``psi = -alpha + pi/2``,
1-based intruder lists, blocks of ``Nuas-1+M`` slots per UAS).

``corrected=False`` (the default) is the thesis-exact behaviour, bugs included; ``corrected=True``
is the oracle's ``ccaa_fixes('all')``. Where the thesis code would stop with an error, or return a
complex or non-finite result, these adapters raise :class:`ThesisCodeError` naming the cause.
No other option of the production layer applies here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm_ca.core.avoidance import Decisions, GuidanceOptions, OwnFlags, decide
from swarm_ca.core.coordination import coordinate_vertical
from swarm_ca.core.corrections import CORRECTED, THESIS, Corrections
from swarm_ca.core.planes import PairKinematics

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_THESIS_GUIDANCE = GuidanceOptions(nav_gain=2.0, tie_rel_tol=None)

__all__ = ["MultUasAA", "ThesisCodeError", "cc_pn_aa", "f_collisioncone4"]


class ThesisCodeError(ValueError):
    """A state on which the thesis code stops or would return a complex or non-finite result."""


def _vec(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=float).ravel()


def _corr(corrected: bool) -> Corrections:
    return CORRECTED if corrected else THESIS


def f_collisioncone4(
    mu: float,
    nu: float,
    p: float,
    mudot: float,
    nudot: float,
    pdot: float,
    *,
    corrected: bool = False,
) -> tuple[list[float], list[float], list[float], list[float]]:
    """Cone bounds and bound rates relative to the line of sight (thesis ``f_collisioncone4``).

    Returns
    -------
    (eta_up, eta_dn, eta_up_dot, eta_dn_dot)
        Each a list of 0, 1 or 2 floats (empty: no cone).

    Raises
    ------
    ThesisCodeError
        Where no branch of the thesis function applies (NaN input) or the result is not finite.
    """
    from swarm_ca.core.cones import collision_cone

    with np.errstate(all="ignore"):
        nu_a = np.array([nu], dtype=float)
        inv_nu = 1.0 / nu_a
        ratio = np.array([nudot], dtype=float) / nu_a
    cones = collision_cone(
        np.array([mu], dtype=float),
        inv_nu,
        np.array([p], dtype=float),
        np.array([mudot], dtype=float),
        ratio,
        np.array([pdot], dtype=float),
        exact_slow_ownship=corrected,
    )
    if not cones.defined[0]:
        raise ThesisCodeError("f_collisioncone4: no branch applies ('N2_up' undefined): NaN input")
    k = int(cones.count[0])
    out = (
        cones.up_rad[0, :k].tolist(),
        cones.dn_rad[0, :k].tolist(),
        cones.up_rate_radps[0, :k].tolist(),
        cones.dn_rate_radps[0, :k].tolist(),
    )
    if not all(math.isfinite(v) for part in out for v in part):
        raise ThesisCodeError("f_collisioncone4: non-finite cone bound or rate")
    return out


def _check_errors(d: Decisions, kin: PairKinematics, seg: IntArray, corr: Corrections) -> None:
    """Raise where the thesis code would stop or compute with complex or undefined values."""
    geo = d.geometry
    if np.any(kin.speed_mps == 0.0):
        k = int(np.flatnonzero(kin.speed_mps == 0.0)[0])
        raise ThesisCodeError(
            f"stationary intruder (V_F = 0) for UAS {int(seg[k]) + 1}: nu = V_O/0 is not finite"
        )
    if np.any(geo.range_m == 0.0):
        k = int(np.flatnonzero(geo.range_m == 0.0)[0])
        raise ThesisCodeError(
            f"coincident positions of UAS {int(seg[k]) + 1} and an intruder: the line of sight "
            "is undefined (0/0)"
        )
    processed = d.processed
    if not corr.o2_cylinder_violation:
        risky = processed & geo.inside_circle
        if risky.any():
            k = int(np.flatnonzero(risky)[0])
            raise ThesisCodeError(
                f"complex p (FIXES O2): an intruder of UAS {int(seg[k]) + 1} is horizontally "
                f"within R (rh = {geo.range_h_m[k]:.6g} m) without a violation; "
                "p = R/sqrt(rh^2 - R^2) is not real"
            )
    used_h = processed & ~(geo.inside_circle if corr.o2_cylinder_violation else False)
    used_v = processed & ~d.inside_rectangle
    bad = (used_h & ~d.cone_defined_h) | (used_v & ~d.cone_defined_v)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        plane = "horizontal" if (used_h & ~d.cone_defined_h)[k] else "vertical"
        raise ThesisCodeError(
            f"f_collisioncone4 stops ('N2_up' undefined) in the {plane} plane for UAS "
            f"{int(seg[k]) + 1}: the cone inputs are NaN (e.g. 0/0 of an intruder exactly abeam "
            "at the same height, FIXES K15)"
        )


def _thesis_list(
    rate_radps: FloatArray, cone_seg: IntArray, cones_per_pair: IntArray, s: int, n_int: int
) -> list[int]:
    """The thesis's conflicting-intruder list of own-ship ``s`` (FIXES K3, bugs included)."""
    mine = np.flatnonzero(cone_seg == s)
    flagged = (np.flatnonzero(rate_radps[mine] != 0.0) + 1).tolist()
    cum = np.cumsum(cones_per_pair).tolist()
    out: list[int] = []
    for cone in flagged:
        for xx in range(1, n_int + 1):
            if cone <= cum[xx - 1] and (not out or xx != out[-1]):
                out.append(xx)
                break
        if out[-1] == n_int:
            break
    return out


def _lists(
    d: Decisions, seg: IntArray, n_seg: int, n_int: int, corr: Corrections
) -> list[tuple[list[int], list[int]]]:
    """Per own-ship: the 1-based local indices of the conflicting intruders in both planes."""
    out: list[tuple[list[int], list[int]]] = []
    for s in range(n_seg):
        if not d.conflict[s]:
            out.append(([], []))
            continue
        rows = slice(s * n_int, (s + 1) * n_int)
        if corr.k3_conflict_bookkeeping:
            lh = (np.flatnonzero(d.listed_h[rows]) + 1).tolist()
            lv = (np.flatnonzero(d.listed_v[rows]) + 1).tolist()
        else:
            h, v = d.horizontal, d.vertical
            lh = _thesis_list(h.rate_radps, h.cones.seg, h.cones_per_pair[rows], s, n_int)
            lv = _thesis_list(v.rate_radps, v.cones.seg, v.cones_per_pair[rows], s, n_int)
        out.append((lh, lv))
    return out


def _kinematics(
    own: dict[str, FloatArray], intr: dict[str, FloatArray], r_lat: float, vo: float
) -> PairKinematics:
    n = intr["x"].shape[0]
    full = np.full(n, 1.0)
    return PairKinematics(
        own_x_m=own["x"],
        own_y_m=own["y"],
        own_z_m=own["z"],
        own_speed_mps=own["V"],
        own_accel_mps2=own["vdot"],
        own_course_rad=own["alpha"],
        own_fpa_rad=own["gamma"],
        x_m=intr["x"],
        y_m=intr["y"],
        z_m=intr["z"],
        speed_mps=intr["V"],
        accel_mps2=intr["vdot"],
        course_rad=intr["beta"],
        fpa_rad=intr["chi"],
        course_rate_radps=intr["betadot"],
        fpa_rate_radps=intr["chidot"],
        r_lat_m=full * r_lat,
        vo_m=full * vo,
    )


def cc_pn_aa(
    x_O: float,
    y_O: float,
    z_O: float,
    V_O: float,
    vdot: float,
    psi0: float,
    gamma0: float,
    x_F: ArrayLike,
    y_F: ArrayLike,
    z_F: ArrayLike,
    V_F: ArrayLike,
    vfdot: ArrayLike,
    psiF: ArrayLike,
    gammaF: ArrayLike,
    psidF: ArrayLike,
    gammadF: ArrayLike,
    Rl: float,
    VO: float,
    Fv: float,
    Fe: float,
    Fev: float,
    Ff: float,
    Ffv: float,
    Fsv: ArrayLike,
    *,
    corrected: bool = False,
) -> tuple[Any, ...]:
    """One own-ship's avoidance commands (thesis ``cc_pn_aa``; psi clockwise from north).

    Returns
    -------
    (psidotc, gamdotc, acc, violation, evasion, evasionv, flag, flagv, sensvol, conflict,
    cflct_int, cflct_intv)
        ``cflct_int``/``cflct_intv`` are 1-based indices into the intruder list.

    Raises
    ------
    ThesisCodeError
        On states where the thesis code stops or returns complex or non-finite values.
    """
    corr = _corr(corrected)
    xf = _vec(x_F)
    n_int = xf.shape[0]
    if n_int == 0:
        raise ThesisCodeError("cc_pn_aa with no intruder: the thesis code stops (violation1)")
    ones = np.ones(n_int)
    own = {
        "x": ones * float(x_O),
        "y": ones * float(y_O),
        "z": ones * float(z_O),
        "V": ones * float(V_O),
        "vdot": ones * float(vdot),
        "alpha": ones * (-float(psi0) + math.pi / 2.0),
        "gamma": ones * float(gamma0),
    }
    intr = {
        "x": xf,
        "y": _vec(y_F),
        "z": _vec(z_F),
        "V": _vec(V_F),
        "vdot": _vec(vfdot),
        "beta": -_vec(psiF) + math.pi / 2.0,
        "chi": _vec(gammaF),
        "betadot": -_vec(psidF),
        "chidot": _vec(gammadF),
    }
    kin = _kinematics(own, intr, float(Rl), float(VO))
    seg = np.zeros(n_int, dtype=np.int64)
    flags = OwnFlags(*(np.array([int(f)], dtype=np.int64) for f in (Fv, Fe, Fev, Ff, Ffv)))
    d = decide(kin, seg, 1, flags, corr, _THESIS_GUIDANCE)
    _check_errors(d, kin, seg, corr)
    lh, lv = _lists(d, seg, 1, n_int, corr)[0]
    out = (
        -float(d.course_rate_radps[0]),
        float(d.fpa_rate_radps[0]),
        float(d.accel_mps2[0]),
        int(d.violation[0]),
        int(d.evasion_h[0]),
        int(d.evasion_v[0]),
        int(d.bound_h[0]),
        int(d.bound_v[0]),
        _vec(Fsv),
        int(d.conflict[0]),
        lh,
        lv,
    )
    if not all(math.isfinite(v) for v in out[:3]):
        raise ThesisCodeError("cc_pn_aa: non-finite command")
    return out


_STATE = ("violation", "evasion", "evasionv", "flag", "flagv", "pdcK", "tcK", "vcK")
_NONCOOP = ("V", "x", "y", "z", "beta", "chi", "vdot", "betadot", "chidot")


class MultUasAA:
    """The thesis's ``mult_uas_aa`` as a callable holding its ``persistent`` variables.

    ``f(Rl, VO, DMAX, dt, V_ALL, x_ALL, y_ALL, z_ALL, alpha_ALL, gamma_ALL, vdot_ALL,
    alphadot_ALL, gammadot_ALL[, V, x, y, z, beta, chi, vdot, betadot, chidot])`` returns
    ``(alphadotc, gammadotc, vdotc, pdcKOUT, tcKOUT, vcKOUT, r, rh, rv, rdot, conflict,
    cflct_array, cflct_arrayv, state)``. The nine trailing arrays are the non-cooperative
    intruders. Per-pair outputs are blocks of ``Nuas-1+M`` slots per UAS; a cooperative
    intruder appears as its 1-based index, non-cooperative intruder m as -m, padded with 0.
    ``state`` is a dict of the persistent variables after the call. A new instance is a new
    encounter (MATLAB's ``clear mult_uas_aa``).
    """

    def __init__(self, *, corrected: bool = False) -> None:
        self._corr = _corr(corrected)
        self._state: dict[str, FloatArray] = {}

    @property
    def state(self) -> dict[str, list[float]]:
        """The persistent variables (empty before the first call)."""
        return {k: v.tolist() for k, v in self._state.items()}

    def __call__(
        self,
        Rl: float,
        VO: float,
        DMAX: float,
        dt: float,
        V_ALL: ArrayLike,
        x_ALL: ArrayLike,
        y_ALL: ArrayLike,
        z_ALL: ArrayLike,
        alpha_ALL: ArrayLike,
        gamma_ALL: ArrayLike,
        vdot_ALL: ArrayLike,
        alphadot_ALL: ArrayLike,
        gammadot_ALL: ArrayLike,
        *noncoop: ArrayLike,
    ) -> tuple[Any, ...]:
        """One call of ``mult_uas_aa``; see the class docstring."""
        corr = self._corr
        V = _vec(V_ALL)
        n_uas = V.shape[0]
        if n_uas <= 1:
            return (0.0,) * 13 + (self.state,)
        if len(noncoop) not in (0, 9):
            raise ValueError("mult_uas_aa takes 0 or 9 non-cooperative arrays")
        if noncoop:
            nc = {k: _vec(a) for k, a in zip(_NONCOOP, noncoop, strict=True)}
        else:
            nc = {k: np.zeros(0) for k in _NONCOOP}
        n_nc = nc["V"].shape[0]
        x, y, z = _vec(x_ALL), _vec(y_ALL), _vec(z_ALL)
        alpha, gamma = _vec(alpha_ALL), _vec(gamma_ALL)
        vdot, alphadot, gammadot = _vec(vdot_ALL), _vec(alphadot_ALL), _vec(gammadot_ALL)
        for name, arr in (
            ("x", x),
            ("y", y),
            ("z", z),
            ("alpha", alpha),
            ("gamma", gamma),
            ("vdot", vdot),
            ("alphadot", alphadot),
            ("gammadot", gammadot),
        ):
            if arr.shape[0] != n_uas:
                raise ValueError(f"mult_uas_aa: {name}_ALL has {arr.shape[0]} entries, not {n_uas}")
        self._grow(n_uas, alphadot, gamma, V)
        st = self._state
        tck_prev = st["tcK"].copy()

        block = n_uas - 1 + n_nc
        # Intruders of UAS jj: the other UAS in index order, then the non-cooperative ones.
        others = np.array([[i for i in range(n_uas) if i != j] for j in range(n_uas)])
        own_rows = np.repeat(np.arange(n_uas), block)
        co = others.reshape(-1) if n_uas > 1 else np.zeros(0, dtype=np.int64)
        coop_rows = np.zeros((n_uas, block), dtype=bool)
        coop_rows[:, : n_uas - 1] = True
        coop_flat = coop_rows.reshape(-1)
        idx_coop = np.zeros(n_uas * block, dtype=np.int64)
        idx_coop[coop_flat] = co
        idx_nc = np.tile(np.arange(n_nc), n_uas) if n_nc else np.zeros(0, dtype=np.int64)

        def gather(coop_vals: FloatArray, nc_vals: FloatArray) -> FloatArray:
            out = np.empty(n_uas * block)
            out[coop_flat] = coop_vals[idx_coop[coop_flat]]
            if n_nc:
                out[~coop_flat] = nc_vals[idx_nc]
            return out

        own = {
            "x": x[own_rows],
            "y": y[own_rows],
            "z": z[own_rows],
            "V": V[own_rows],
            "vdot": vdot[own_rows],
            # cc_pn_aa receives psi0 = -alpha + pi/2 and turns it back into alpha.
            "alpha": -(-alpha[own_rows] + math.pi / 2.0) + math.pi / 2.0,
            "gamma": gamma[own_rows],
        }
        intr = {
            "x": gather(x, nc["x"]),
            "y": gather(y, nc["y"]),
            "z": gather(z, nc["z"]),
            "V": gather(V, nc["V"]),
            "vdot": gather(vdot, nc["vdot"]),
            "beta": -(-gather(alpha, nc["beta"]) + math.pi / 2.0) + math.pi / 2.0,
            "chi": gather(gamma, nc["chi"]),
            "betadot": gather(alphadot, nc["betadot"]),
            "chidot": gather(gammadot, nc["chidot"]),
        }
        kin = _kinematics(own, intr, float(Rl), float(VO))
        flags = OwnFlags(
            *(
                st[k][:n_uas].astype(np.int64)
                for k in ("violation", "evasion", "evasionv", "flag", "flagv")
            )
        )
        d = decide(kin, own_rows, n_uas, flags, corr, _THESIS_GUIDANCE)
        _check_errors(d, kin, own_rows, corr)

        geo = d.geometry
        r = geo.range_m
        rh = geo.range_h_m
        dz = intr["z"] - own["z"]
        rv = np.sqrt(dz**2)
        raw = {
            "own_alpha": alpha[own_rows],
            "own_gamma": gamma[own_rows],
            "beta": gather(alpha, nc["beta"]),
            "chi": gather(gamma, nc["chi"]),
        }
        rdot = self._range_rate(own, intr, raw)

        # Conflict lists in vehicle terms: cooperative as 1-based index, non-cooperative -m.
        index_fall = np.concatenate(
            [
                np.where(
                    coop_rows[j],
                    np.concatenate([others[j] + 1, np.zeros(n_nc, int)]),
                    np.concatenate([np.zeros(n_uas - 1, int), -(np.arange(n_nc) + 1)]),
                )
                for j in range(n_uas)
            ]
        ).reshape(n_uas, block)
        lists = _lists(d, own_rows, n_uas, block, corr)
        cflct_array = np.zeros(n_uas * block)
        cflct_arrayv = np.zeros(n_uas * block)
        for j, (lh, lv) in enumerate(lists):
            for arr, lst in ((cflct_array, lh), (cflct_arrayv, lv)):
                if len(lst) > block:
                    raise ThesisCodeError(
                        f"mult_uas_aa stops with 'nonconformant arguments' (FIXES K3): UAS {j + 1} "
                        f"lists {len(lst)} conflicting intruders in a block of {block} slots"
                    )
                arr[j * block : j * block + len(lst)] = index_fall[j, np.array(lst, int) - 1]

        alphadotc = d.course_rate_radps.copy()
        gammadotc = d.fpa_rate_radps.copy()
        vdotc = d.accel_mps2.copy()
        conflict = d.conflict.astype(float)
        for key, val in (
            ("violation", d.violation),
            ("evasion", d.evasion_h),
            ("evasionv", d.evasion_v),
            ("flag", d.bound_h),
            ("flagv", d.bound_v),
        ):
            st[key][:n_uas] = val
        pdck, tck, vck = st["pdcK"], st["tcK"], st["vcK"]
        for j in range(n_uas):
            if conflict[j] >= 1:
                pdck[j] = -alphadotc[j]
                tck[j] = tck[j] + gammadotc[j] * dt
                vck[j] = vck[j] + vdotc[j] * dt
                if not self._in_range(
                    j, lists[j], r, cflct_array, cflct_arrayv, n_uas, block, float(DMAX)
                ):
                    conflict[j] = 0.0
                    vdotc[j] = 0.0
                    alphadotc[j] = 0.0
                    gammadotc[j] = 0.0
                    vck[j] = V[j]
                    pdck[j] = -alphadotc[j]
                    tck[j] = gamma[j]
                    for key in ("violation", "evasion", "evasionv", "flag", "flagv"):
                        st[key][j] = 0.0
            else:
                pdck[j] = -alphadotc[j]
                tck[j] = gamma[j]
                vck[j] = V[j]

        # Coordinate Commands (thesis rule: every UAS in conflict, in index order, each call).
        in_conflict = conflict >= 1
        coord = coordinate_vertical(
            np.arange(n_uas), in_conflict, gammadotc, edges=None, latched_sense=None
        )
        gammadotc = coord.fpa_rate_radps
        if corr.k5_coordinated_pitch:
            for j in np.flatnonzero(in_conflict).tolist():
                tck[j] = tck_prev[j] + gammadotc[j] * dt

        outputs = (
            alphadotc,
            gammadotc,
            vdotc,
            pdck.copy(),
            tck.copy(),
            vck.copy(),
            r,
            rh,
            rv,
            rdot,
            conflict,
            cflct_array,
            cflct_arrayv,
        )
        for name, arr in zip(
            ("alphadotc", "gammadotc", "vdotc", "rdot"),
            (alphadotc, gammadotc, vdotc, rdot),
            strict=True,
        ):
            if not np.all(np.isfinite(arr)):
                raise ThesisCodeError(f"mult_uas_aa: non-finite {name}")
        return (*outputs, self.state)

    def _grow(self, n_uas: int, alphadot: FloatArray, gamma: FloatArray, V: FloatArray) -> None:
        """Initialise or extend the persistent state as mult_uas_aa.m does (FIXES K6)."""
        st = self._state
        if not st:
            for key in ("violation", "evasion", "evasionv", "flag", "flagv"):
                st[key] = np.zeros(n_uas)
            st["pdcK"] = -alphadot.copy()
            st["tcK"] = gamma.copy()
            st["vcK"] = V.copy()
            return
        have = st["violation"].shape[0]
        if have < n_uas:
            for key in ("violation", "evasion", "evasionv", "flag", "flagv"):
                st[key] = np.concatenate([st[key], np.zeros(n_uas - have)])
        have = st["pdcK"].shape[0]
        if have < n_uas:
            if n_uas - have > 1 and not self._corr.k6_multi_growth:
                raise ThesisCodeError(
                    f"mult_uas_aa cannot grow by {n_uas - have} UAS in one call (FIXES K6: the "
                    "thesis builds a dim_add x dim_add matrix)"
                )
            st["pdcK"] = np.concatenate([st["pdcK"], np.zeros(n_uas - have)])
            st["tcK"] = np.concatenate([st["tcK"], gamma[have:]])
            st["vcK"] = np.concatenate([st["vcK"], V[have:]])

    @staticmethod
    def _range_rate(
        own: dict[str, FloatArray], intr: dict[str, FloatArray], raw: dict[str, FloatArray]
    ) -> FloatArray:
        """``rdot`` as mult_uas_aa computes it (velocities from the unwrapped angles)."""
        a, g, v_o = raw["own_alpha"], raw["own_gamma"], own["V"]
        b, c, v_f = raw["beta"], raw["chi"], intr["V"]
        vx_o, vy_o, vz_o = v_o * np.cos(a) * np.cos(g), v_o * np.sin(a) * np.cos(g), v_o * np.sin(g)
        vx_f, vy_f, vz_f = v_f * np.cos(b) * np.cos(c), v_f * np.sin(b) * np.cos(c), v_f * np.sin(c)
        dx, dy, dz = intr["x"] - own["x"], intr["y"] - own["y"], intr["z"] - own["z"]
        with np.errstate(all="ignore"):
            return np.asarray(
                ((vy_f - vy_o) * dy + (vx_f - vx_o) * dx + (vz_f - vz_o) * dz)
                / np.sqrt(dz**2 + dy**2 + dx**2),
                dtype=np.float64,
            )

    def _in_range(
        self,
        j: int,
        lists: tuple[list[int], list[int]],
        r: FloatArray,
        cflct_array: FloatArray,
        cflct_arrayv: FloatArray,
        n_uas: int,
        block: int,
        dmax: float,
    ) -> bool:
        """The DMAX range check that keeps or cancels UAS j's command (FIXES K4)."""
        if self._corr.k4_dmax_gate:
            both = sorted(set(lists[0]) & set(lists[1]))
            return any(r[j * block + k - 1] < dmax for k in both)
        # Thesis: strides over Nuas-1 slots and pairs the k-th listed intruder with r(k).
        for uu in range(j * (n_uas - 1), (j + 1) * (n_uas - 1)):
            if cflct_array[uu] != 0 and cflct_arrayv[uu] != 0 and r[uu] < dmax:
                return True
        return False
