from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm_ca.io.keys import (
    MAX_ENTITY_ID,
    BusKey,
    Category,
    alive_key,
    category_wildcard,
    cmd_key,
    data_key,
    intent_key,
    parse_key,
    state_key,
    track_key,
    validate_name,
)

names = st.from_regex(r"[A-Za-z0-9_-]{1,12}", fullmatch=True)
ids = st.integers(min_value=1, max_value=MAX_ENTITY_ID)
data_categories = st.sampled_from([Category.STATE, Category.TRACK, Category.INTENT, Category.CMD])


def test_builders_follow_design_section_3() -> None:
    assert state_key("alpha", 7) == "swarm/alpha/state/7"
    assert track_key("alpha", 100) == "swarm/alpha/track/100"
    assert intent_key("alpha", 7) == "swarm/alpha/intent/7"
    assert cmd_key("alpha", 7) == "swarm/alpha/cmd/7"
    assert alive_key("alpha", "agent", 7) == "swarm/alpha/alive/agent/7"
    assert category_wildcard("alpha", Category.STATE) == "swarm/alpha/state/*"
    assert category_wildcard("alpha", Category.ALIVE) == "swarm/alpha/alive/*/*"


@given(fleet=names, category=data_categories, entity_id=ids)
def test_data_keys_round_trip(fleet: str, category: Category, entity_id: int) -> None:
    key = data_key(fleet, category, entity_id)
    assert parse_key(key, fleet=fleet) == BusKey(category, entity_id, None)


@given(fleet=names, role=names, entity_id=ids)
def test_alive_keys_round_trip(fleet: str, role: str, entity_id: int) -> None:
    key = alive_key(fleet, role, entity_id)
    assert parse_key(key, fleet=fleet) == BusKey(Category.ALIVE, entity_id, role)


@pytest.mark.parametrize(
    "key",
    [
        "swarm/alpha/state/007",  # not canonical: one id, one key
        "swarm/alpha/state/+7",
        "swarm/alpha/state/0",
        "swarm/alpha/state/-1",
        f"swarm/alpha/state/{MAX_ENTITY_ID + 1}",
        "swarm/alpha/state/abc",
        "swarm/alpha/state/",
        "swarm/alpha/state",
        "swarm/alpha/state/7/extra",
        "swarm/alpha/position/7",
        "swarm/beta/state/7",  # another fleet
        "herd/alpha/state/7",
        "swarm/alpha/alive/agent",
        "swarm/alpha/alive/ag*nt/7",
        "swarm/alpha/alive/agent/7/x",
        "",
        "/",
    ],
)
def test_keys_outside_the_scheme_parse_to_none(key: str) -> None:
    assert parse_key(key, fleet="alpha") is None


@pytest.mark.parametrize("name", ["", "a/b", "*", "**", "a b", "é", "a$"])
def test_fleet_names_are_validated(name: str) -> None:
    with pytest.raises(ValueError, match="fleet name"):
        validate_name(name)
    with pytest.raises(ValueError, match="fleet name"):
        state_key(name, 1)


@pytest.mark.parametrize("entity_id", [0, -1, MAX_ENTITY_ID + 1, True])
def test_builders_refuse_invalid_ids(entity_id: int) -> None:
    with pytest.raises(ValueError, match="entity id"):
        state_key("alpha", entity_id)


def test_presence_keys_need_alive_key() -> None:
    with pytest.raises(ValueError, match="alive_key"):
        data_key("alpha", Category.ALIVE, 1)
    with pytest.raises(ValueError, match="role name"):
        alive_key("alpha", "a/b", 1)
