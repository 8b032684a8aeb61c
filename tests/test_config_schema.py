"""One config schema: every table of every embodiment refuses a misspelt key and a wrong value."""

from __future__ import annotations

import re
import tomllib
from typing import Any

import pytest

from tcidm_core.errors import ConfigError
from tcidm_core.registry import load_registry

REGISTRY = load_registry()


def _first_keys(name: str, table: str, values: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(embodiment, table, its first key); a table of tables (`[limits.arm]`) is walked inside."""
    key = next(iter(values))
    if isinstance(values[key], dict):
        return _first_keys(name, f"{table}.{key}", values[key])
    return [(name, table, key)]


CASES = [
    case
    for name, entry in sorted(REGISTRY.embodiments.items())
    for table, values in tomllib.loads(entry.config_path.read_text()).items()
    for case in _first_keys(name, table, values)
]


# `[tools]` keys are the plan's tool names, whatever the user calls them: only their values
# (arm names) are checked.


def test_every_built_in_table_is_walked() -> None:
    walked = {(name, table) for name, table, _ in CASES}
    assert ("franka_2f85", "mount") in walked and ("ur5_dual_mallets", "model") in walked
    assert len({name for name, _, _ in CASES}) >= 6


@pytest.mark.parametrize(("name", "table", "key"), [c for c in CASES if c[1] != "tools"])
def test_a_misspelt_key_names_itself_and_the_valid_keys(name: str, table: str, key: str) -> None:
    typo = f"{key}x"
    with pytest.raises(ConfigError, match=rf"\[{re.escape(table)}\].*{typo}.*valid"):
        REGISTRY.create(name, overrides=[f"{table}.{typo}=1"])


@pytest.mark.parametrize(("name", "table", "key"), CASES)
def test_a_wrong_value_names_the_key_and_the_value(name: str, table: str, key: str) -> None:
    with pytest.raises(ConfigError, match=rf"\[{re.escape(table)}\]\.{key}.*\{{'bad'"):
        REGISTRY.create(name, overrides=[f"{table}.{key}={{bad = 1}}"])


def test_a_table_the_plugin_does_not_declare_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"\[model\]: franka_2f85 takes no \[model\] table"):
        REGISTRY.create("franka_2f85", overrides=["model.collision_avoidance=true"])
