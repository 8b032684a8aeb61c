"""Typed config tables: one frozen dataclass per TOML table, unknown keys refused.

A plugin declares the tables it owns (`EmbodimentEntry.tables`, e.g. `{"mount": FrankaMount}`)
and the core declares the shared ones; `parse_table` checks every key of a table against its
dataclass's fields and their types, so that a misspelt key or a wrong value fails at `create()`
with the key, the value and what is valid, before anything is built.

Field types understood: `bool`, `int`, `float` (an int is accepted), `str`, `Literal[...]`
(the options are listed in the error), and `tuple[float, ...]` (a TOML array of numbers; a
field's `metadata={"length": n}` fixes its length). `metadata={"min": a, "max": b}` bounds a
number, or each number of such an array (inclusive).
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, Literal, TypeVar, get_args, get_origin

from tcidm_core.errors import ConfigError
from tcidm_core.validate import finite_number

T = TypeVar("T")


def parse_table(cls: type[T], table: Any, where: str) -> T:
    """`cls(**table)` after checking each key and value; `where` names the table (`[mount]`)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table, got {table!r}")
    assert dataclasses.is_dataclass(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; valid keys: {sorted(fields)}")
    hints = typing.get_type_hints(cls)
    values = {
        key: _checked(hints[key], value, f"{where}.{key}", fields[key].metadata)
        for key, value in table.items()
    }
    return cls(**values)


def valid_keys(cls: type) -> list[str]:
    return sorted(f.name for f in dataclasses.fields(cls))


def _checked(kind: Any, value: Any, where: str, meta: typing.Mapping[str, Any]) -> Any:
    origin = get_origin(kind)
    if origin is Literal:
        options = list(get_args(kind))
        if value not in options:
            raise ConfigError(f"{where}: {value!r} is not valid; valid: {options}")
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if kind in (int, float):
        ok = isinstance(value, int) if kind is int else isinstance(value, int | float)
        if isinstance(value, bool) or not ok or not finite_number(value):
            raise ConfigError(f"{where}: expected {_number(kind, meta)}, got {value!r}")
        if not meta.get("min", -float("inf")) <= value <= meta.get("max", float("inf")):
            raise ConfigError(f"{where}: expected {_number(kind, meta)}, got {value!r}")
        return kind(value)
    if origin is tuple:
        n = meta.get("length")
        lo, hi = meta.get("min", -float("inf")), meta.get("max", float("inf"))
        numbers = isinstance(value, list) and all(finite_number(v) for v in value)
        if (
            not numbers
            or (n is not None and len(value) != n)
            or not all(lo <= v <= hi for v in value)
        ):
            size = f"{n} numbers" if n is not None else "numbers"
            bounds = _number(float, meta).removeprefix("a finite number")
            raise ConfigError(f"{where}: expected an array of {size}{bounds}, got {value!r}")
        return tuple(float(v) for v in value)
    raise TypeError(f"{where}: unsupported field type {kind!r} in a config schema")


def _number(kind: type, meta: typing.Mapping[str, Any]) -> str:
    name = "an integer" if kind is int else "a finite number"
    lo, hi = meta.get("min"), meta.get("max")
    if lo is not None and hi is not None:
        return f"{name} in [{lo}, {hi}]"
    if lo is not None:
        return f"{name} >= {lo}"
    return name
