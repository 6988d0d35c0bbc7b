"""The collision cone of one plane (swarm_ca.core.cones) against its closed form.

Angles in radians relative to the line of sight; speeds as the own speed's multiple (inv_nu).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from swarm_ca.core.aggregation import arc_contains
from swarm_ca.core.cones import collision_cone, heading_may_collide

PROPERTY = settings(max_examples=300, deadline=None)
angles = st.floats(-math.pi, math.pi)
inv_nus = st.floats(0.0, 6.0) | st.sampled_from([0.0, 1.0, 0.5, 2.0])
ps = st.floats(1e-3, 30.0)


def _in_cone(mu: float, inv_nu: float, p: float, eta: float) -> tuple[bool, bool]:
    """(a piece of the exact cone contains eta, the cone is the full circle).

    Pieces as the decision keeps them (avoidance rule 2): narrower than 1e-4 rad or wider
    than 2*pi - 1e-4 are dropped (a piece of width 0 at exactly nu = 1 would otherwise read as
    the whole circle).
    """
    z = np.zeros(1)
    c = collision_cone(
        np.array([mu]), np.array([inv_nu]), np.array([p]), z, z, z, exact_slow_ownship=True
    )
    dn, up = c.dn_rad[0, : int(c.count[0])], c.up_rad[0, : int(c.count[0])]
    width = np.abs(up - dn)
    kept = (width > 1e-4) & (width < 2.0 * math.pi - 1e-4)
    inside = arc_contains(dn[kept], up[kept], np.full(int(kept.sum()), eta))
    return bool(inside.any()), bool(c.full_circle[0])


def _closed(mu: float, inv_nu: float, p: float, eta: float) -> tuple[float, float]:
    """The closed form's two margins: -w_x, and p^2 w_x^2 - w_y^2 (both > 0: a hit)."""
    wx = inv_nu * math.cos(mu) - math.cos(eta)
    wy = inv_nu * math.sin(mu) - math.sin(eta)
    return -wx, p * p * wx * wx - wy * wy


@PROPERTY
@given(angles, inv_nus, ps, angles)
@example(0.3, 1.0, 0.2, 0.3)  # intruder as fast as the own-ship, on the same course: w = 0
@example(0.001, 1.0, 1.0, 0.0)  # nu = 1 exactly: a piece of width 0
@example(math.pi, 3.0, 0.5, 0.0)  # a fast intruder head-on
def test_a_heading_in_the_cone_is_a_hit_of_the_closed_form(
    mu: float, inv_nu: float, p: float, eta: float
) -> None:
    member, full = _in_cone(mu, inv_nu, p, eta)
    hit = bool(heading_may_collide(np.array([mu]), np.array([inv_nu]), np.array([p]),
                                   np.array([eta]), rel_tol=1e-9)[0])  # fmt: skip
    if member or full:
        assert hit


@PROPERTY
@given(angles, inv_nus, ps, angles)
def test_a_clear_hit_of_the_closed_form_is_in_the_cone(
    mu: float, inv_nu: float, p: float, eta: float
) -> None:
    closing, inside = _closed(mu, inv_nu, p, eta)
    assume(closing > 1e-6 and inside > 1e-6 * (1.0 + p * p))
    member, full = _in_cone(mu, inv_nu, p, eta)
    assert member or full


@PROPERTY
@given(angles, inv_nus, ps, angles)
def test_a_clear_miss_of_the_closed_form_is_outside_the_cone(
    mu: float, inv_nu: float, p: float, eta: float
) -> None:
    closing, inside = _closed(mu, inv_nu, p, eta)
    assume(closing < -1e-6 or inside < -1e-6 * (1.0 + p * p))
    assert not any(_in_cone(mu, inv_nu, p, eta))
    assert not heading_may_collide(
        np.array([mu]), np.array([inv_nu]), np.array([p]), np.array([eta]), rel_tol=1e-9
    )[0]


def test_non_finite_inputs_are_hits() -> None:
    got = heading_may_collide(
        np.array([0.1, np.nan, 0.1, 0.1]),
        np.array([1.0, 1.0, np.inf, 1.0]),
        np.array([0.5, 0.5, 0.5, np.nan]),
        np.array([2.0, 2.0, 2.0, 2.0]),
        rel_tol=1e-9,
    )
    assert got.tolist() == [False, True, True, True]
