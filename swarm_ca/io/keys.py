"""Bus key expressions (DESIGN.md §3): ``swarm/{fleet}/{category}/{id}``, category first for ACLs.

Rules
-----
1. Every data key is ``swarm/{fleet}/{category}/{entity_id}`` with category one of ``state``,
   ``track``, ``intent``, ``cmd``; presence keys are ``swarm/{fleet}/alive/{role}/{entity_id}``.
2. ``fleet`` and ``role`` match ``[A-Za-z0-9_-]+``, so they can never contain a key-expression
   wildcard or separator.
3. ``entity_id`` is written in canonical decimal (no sign, no leading zero) and lies in
   ``1 .. 2**32 - 1``. Only the canonical form parses, so one id has exactly one key and the
   latest-value store can never hold one vehicle under two keys.
4. A key outside this scheme parses to ``None``; it never raises.
"""

from __future__ import annotations

import re
from enum import StrEnum
from typing import Final, NamedTuple

ROOT: Final = "swarm"
MAX_ENTITY_ID: Final = 2**32 - 1

_NAME = re.compile(r"[A-Za-z0-9_-]+")
_ID = re.compile(r"[1-9][0-9]{0,9}")


class Category(StrEnum):
    """The category segment of a key; the data categories equal their message's ``kind`` tag."""

    STATE = "state"
    TRACK = "track"
    INTENT = "intent"
    CMD = "cmd"
    ALIVE = "alive"


DATA_CATEGORIES: Final = (Category.STATE, Category.TRACK, Category.INTENT, Category.CMD)


class BusKey(NamedTuple):
    """A parsed key: its category, the id it names, and (presence keys only) the role."""

    category: Category
    entity_id: int
    role: str | None = None


def validate_name(name: str, *, what: str = "fleet") -> str:
    """Return ``name`` if it is a valid fleet or role name (rule 2), else raise ``ValueError``."""
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise ValueError(f"{what} name must match [A-Za-z0-9_-]+, got {name!r}")
    return name


def validate_entity_id(entity_id: int) -> int:
    """Return ``entity_id`` if it is a valid vehicle or sensor id (rule 3), else raise."""
    if isinstance(entity_id, bool) or not isinstance(entity_id, int):
        raise ValueError(f"entity id must be an int, got {entity_id!r}")
    if not 1 <= entity_id <= MAX_ENTITY_ID:
        raise ValueError(f"entity id must be in 1..{MAX_ENTITY_ID}, got {entity_id}")
    return entity_id


def data_key(fleet: str, category: Category, entity_id: int) -> str:
    """The key ``swarm/{fleet}/{category}/{entity_id}`` of one data stream."""
    if category is Category.ALIVE:
        raise ValueError("presence keys carry a role: use alive_key()")
    return f"{ROOT}/{validate_name(fleet)}/{category.value}/{validate_entity_id(entity_id)}"


def state_key(fleet: str, vehicle_id: int) -> str:
    """``swarm/{fleet}/state/{vehicle_id}``: one vehicle's ``VehicleState``."""
    return data_key(fleet, Category.STATE, vehicle_id)


def track_key(fleet: str, sensor_id: int) -> str:
    """``swarm/{fleet}/track/{sensor_id}``: one sensor's ``TrackReport``."""
    return data_key(fleet, Category.TRACK, sensor_id)


def intent_key(fleet: str, vehicle_id: int) -> str:
    """``swarm/{fleet}/intent/{vehicle_id}``: one agent's ``Intent``."""
    return data_key(fleet, Category.INTENT, vehicle_id)


def cmd_key(fleet: str, vehicle_id: int) -> str:
    """``swarm/{fleet}/cmd/{vehicle_id}``: the ground station's ``Command`` for one vehicle."""
    return data_key(fleet, Category.CMD, vehicle_id)


def alive_key(fleet: str, role: str, entity_id: int) -> str:
    """``swarm/{fleet}/alive/{role}/{entity_id}``: a liveliness token."""
    name = validate_name(role, what="role")
    return f"{ROOT}/{validate_name(fleet)}/alive/{name}/{validate_entity_id(entity_id)}"


def category_wildcard(fleet: str, category: Category) -> str:
    """The key expression matching every key of one category in a fleet."""
    if category is Category.ALIVE:
        return f"{ROOT}/{validate_name(fleet)}/alive/*/*"
    return f"{ROOT}/{validate_name(fleet)}/{category.value}/*"


def parse_key(key: str, *, fleet: str) -> BusKey | None:
    """Parse a key of ``fleet``; ``None`` for a key outside the scheme or of another fleet."""
    parts = key.split("/")
    if len(parts) < 4 or parts[0] != ROOT or parts[1] != fleet:
        return None
    try:
        category = Category(parts[2])
    except ValueError:
        return None
    if category is Category.ALIVE:
        if len(parts) != 5 or _NAME.fullmatch(parts[3]) is None:
            return None
        role, id_text = parts[3], parts[4]
    else:
        if len(parts) != 4:
            return None
        role, id_text = None, parts[3]
    if _ID.fullmatch(id_text) is None:
        return None
    entity_id = int(id_text)
    if entity_id > MAX_ENTITY_ID:
        return None
    return BusKey(category, entity_id, role)
