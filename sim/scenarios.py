"""Encounters for the ideal simulation: the thesis's five, and user files (local ENU, m, s, rad).

The thesis (Ch. IV §2.1, App. C) gives only the angle classes of its encounters. The geometry is
the oracle's ``make_scenario.m``: every aircraft starts at distance d from the origin, flying
straight at it at 14 m/s, co-altitude, with d = 14 m/s x the thesis's CPA time, so that without
avoidance all would reach the origin at that time. Approaching is 135 degrees, converging 45.

A scenario file (TOML) looks like this; angles in degrees, courses clockwise from north::

    name = "crossing"
    duration_s = 60.0
    dt_s = 0.1                  # optional, default 0.1
    layer = "production"        # optional: thesis | corrected | production
    rates = "none"              # optional: none | commands (what is reported as measured rates)

    [params]                    # optional: swarm_ca.core.AvoidanceParams fields
    dmax_m = 400.0

    [[aircraft]]
    id = 1
    position_m = [0.0, -300.0, 100.0]   # east, north, up
    course_deg = 0.0
    speed_mps = 14.0
    fpa_deg = 0.0               # optional
    cooperative = true          # optional
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from swarm_ca.core import AvoidanceParams

Layer = Literal["thesis", "corrected", "production"]
Rates = Literal["none", "commands"]
LAYERS: tuple[Layer, ...] = ("thesis", "corrected", "production")

THESIS_SPEED_MPS = 14.0
# Thesis Ch. IV §2.1 and App. C: time of closest approach of each ideal encounter.
THESIS_CPA_S: dict[str, float] = {
    "headon": 19.5,
    "approaching": 32.9,
    "abeam": 23.4,
    "converging": 55.0,
    "threeship": 31.1,
}
# Angle of each aircraft's course, counter-clockwise from the first (make_scenario.m).
_COURSES_DEG: dict[str, tuple[float, ...]] = {
    "headon": (0.0, 180.0),
    "approaching": (0.0, 135.0),
    "abeam": (0.0, 90.0),
    "converging": (0.0, 45.0),
    "threeship": (0.0, 120.0, 240.0),
}
THESIS_SCENARIOS: tuple[str, ...] = tuple(_COURSES_DEG)


class ScenarioError(ValueError):
    """A scenario file or definition that cannot be flown; the message names the field."""


@dataclass(frozen=True, slots=True)
class AircraftInit:
    """Initial state of one aircraft (course alpha counter-clockwise from east)."""

    vehicle_id: int
    pos_enu_m: tuple[float, float, float]
    course_rad: float
    speed_mps: float
    fpa_rad: float = 0.0
    cooperative: bool = True


@dataclass(frozen=True, slots=True)
class Scenario:
    """An encounter to fly."""

    name: str
    aircraft: tuple[AircraftInit, ...]
    duration_s: float
    dt_s: float = 0.1
    layer: Layer = "production"
    rates: Rates = "none"
    params: AvoidanceParams = field(default_factory=AvoidanceParams)
    thesis_cpa_s: float | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if not self.aircraft:
            raise ScenarioError(f"{self.name}: aircraft: at least one aircraft is needed")
        ids = [a.vehicle_id for a in self.aircraft]
        if len(set(ids)) != len(ids):
            raise ScenarioError(f"{self.name}: aircraft.id: ids must be unique, got {ids}")
        if sum(a.cooperative for a in self.aircraft) < 1:
            raise ScenarioError(f"{self.name}: aircraft.cooperative: no cooperative aircraft")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ScenarioError(f"{self.name}: duration_s must be > 0, got {self.duration_s}")
        if not (math.isfinite(self.dt_s) and 0 < self.dt_s <= self.duration_s):
            raise ScenarioError(f"{self.name}: dt_s must be in (0, duration_s], got {self.dt_s}")
        if self.layer not in LAYERS:
            raise ScenarioError(f"{self.name}: layer must be one of {LAYERS}, got {self.layer!r}")
        if self.rates not in ("none", "commands"):
            raise ScenarioError(f"{self.name}: rates must be 'none' or 'commands'")

    @property
    def n_steps(self) -> int:
        """Number of decision steps after t = 0."""
        return round(self.duration_s / self.dt_s)


def thesis_scenario(
    name: str,
    *,
    rot_rad: float = 0.0,
    offset_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    distance_m: float | None = None,
    speed_mps: float = THESIS_SPEED_MPS,
    duration_s: float | None = None,
    layer: Layer = "production",
    rates: Rates = "none",
    params: AvoidanceParams | None = None,
) -> Scenario:
    """One of the thesis's ideal encounters, optionally rotated and translated as a whole.

    Parameters
    ----------
    name : {"headon", "approaching", "abeam", "converging", "threeship"}
    rot_rad : float
        Rotation of the whole scene about the collision point (physically irrelevant).
    offset_enu_m : tuple of float
        Translation of the whole scene.
    distance_m : float, optional
        Initial distance of every aircraft from the collision point (default: 14 m/s x the
        thesis's CPA time).
    duration_s : float, optional
        Default: the nominal collision time plus 25 s, rounded up.
    """
    if name not in _COURSES_DEG:
        raise ScenarioError(f"unknown scenario {name!r}; known: {', '.join(THESIS_SCENARIOS)}")
    t_cpa = THESIS_CPA_S[name]
    d = speed_mps * t_cpa if distance_m is None else distance_m
    aircraft = []
    for k, deg in enumerate(_COURSES_DEG[name]):
        course = math.radians(deg) + rot_rad
        x = -d * math.cos(course)
        y = -d * math.sin(course)
        # Exact zeros where the geometry says so (as make_scenario.m).
        x = 0.0 if abs(x) < 1e-9 else x
        y = 0.0 if abs(y) < 1e-9 else y
        aircraft.append(
            AircraftInit(
                vehicle_id=k + 1,
                pos_enu_m=(x + offset_enu_m[0], y + offset_enu_m[1], offset_enu_m[2]),
                course_rad=course,
                speed_mps=speed_mps,
            )
        )
    return Scenario(
        name=name,
        aircraft=tuple(aircraft),
        duration_s=float(math.ceil(d / speed_mps + 25.0)) if duration_s is None else duration_s,
        layer=layer,
        rates=rates,
        params=AvoidanceParams() if params is None else params,
        thesis_cpa_s=t_cpa,
        description=f"thesis {name}, d = {d:.1f} m, rotated {math.degrees(rot_rad):.1f} deg",
    )


def with_layer(scenario: Scenario, layer: Layer) -> Scenario:
    """The same encounter flown by another layer of the core."""
    return replace(scenario, layer=layer)


def _need(table: Mapping[str, Any], key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if key not in table:
        raise ScenarioError(f"{where}.{key}: missing")
    value = table[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        raise ScenarioError(f"{where}.{key}: expected {kind}, got {value!r}")
    return value


def _number(table: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in table and default is not None:
        return default
    v = _need(table, key, where, (int, float))
    if not math.isfinite(float(v)):
        raise ScenarioError(f"{where}.{key}: must be finite, got {v!r}")
    return float(v)


def scenario_from_mapping(data: Mapping[str, Any], *, source: str = "scenario") -> Scenario:
    """A scenario from a parsed TOML document; errors name the field and the problem."""
    known = {"name", "duration_s", "dt_s", "layer", "rates", "params", "aircraft", "description"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ScenarioError(f"{source}: unknown field(s) {', '.join(unknown)}")
    name = str(data.get("name", Path(source).stem))
    rows = _need(data, "aircraft", source, list)
    aircraft = []
    for k, row in enumerate(rows):
        where = f"{source}: aircraft[{k}]"
        if not isinstance(row, Mapping):
            raise ScenarioError(f"{where}: must be a table")
        extra = sorted(
            set(row) - {"id", "position_m", "course_deg", "speed_mps", "fpa_deg", "cooperative"}
        )
        if extra:
            raise ScenarioError(f"{where}: unknown field(s) {', '.join(extra)}")
        vid = _need(row, "id", where, int)
        if not 1 <= vid <= 2**32 - 1:
            raise ScenarioError(f"{where}.id: must be in 1..4294967295, got {vid}")
        pos = _need(row, "position_m", where, list)
        if len(pos) != 3 or not all(isinstance(v, int | float) and math.isfinite(v) for v in pos):
            raise ScenarioError(f"{where}.position_m: expected [east, north, up] in metres")
        speed = _number(row, "speed_mps", where)
        if speed < 0:
            raise ScenarioError(f"{where}.speed_mps: must be >= 0, got {speed}")
        fpa = _number(row, "fpa_deg", where, 0.0)
        if abs(fpa) >= 90:
            raise ScenarioError(f"{where}.fpa_deg: must be within (-90, 90), got {fpa}")
        coop = row.get("cooperative", True)
        if not isinstance(coop, bool):
            raise ScenarioError(f"{where}.cooperative: expected true or false, got {coop!r}")
        aircraft.append(
            AircraftInit(
                vehicle_id=vid,
                pos_enu_m=(float(pos[0]), float(pos[1]), float(pos[2])),
                course_rad=math.pi / 2.0 - math.radians(_number(row, "course_deg", where)),
                speed_mps=speed,
                fpa_rad=math.radians(fpa),
                cooperative=coop,
            )
        )
    params_table = data.get("params", {})
    if not isinstance(params_table, Mapping):
        raise ScenarioError(f"{source}: params: must be a table")
    try:
        params = AvoidanceParams.from_mapping(params_table)
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{source}: params: {exc}") from exc
    try:
        return Scenario(
            name=name,
            aircraft=tuple(aircraft),
            duration_s=_number(data, "duration_s", source),
            dt_s=_number(data, "dt_s", source, 0.1),
            layer=data.get("layer", "production"),
            rates=data.get("rates", "none"),
            params=params,
            description=str(data.get("description", "")),
        )
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from exc


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file (TOML, see the module docstring)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read: {exc.strerror}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from exc
    return scenario_from_mapping(data, source=str(p))
