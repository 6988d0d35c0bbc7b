"""The functional core: collision cones, aggregation, guidance and coordination (numpy only).

Public entry points:

- :func:`fleet_step` (centralised) and :func:`decide_own` (decentralised), the production layer;
- :mod:`swarm_ca.core.thesis`, the thesis-shaped adapters (thesis-exact and corrected).
"""

from swarm_ca.core.corrections import CORRECTED, THESIS, Corrections
from swarm_ca.core.fleet import (
    AircraftMemory,
    AvoidanceFlags,
    Decision,
    FleetDecision,
    FleetMemory,
    Snapshot,
    Traffic,
    decide_own,
    evaluate,
    fleet_step,
)
from swarm_ca.core.params import AvoidanceParams, CommandLimits

__all__ = [
    "CORRECTED",
    "THESIS",
    "AircraftMemory",
    "AvoidanceFlags",
    "AvoidanceParams",
    "CommandLimits",
    "Corrections",
    "Decision",
    "FleetDecision",
    "FleetMemory",
    "Snapshot",
    "Traffic",
    "decide_own",
    "evaluate",
    "fleet_step",
]
