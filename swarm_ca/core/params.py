"""Parameters of the production avoidance layer, with units in the names (SI, rad).

Defaults: the thesis's Table 3-7 (DMAX 400 m, lateral separation R 30 m, vertical offset VO 10 m),
N = 2 (Ch. IV §2.1), dt 0.1 s, and the production options on (tie rule, minimum-speed rule,
command limits, pruning radius 1.5 x DMAX, and the safeguards for uncertain tracks: escape rule,
latch hold, path speed rule). :meth:`AvoidanceParams.options_off` gives the corrected algorithm
with every production option off.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, Final


def _positive(name: str, value: float) -> None:
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not (number and math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True, slots=True)
class CommandLimits:
    """Saturation of the avoidance commands (the thesis has none, CORRECTIONS "Not corrected").

    PN bound rates grow without bound as a cone appears, vanishes or splits, and as the range
    approaches R; a real airframe cannot follow such commands.
    """

    turn_rate_max_radps: float = 0.5
    fpa_rate_max_radps: float = 0.3
    accel_max_mps2: float = 3.0

    def __post_init__(self) -> None:
        for f in fields(self):
            _positive(f"limits.{f.name}", getattr(self, f.name))


PRUNE_FACTOR: Final = 1.5
"""The default pruning radius in units of DMAX."""


class _FollowsDmax(float):
    """The type of the pruning radius's default: replaced by ``PRUNE_FACTOR * dmax_m``."""


_FOLLOWS_DMAX: Final = _FollowsDmax(PRUNE_FACTOR * 400.0)


@dataclass(frozen=True, slots=True)
class AvoidanceParams:
    """Parameters of the production layer.

    Attributes
    ----------
    dmax_m : float
        Range below which avoidance commands are issued (Table 3-7 "Range"). Cones are built for
        every intruder inside the pruning radius; DMAX gates the commands (FIXES K4).
    r_lat_m, vo_m : float
        Lateral separation radius and vertical offset of the protected cylinder (Table 3-7);
        intruders may carry their own larger values (uncertain tracks).
    nav_gain : float
        Proportional-navigation constant N.
    dt_s : float
        Decision period; integration step of the Kestrel speed and pitch commands (Eqs. (9)-(10)).
    prune_radius_m : float or None
        Intruders farther than this (slant range) are not considered at all; must be >= DMAX.
        Not given: ``PRUNE_FACTOR`` (1.5) times ``dmax_m``. None considers every intruder (the
        thesis).
    tie_rule : bool
        Break exact ties of the bound rates deterministically (right turn; climb, then the
        coordination by id), instead of by rounding.
    tie_rel_tol : float
        Relative tolerance under which two bound rates count as tied.
    min_speed_rule : bool
        Evaluate an own-ship slower than ``min_speed_mps`` (a hovering multirotor) as if it flew
        at that speed along its course; intruders slower than ``stationary_speed_mps`` are
        static obstacles.
    min_speed_mps, stationary_speed_mps : float
    max_abs_fpa_rad : float
        With the minimum-speed rule, flight-path angles are evaluated within this bound so the
        horizontal speed never vanishes.
    limits : CommandLimits or None
        Saturation of the commands; None leaves them unbounded (the thesis).
    setpoint_lead_s : float
        Look-ahead of the velocity-vector setpoint form.
    escape_rule : bool
        Inside an intruder's protected volume (the thesis's violation, where it commands
        nothing), or where no heading escapes in either plane, fly the range-opening manoeuvre
        (``swarm_ca.core.fleet`` rule 8).
    escape_fpa_rad : float
        The flight-path angle the escape climbs or descends to, at most ``max_abs_fpa_rad``.
    latch_hold_margin : float or None
        Keep a latched guidance bound or vertical sense that the decision would release while
        some intruder inside DMAX is predicted to pass horizontally within (1 + margin) times
        its R, or nothing is in sight (rule 9); None releases them at the first clear tick (the
        thesis). No unit.
    path_speed_rule : bool
        No slowdown while an intruder's path crosses the own-ship's protected volume where it
        is (rule 10).
    gate_screen : bool
        Speed only, the commands unchanged: skip, before their cones are built, the own-ships
        that the DMAX gate (rule 7) would clear because no single intruder closer than DMAX
        threatens them in both planes (tested without the cones). Their ``evaluate`` decisions
        before the gate then read "clear"; off, those are computed in full as the corrected
        ``cc_pn_aa`` computes them. About a third of the centralised step at N = 1000
        (``benchmarks/bench_core.py``).
    clear_margin : float or None
        An own-ship in an encounter (a guidance bound or a vertical sense latched) evaluates
        its intruders' protected volumes grown by (1 + margin) in R and VO (rule 11): its
        conflict starts at the volume but ends only clear of the grown one, so the velocity it
        holds afterwards passes (1 + margin) R away instead of exactly R. None ends the conflict
        at the cone's edge (the thesis). No unit.
    hand_rel_tol : float or None
        The common hand: in the horizontal plane, a fresh guidance-bound choice whose two bound
        rates differ by less than this fraction (relative to the larger) is made as the tie
        rule makes an exact tie's: the bound whose command turns right. Near a symmetric
        encounter the table's choice follows the sign of a perturbation (a microradian turns
        an exact head-on both left), and aircraft that decide on their own clocks see different
        perturbations: some decide on the tie, others on the perturbed geometry, and they turn
        opposite hands. In [0, 1); None leaves near ties to the table (the thesis). No unit.
    integrator_hold : bool
        Keep the Kestrel pitch and speed integrators (Eqs. (9)-(10)), from which the velocity
        setpoint's climb and speed are built, through a gap in the conflict while the
        encounter's choices stay latched (rule 12). Off, every tick out of conflict
        re-initialises them from the reported flight-path angle and speed, as the thesis code
        does (``mult_uas_aa``: ``tcK = gamma``, ``vcK = V``): behind noisy or gusty telemetry a
        one-tick gap restarted a climb from a momentary descent.

    Notes
    -----
    The three safeguards are on by default because they are clearly better against uncertain
    tracks and change nothing measurable elsewhere (``benchmarks/study_noisy_tracks.py``): a
    non-cooperative intruder head-on through the realistic sensor and k = 2 widening lost
    separation in 3 of 40 seeds (11 of 200) without them and in none of 1000 with them; the
    latch hold is the largest part, the escape and the path speed rule each remove the rest.
    The thesis scenarios keep their goldens except the head-on, where the path speed rule
    keeps the speed (closest approach 19.4 s instead of 19.7 s, thesis 19.5 s; miss 30.4 m
    instead of 30.1 m), and the Monte-Carlo batch of ``bench_sim.py`` keeps 29 losses of
    separation in 10 000 while near collisions fall from 13 to 5 (the escape).

    The clear margin (rule 11) is on for the same reason against delay: a decentralised
    three-ship through the real stack (bus, tick and autopilot delays) had its closest pair
    27.1-40.4 m apart in nine runs (30.9 and 31.0 m in two) where the ideal simulation passes
    30.5 m, and with it 46.4-48.4 m in five runs (head-on 36.9-50.6 m; a sixth run kept
    separation vertically after a late conflict, which the latched hold setpoint of
    ``swarm_ca.io.encounter`` rule 5 then addressed). The thesis
    scenarios miss by 36.7-37.8 m instead of 30.0-30.5 m; the Monte-Carlo batch with the route
    return loses separation in 34 of 10 000 instead of 224, without the return in 33 instead of
    29 (ten encounters that start side by side, 49-77 m apart at 1-4 m/s, are lost instead of
    six others): ``bench_sim.py``.

    The common hand (``hand_rel_tol`` 0.1) is on for the decentralised symmetric encounter: in
    eight real-stack trials of the head-on and the three-ship (``benchmarks/study_stack.py``)
    without it, one three-ship aircraft took the other hand in four and the group flew 104-188
    m from its routes; with it none did (largest deviation 33 m). The Monte-Carlo batch is
    unchanged within one encounter (32 losses of 10 000 instead of 33, 33 instead of 34 with
    the return; 5 near collisions either way).

    The integrator hold (rule 12) is on for gusts and noisy telemetry: the decentralised
    realistic three-ship of ``benchmarks/study_lag.py`` lost separation in 16 of 300 trials
    without it and in 11 with it (route deviation p95 103 m with it, 123 m without); its
    ideal plant and its lags alone give the same figures either way, and the thesis scenarios
    fly the commanded rates, not the Kestrel triple or the setpoint built from it.
    """

    dmax_m: float = 400.0
    r_lat_m: float = 30.0
    vo_m: float = 10.0
    nav_gain: float = 2.0
    dt_s: float = 0.1
    prune_radius_m: float | None = _FOLLOWS_DMAX
    tie_rule: bool = True
    tie_rel_tol: float = 1e-9
    min_speed_rule: bool = True
    min_speed_mps: float = 1.0
    stationary_speed_mps: float = 0.05
    max_abs_fpa_rad: float = 1.2
    limits: CommandLimits | None = field(default_factory=CommandLimits)
    setpoint_lead_s: float = 1.0
    escape_rule: bool = True
    escape_fpa_rad: float = 0.35
    latch_hold_margin: float | None = 1.0
    path_speed_rule: bool = True
    gate_screen: bool = True
    clear_margin: float | None = 0.2
    hand_rel_tol: float | None = 0.1
    integrator_hold: bool = True

    def __post_init__(self) -> None:
        for name in _SWITCHES:
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.limits is not None and not isinstance(self.limits, CommandLimits):
            raise ValueError("limits must be a CommandLimits or None")
        for name in (
            "dmax_m",
            "r_lat_m",
            "vo_m",
            "nav_gain",
            "dt_s",
            "tie_rel_tol",
            "min_speed_mps",
            "stationary_speed_mps",
            "max_abs_fpa_rad",
            "setpoint_lead_s",
            "escape_fpa_rad",
        ):
            _positive(name, getattr(self, name))
        for name in ("latch_hold_margin", "clear_margin"):
            m = getattr(self, name)
            number = isinstance(m, int | float) and not isinstance(m, bool)
            if m is not None and not (number and math.isfinite(m) and m >= 0.0):
                raise ValueError(f"{name} must be >= 0 or None, got {m!r}")
        h = self.hand_rel_tol
        if h is not None and not (
            isinstance(h, int | float) and not isinstance(h, bool) and 0.0 <= h < 1.0
        ):
            raise ValueError(f"hand_rel_tol must be in [0, 1) or None, got {h!r}")
        if type(self.prune_radius_m) is _FollowsDmax:
            object.__setattr__(self, "prune_radius_m", PRUNE_FACTOR * self.dmax_m)
        if self.prune_radius_m is not None:
            _positive("prune_radius_m", self.prune_radius_m)
            if self.prune_radius_m < self.dmax_m:
                raise ValueError(
                    f"prune_radius_m ({self.prune_radius_m}) must be >= dmax_m ({self.dmax_m}): "
                    "commands are gated at DMAX, so every intruder within DMAX must have a cone"
                    f" (leave it out to follow dmax_m: {PRUNE_FACTOR:g} x dmax_m)"
                )
        if self.max_abs_fpa_rad >= math.pi / 2.0:
            raise ValueError("max_abs_fpa_rad must be below pi/2")
        if self.escape_fpa_rad > self.max_abs_fpa_rad:
            raise ValueError(
                f"escape_fpa_rad ({self.escape_fpa_rad}) must not exceed max_abs_fpa_rad "
                f"({self.max_abs_fpa_rad})"
            )
        if self.r_lat_m >= self.dmax_m:
            raise ValueError(
                f"r_lat_m ({self.r_lat_m}) must be smaller than dmax_m ({self.dmax_m})"
            )

    @classmethod
    def options_off(cls, **overrides: Any) -> AvoidanceParams:
        """The corrected algorithm with every production option off (no pruning)."""
        base = cls(
            prune_radius_m=None,
            tie_rule=False,
            min_speed_rule=False,
            limits=None,
            escape_rule=False,
            latch_hold_margin=None,
            path_speed_rule=False,
            gate_screen=False,
            clear_margin=None,
            hand_rel_tol=None,
            integrator_hold=False,
        )
        return replace(base, **overrides)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> AvoidanceParams:
        """Parameters from a mapping (a parsed TOML table); unknown keys are an error.

        ``limits`` may be a table with the :class:`CommandLimits` fields, or ``false`` for none;
        ``prune_radius_m``, ``latch_hold_margin`` and ``clear_margin`` may be ``false`` for
        none.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown avoidance parameter(s) {', '.join(unknown)}; "
                f"known: {', '.join(sorted(known))}"
            )
        kw: dict[str, Any] = dict(data)
        if "limits" in kw:
            lim = kw["limits"]
            if lim is False or lim is None:
                kw["limits"] = None
            elif isinstance(lim, Mapping):
                lim_known = {f.name for f in fields(CommandLimits)}
                bad = sorted(set(lim) - lim_known)
                if bad:
                    raise ValueError(f"unknown limits field(s) {', '.join(bad)}")
                kw["limits"] = CommandLimits(**lim)
            else:
                raise ValueError("limits must be a table of CommandLimits fields or false")
        for name in ("prune_radius_m", "latch_hold_margin", "clear_margin", "hand_rel_tol"):
            if kw.get(name) is False:
                kw[name] = None
        for name in _SWITCHES:
            if name in kw and not isinstance(kw[name], bool):
                raise ValueError(f"{name} must be true or false, got {kw[name]!r}")
        return cls(**kw)


_SWITCHES = (
    "tie_rule",
    "min_speed_rule",
    "escape_rule",
    "path_speed_rule",
    "gate_screen",
    "integrator_hold",
)
