"""Own-ship/intruder geometry in the horizontal and the vertical plane (local ENU, m, rad, s).

The separation volume is a cylinder: radius R laterally, half-height VO vertically. In the
horizontal plane it is a circle and the collision cone applies directly; in the vertical plane of
the own heading it is a rectangle, replaced by the circle tangent to the lines through its
protruding corners, of radius Rv = r sin(psi_v / 2) (Smith 2009, Eq. (3)). Every quantity here is
an array over own-ship/intruder pairs, computed as ``cc_pn_aa`` computes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarm_ca.core.angles import wrap_mpi2pi
from swarm_ca.core.corrections import Corrections

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class PairKinematics:
    """States of own-ship/intruder pairs, one row per pair (frame: x east, y north, z up).

    Own-ship fields are repeated on every pair of that own-ship. Courses are counter-clockwise
    from east (alpha, beta), flight-path angles positive up (gamma, chi).
    """

    own_x_m: FloatArray
    own_y_m: FloatArray
    own_z_m: FloatArray
    own_speed_mps: FloatArray
    own_accel_mps2: FloatArray
    own_course_rad: FloatArray
    own_fpa_rad: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    z_m: FloatArray
    speed_mps: FloatArray
    accel_mps2: FloatArray
    course_rad: FloatArray
    fpa_rad: FloatArray
    course_rate_radps: FloatArray
    fpa_rate_radps: FloatArray
    r_lat_m: FloatArray
    vo_m: FloatArray

    def take(self, rows: NDArray[np.int64]) -> PairKinematics:
        """The pairs at ``rows``."""
        return PairKinematics(*(getattr(self, f)[rows] for f in _PAIR_FIELDS))

    def wrapped(self) -> PairKinematics:
        """The same pairs with courses and flight-path angles wrapped once into [-pi, pi].

        The geometry functions expect wrapped angles, as ``cc_pn_aa`` wraps its inputs first.
        """
        # One wrap over the four angle arrays side by side (elementwise: the same values).
        n = self.course_rad.shape[0]
        angles = wrap_mpi2pi(
            np.concatenate((self.own_course_rad, self.own_fpa_rad, self.course_rad, self.fpa_rad))
        )
        return PairKinematics(
            self.own_x_m,
            self.own_y_m,
            self.own_z_m,
            self.own_speed_mps,
            self.own_accel_mps2,
            angles[:n],
            angles[n : 2 * n],
            self.x_m,
            self.y_m,
            self.z_m,
            self.speed_mps,
            self.accel_mps2,
            angles[2 * n : 3 * n],
            angles[3 * n :],
            self.course_rate_radps,
            self.fpa_rate_radps,
            self.r_lat_m,
            self.vo_m,
        )


_PAIR_FIELDS = tuple(PairKinematics.__dataclass_fields__)


@dataclass(frozen=True, slots=True)
class HorizontalGeometry:
    """Cone inputs of every pair in the horizontal plane, and the pair's range quantities.

    ``th`` is the line-of-sight angle the cone bounds are measured from (Smith 2009,
    Eqs. (1)-(2)); ``mu``, ``inv_nu``, ``p`` and their rates feed
    :func:`swarm_ca.core.cones.collision_cone`.
    """

    range_m: FloatArray
    range_h_m: FloatArray
    th_rad: FloatArray
    th_rate_radps: FloatArray
    mu_rad: FloatArray
    inv_nu: FloatArray
    p: FloatArray
    mu_rate_radps: FloatArray
    nudot_over_nu_ps: FloatArray
    p_rate_ps: FloatArray
    violation: BoolArray
    """Inside the protected volume (thesis: sphere r <= R and |dz| < VO; O2: the cylinder)."""
    inside_circle: BoolArray
    """Horizontally inside R: no horizontal cone (O2); with O2 off this is the complex-p regime."""


@dataclass(frozen=True, slots=True)
class VerticalGeometry:
    """Cone inputs of pairs in the vertical plane of the own heading (Eq. (3))."""

    phi_rad: FloatArray
    phi_rate_radps: FloatArray
    mu_v_rad: FloatArray
    inv_nu_v: FloatArray
    p_v: FloatArray
    mu_v_rate_radps: FloatArray
    nudot_over_nu_ps: FloatArray
    p_v_rate_ps: FloatArray
    inside_rectangle: BoolArray
    """Own-ship inside the projected vertical rectangle (K15; only with K15 on)."""


@dataclass(frozen=True, slots=True)
class CommonTerms:
    """Terms of every pair that both planes use (:func:`common_terms`)."""

    alpha: FloatArray
    gamma: FloatArray
    beta: FloatArray
    chi: FloatArray
    dx: FloatArray
    dy: FloatArray
    dz: FloatArray
    rh: FloatArray
    vx_o: FloatArray
    vy_o: FloatArray
    vz_o: FloatArray
    vx_f: FloatArray
    vy_f: FloatArray
    vz_f: FloatArray
    nudot_over_nu: FloatArray
    cos_alpha: FloatArray
    sin_alpha: FloatArray
    cos_gamma: FloatArray
    cos_chi: FloatArray

    def take(self, rows: NDArray[np.int64]) -> CommonTerms:
        """The terms of the pairs at ``rows``."""
        return CommonTerms(*(getattr(self, f)[rows] for f in _COMMON_TERMS_FIELDS))


_COMMON_TERMS_FIELDS = tuple(CommonTerms.__dataclass_fields__)


def horizontal_range(dx: FloatArray, dy: FloatArray) -> FloatArray:
    """Horizontal range of relative positions, summed as every part of the core sums it."""
    return np.asarray(np.sqrt(dy**2 + dx**2), dtype=np.float64)


def slant_range(dx: FloatArray, dy: FloatArray, dz: FloatArray) -> FloatArray:
    """Slant range of relative positions, summed as every part of the core sums it."""
    return np.asarray(np.sqrt(dz**2 + dy**2 + dx**2), dtype=np.float64)


def violation_of(
    k: PairKinematics, corr: Corrections, rh: FloatArray, r: FloatArray
) -> NDArray[np.bool_]:
    """Per pair: the own-ship inside the intruder's protected volume (rule 1 of the thesis).

    Without FIXES O2 the thesis tests the slant range against R; with it, the cylinder.
    """
    r_viol = rh if corr.o2_cylinder_violation else r
    return np.asarray(
        (r_viol <= k.r_lat_m) & (k.own_z_m > k.z_m - k.vo_m) & (k.own_z_m < k.z_m + k.vo_m),
        dtype=np.bool_,
    )


def common_terms(k: PairKinematics) -> CommonTerms:
    """Terms both planes use (wrapped angles, relative position, velocity components)."""
    alpha = k.own_course_rad
    gamma = k.own_fpa_rad
    beta = k.course_rad
    chi = k.fpa_rad
    v_o = k.own_speed_mps
    v_f = k.speed_mps
    cos_g = np.cos(gamma)
    cos_c = np.cos(chi)
    cos_a, sin_a = np.cos(alpha), np.sin(alpha)
    dx = k.x_m - k.own_x_m
    dy = k.y_m - k.own_y_m
    intruder_term = np.divide(k.accel_mps2, v_f, out=np.zeros_like(v_f), where=v_f != 0.0)
    return CommonTerms(
        alpha=alpha,
        gamma=gamma,
        beta=beta,
        chi=chi,
        dx=dx,
        dy=dy,
        dz=k.z_m - k.own_z_m,
        rh=horizontal_range(dx, dy),
        vx_o=v_o * cos_a * cos_g,
        vy_o=v_o * sin_a * cos_g,
        vz_o=v_o * np.sin(gamma),
        vx_f=v_f * np.cos(beta) * cos_c,
        vy_f=v_f * np.sin(beta) * cos_c,
        vz_f=v_f * np.sin(chi),
        nudot_over_nu=k.own_accel_mps2 / v_o - intruder_term,
        cos_alpha=cos_a,
        sin_alpha=sin_a,
        cos_gamma=cos_g,
        cos_chi=cos_c,
    )


def horizontal_geometry(
    k: PairKinematics, corr: Corrections, common: CommonTerms | None = None
) -> HorizontalGeometry:
    """Collision-cone parameters of every pair in the horizontal plane.

    Angles of ``k`` must be wrapped (:meth:`PairKinematics.wrapped`); ``common`` may pass
    :func:`common_terms` computed already. The caller sets numpy's floating-point error state
    (``np.errstate(all="ignore")``): the thesis divides by zero on purpose where a quantity is
    unused.

    References
    ----------
    Smith 2009, App. H ``cc_pn_aa`` (up to "Collision Check").
    """
    c = common_terms(k) if common is None else common
    r_lat = k.r_lat_m
    dx, dy, dz, rh = c.dx, c.dy, c.dz, c.rh
    r = slant_range(dx, dy, dz)
    th = np.arctan2(dy, dx)
    cos_th, sin_th = np.cos(th), np.sin(th)
    phii_ = np.arctan2(dz, cos_th * dx + sin_th * dy)
    # Relative velocity along the line of sight.
    vri = k.speed_mps * np.cos(c.beta - th) * np.cos(c.chi - phii_) - k.own_speed_mps * np.cos(
        c.alpha - th
    ) * np.cos(c.gamma - phii_)
    th_dot = ((c.vy_f - c.vy_o) * dx - (c.vx_f - c.vx_o) * dy) / (dx**2 + dy**2)
    th_dot = np.where(rh > 0.0, th_dot, 0.0)
    inside_circle = rh <= r_lat
    if corr.o2_cylinder_violation:
        p = r_lat / np.sqrt(np.maximum(rh**2 - r_lat**2, 0.0))
        p = np.where(inside_circle, np.nan, p)
    else:
        p = r_lat / np.sqrt(rh**2 - r_lat**2)
    violation = violation_of(k, corr, rh, r)
    return HorizontalGeometry(
        range_m=r,
        range_h_m=rh,
        th_rad=th,
        th_rate_radps=th_dot,
        mu_rad=c.beta - th,
        inv_nu=(k.speed_mps * c.cos_chi) / (k.own_speed_mps * c.cos_gamma),
        p=p,
        mu_rate_radps=k.course_rate_radps - th_dot,
        nudot_over_nu_ps=c.nudot_over_nu,
        p_rate_ps=vri * (-(p**3) * rh / (r_lat**2)),
        violation=violation,
        inside_circle=inside_circle,
    )


def vertical_geometry(
    k: PairKinematics, corr: Corrections, common: CommonTerms | None = None
) -> VerticalGeometry:
    """Collision-cone parameters of every pair in the vertical plane of the own heading.

    The protected cylinder appears there as a rectangle; it is replaced by the circle tangent to
    the lines through its protruding corners, of radius Rv = r sin(psi_v / 2) (Eq. (3)). The
    caller sets numpy's floating-point error state; angles and ``common`` as for
    :func:`horizontal_geometry`.

    References
    ----------
    Smith 2009, Ch. III Eq. (3) and App. H ``cc_pn_aa`` ("Vertical collision circle").
    """
    c = common_terms(k) if common is None else common
    r_lat, vo = k.r_lat_m, k.vo_m
    dx, dy, dz, rh = c.dx, c.dy, c.dz, c.rh
    alpha, gamma, beta, chi = c.alpha, c.gamma, c.beta, c.chi
    cos_a, sin_a = c.cos_alpha, c.sin_alpha
    along_m = cos_a * dx + sin_a * dy
    phii = np.arctan2(dz, along_m)
    r_rv = np.sqrt(dz**2 + along_m**2)
    rs = r_rv * np.sin(phii)
    rc = r_rv * np.cos(phii)
    above = dz >= vo
    level = (dz < vo) & (dz > -vo)
    # Lines of sight to the protruding corners of the projected rectangle.
    phi_low = np.arctan2(rs - vo, np.where(above, rc + r_lat, rc - r_lat))
    phi_high = np.arctan2(rs + vo, np.where(above | level, rc - r_lat, rc + r_lat))
    psi_v = phi_high - phi_low
    r_v = r_rv * np.sin(psi_v / 2.0)
    mid = phi_low + psi_v / 2.0
    abs_cos_mid = np.abs(np.cos(mid))
    x_ccv = r_rv * abs_cos_mid * cos_a * np.sign(along_m)
    y_ccv = r_rv * abs_cos_mid * sin_a * np.sign(along_m)
    z_ccv = r_rv * np.sin(mid)
    phi = np.arctan2(z_ccv, cos_a * x_ccv + sin_a * y_ccv)
    v_f, v_o = k.speed_mps, k.own_speed_mps
    cos_ba = np.cos(beta - alpha)
    vrc = v_f * cos_ba * np.cos(chi - phi) - v_o * np.cos(alpha - alpha) * np.cos(gamma - phi)
    den = np.maximum(1e-6, rh**2 + dz**2)
    dvx, dvy = c.vx_f - c.vx_o, c.vy_f - c.vy_o
    if corr.k2_los_elevation_rate:
        # d/dt atan2(dz, h) needs the horizontal range rate, not the relative speed.
        h_rate = np.where(rh > 0.0, (dx * dvx + dy * dvy) / rh, 0.0)
    else:
        h_rate = np.sqrt(dvx**2 + dvy**2)
    phi_dot = ((c.vz_f - c.vz_o) * rh - h_rate * dz) / den
    if corr.k15_vertical_rectangle:
        inside_rectangle = (np.abs(along_m) < r_lat) & (np.abs(dz) < vo)
    else:
        inside_rectangle = np.zeros(rh.shape, dtype=np.bool_)
    if corr.k13_backward_vertical:
        backward = np.cos(alpha - beta) < 0.0
    else:
        backward = (np.sign(along_m) > 0.0) & (np.cos(alpha - beta) < 0.0)
    p_v = r_v / np.sqrt(r_rv**2 - r_v**2)
    return VerticalGeometry(
        phi_rad=phi,
        phi_rate_radps=phi_dot,
        mu_v_rad=np.where(backward, (np.pi - chi) - phi, chi - phi),
        inv_nu_v=(v_f * np.abs(cos_ba)) / v_o,
        p_v=p_v,
        mu_v_rate_radps=k.fpa_rate_radps - phi_dot,
        nudot_over_nu_ps=c.nudot_over_nu,
        p_v_rate_ps=vrc * (-(p_v**3) * r_rv / (r_v**2)),
        inside_rectangle=inside_rectangle,
    )


@dataclass(frozen=True, slots=True)
class PlaneGeometry:
    """Both planes' cone inputs of every pair.

    The fields are those of :class:`HorizontalGeometry` and :class:`VerticalGeometry`.
    """

    horizontal: HorizontalGeometry
    vertical: VerticalGeometry

    def __getattr__(self, name: str) -> FloatArray:
        for part in (self.horizontal, self.vertical):
            if name in type(part).__dataclass_fields__:
                value: FloatArray = getattr(part, name)
                return value
        raise AttributeError(name)


def plane_geometry(k: PairKinematics, corr: Corrections) -> PlaneGeometry:
    """Both planes' geometry of every pair (a convenience for inspection and tests)."""
    with np.errstate(all="ignore"):
        w = k.wrapped()
        c = common_terms(w)
        return PlaneGeometry(horizontal_geometry(w, corr, c), vertical_geometry(w, corr, c))
