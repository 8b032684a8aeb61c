"""Hypothesis strategies and loader drivers for the input fuzz suite (tests/test_fuzz_inputs.py).

Each loader is driven with inputs made from a valid one by random mutations (a key deleted, a
value replaced by another type, NaN, inf, a huge or negative number, a shape changed, the
file's bytes truncated or garbled) or made from nothing (random JSON, TOML, bytes). A driver
returns the outcome's name: "ok" when the input loaded, else the `TcidmError` subclass raised;
any other exception propagates and fails the test.
"""

from __future__ import annotations

import io
import json
import math
import shutil
import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from tcidm_core.errors import TcidmError

# ------------------------------------------------------------------------------ values
WEIRD_NUMBERS = [
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    10**400,
    -(10**30),
    0,
    -1,
    -0.5,
    1e-300,
    5e-324,
    True,
    False,
]
json_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=12,
)
weird = st.one_of(st.sampled_from(WEIRD_NUMBERS), json_values)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path (keys and indices) into a JSON-like tree, the root excluded."""
    out: list[tuple[Any, ...]] = []
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else []
    )
    for key, child in items:
        out.append((*prefix, key))
        out.extend(_paths(child, (*prefix, key)))
    return out


def _get(node: Any, path: tuple[Any, ...]) -> Any:
    for key in path:
        node = node[key]
    return node


@st.composite
def mutated_tree(
    draw: st.DrawFn, base: Any, max_mutations: int = 3, numbers_only: bool = False
) -> Any:
    """`base` (a JSON-like tree) after 1..`max_mutations` random edits at random paths."""
    tree = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, max_mutations))):
        paths = _paths(tree)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _get(tree, path[:-1]), path[-1]
        value = parent[key]
        op = draw(
            st.sampled_from(
                ["delete", "replace", "nudge", "nudge", "wrap", "drop_item", "add_item", "add_key"]
            )
        )
        if numbers_only and op in ("delete", "add_key"):
            op = "nudge"
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(weird)
        elif op == "nudge":  # a small change of a number: rotations, FK, times, ranges
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                scale = draw(st.sampled_from([1e-6, 1e-3, 0.01, 0.1, 1.0, 10.0]))
                try:
                    parent[key] = value + draw(st.floats(-1, 1)) * scale
                except OverflowError:  # an int beyond the float range
                    parent[key] = -value
            else:
                parent[key] = draw(weird)
        elif op == "wrap":
            parent[key] = [value]
        elif op == "drop_item" and isinstance(value, list) and value:
            del value[draw(st.integers(0, len(value) - 1))]
        elif op == "add_item" and isinstance(value, list):
            value.insert(draw(st.integers(0, len(value))), draw(weird) if not value else value[0])
        elif isinstance(value, dict):
            value[draw(st.text(max_size=8))] = draw(weird)
        else:
            parent[key] = draw(weird)
    return tree


@st.composite
def mutated_bytes(draw: st.DrawFn, data: bytes) -> bytes:
    """`data` truncated, with bytes flipped, garbage inserted, or replaced by random bytes."""
    op = draw(st.sampled_from(["truncate", "flip", "insert", "random", "empty", "latin1"]))
    if op == "truncate":
        return data[: draw(st.integers(0, max(len(data) - 1, 0)))]
    if op == "flip":
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(out) - 1))
            out[i] = draw(st.integers(0, 255))
        return bytes(out)
    if op == "insert":
        i = draw(st.integers(0, len(data)))
        return data[:i] + draw(st.binary(min_size=1, max_size=32)) + data[i:]
    if op == "random":
        return draw(st.binary(max_size=256))
    if op == "latin1":
        return data + b"\xff\xfe\xe9"
    return b""


def dumps(obj: Any) -> str:
    """JSON with NaN and Infinity tokens, as a careless writer (or Python's json) produces."""
    return json.dumps(obj, allow_nan=True)


# ------------------------------------------------------------------------------ running
def run_fuzz(
    driver: Callable[[Any], str], strategy: st.SearchStrategy[Any], examples: int
) -> Counter[str]:
    """Run `driver` on `examples` inputs drawn from `strategy` (derandomized: the same inputs
    every run); the outcome counts. A driver raising anything but a `TcidmError` fails the test
    (Hypothesis shrinks the input first)."""
    counts: Counter[str] = Counter()

    @settings(
        max_examples=examples,
        deadline=None,
        database=None,
        phases=[Phase.generate, Phase.shrink],
        suppress_health_check=list(HealthCheck),
        derandomize=True,
    )
    @given(strategy)
    def prop(value: Any) -> None:
        counts[driver(value)] += 1

    prop()
    return counts


def outcome(load: Callable[[], object]) -> str:
    """ "ok" when `load()` returns, else the name of the `TcidmError` it raised (one line)."""
    try:
        load()
    except TcidmError as exc:
        message = str(exc)
        assert message and "\n" not in message, f"{type(exc).__name__}: {message!r}"
        return type(exc).__name__
    return "ok"


# ------------------------------------------------------------------------------ TOML
def toml_dumps(raw: dict[str, Any]) -> str:
    """A TOML document of `raw` (tables of tables become [a.b]; NaN and inf as TOML's)."""
    lines: list[str] = []

    def table(node: dict[str, Any], name: str) -> None:
        scalars = {k: v for k, v in node.items() if not isinstance(v, dict)}
        subtables = {k: v for k, v in node.items() if isinstance(v, dict)}
        if name:
            lines.append(f"[{name}]")
        for k, v in scalars.items():
            lines.append(f"{_toml_key(k)} = {toml_value(v)}")
        for k, v in subtables.items():
            table(v, f"{name}.{_toml_key(k)}" if name else _toml_key(k))

    table(raw, "")
    return "\n".join(lines) + "\n"


def _toml_key(key: str) -> str:
    return (
        key
        if key and all(c.isalnum() or c in "_-" for c in key) and key.isascii()
        else json.dumps(key)
    )


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    return '""'  # None has no TOML form: an empty string stands in


toml_scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)
toml_values = st.recursive(
    toml_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=10,
)
set_literals = st.one_of(
    toml_values.map(toml_value),
    st.text(max_size=20),
    st.sampled_from(["nan", "inf", "-inf", "1e400", "[1, 2", "{a = 1}", "true", '"x"', "", "=="]),
)


# ------------------------------------------------------------------------------ files
def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


class Scratch:
    """A folder that a driver fills afresh for every example (copied from a template)."""

    def __init__(self, template: Path | None = None) -> None:
        self.root = Path(tempfile.mkdtemp(prefix="tcidm-fuzz-"))
        self.template = template

    def fresh(self) -> Path:
        folder = self.root / "case"
        if folder.exists():
            shutil.rmtree(folder)
        if self.template is not None:
            shutil.copytree(self.template, folder)
        else:
            folder.mkdir()
        return folder

    def close(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)
