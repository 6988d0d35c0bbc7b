"""Sensor kinematics and uncertainty: course/speed <-> NED m/s, 95 % bounds -> 1-sigma (SI).

Rules
-----
1. Courses are degrees clockwise from true north (as ADS-B and Remote ID send them); velocities
   are NED m/s; a climb rate is up positive, so NED down is its negative.
2. A sensor's accuracy category bounds an error at 95 %. A *horizontal* bound is the radius of
   the 95 % circle of a circular two-dimensional normal error, which is
   ``sqrt(-2 ln 0.05) = 2.448`` per-axis sigmas (the Rayleigh quantile); a *vertical* (one-axis)
   bound is two-sided, ``1.960`` sigmas. The ``pos_sigma_h_m`` / ``vel_sigma_h_mps`` of a
   :class:`~swarm_ca.io.messages.Track` are per-axis sigmas of the horizontal error.
3. A value quantised to steps of ``q`` (rounded) carries ``q / sqrt(12)`` of uniform error;
   independent errors add in quadrature.
"""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import Final

from swarm_ca.io.messages import Vec3

K95_HORIZONTAL: Final = math.sqrt(-2.0 * math.log(0.05))
"""Radius of the 95 % circle of a circular 2-D normal, in per-axis sigmas (2.448)."""
K95_VERTICAL: Final = NormalDist().inv_cdf(0.975)
"""Half-width of the two-sided 95 % interval of a 1-D normal, in sigmas (1.960)."""


def ned_from_course(*, course_deg: float, speed_h_mps: float, climb_mps: float) -> Vec3:
    """The NED velocity of a course over ground, a horizontal speed and a climb rate (rule 1).

    Parameters
    ----------
    course_deg : float
        Course over ground, degrees clockwise from true north.
    speed_h_mps : float
        Horizontal speed, m/s, ``>= 0``.
    climb_mps : float
        Vertical speed, m/s, up positive.

    Returns
    -------
    tuple of 3 float
        (north, east, down), m/s.
    """
    course_rad = math.radians(course_deg)
    return (
        speed_h_mps * math.cos(course_rad),
        speed_h_mps * math.sin(course_rad),
        -climb_mps,
    )


def course_from_ned(vel_ned_mps: Vec3) -> tuple[float, float, float]:
    """(course deg clockwise from north in [0, 360), horizontal speed m/s, climb m/s up)."""
    north, east, down = vel_ned_mps
    course_deg = math.degrees(math.atan2(east, north)) % 360.0
    return course_deg, math.hypot(north, east), -down


def sigma_from_95_horizontal(radius_95: float) -> float:
    """Per-axis sigma of a circular 2-D normal whose 95 % circle has this radius (rule 2)."""
    return radius_95 / K95_HORIZONTAL


def sigma_from_95_vertical(bound_95: float) -> float:
    """Sigma of a 1-D normal whose two-sided 95 % interval is ``+-bound_95`` (rule 2)."""
    return bound_95 / K95_VERTICAL


def quantization_sigma(step: float) -> float:
    """Sigma of the uniform error of rounding to steps of ``step`` (rule 3)."""
    return step / math.sqrt(12.0)
