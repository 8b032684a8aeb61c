"""MuJoCo's exceptions as one-line tcidm errors (docs/design.md §7).

MuJoCo reports a bad MJCF, a spec it cannot compile or a name used twice as a `ValueError` with a
message over several lines (`XML Error: ...` / `Element 'geom', line 3`), and an engine error as
`mujoco.FatalError`. Code that loads, composes or compiles a model runs inside
`mujoco_errors(what)`: either becomes a `ModelError` that says what was being built, on one line,
which the CLI prints with exit code 2. Every plugin's `robot_spec` and `ik_spec` are wrapped so
(`Embodiment.__init_subclass__`), and so are the core's scene compiles.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import wraps
from typing import Any, TypeVar

import mujoco

from tcidm_core.errors import ModelError

F = TypeVar("F", bound=Callable[..., Any])


def one_line(exc: BaseException) -> str:
    """The exception's message on one line: its lines joined with '; '."""
    lines = [" ".join(line.split()) for line in str(exc).splitlines()]
    return "; ".join(line for line in lines if line) or type(exc).__name__


@contextmanager
def mujoco_errors(what: str) -> Iterator[None]:
    """Turn a `ValueError` or `mujoco.FatalError` raised inside into `ModelError("what: ...")`."""
    try:
        yield
    except (ValueError, mujoco.FatalError) as exc:
        raise ModelError(f"{what}: MuJoCo: {one_line(exc)}") from exc


def compile_spec(spec: mujoco.MjSpec, what: str) -> mujoco.MjModel:
    """`spec.compile()`, MuJoCo's errors as a one-line `ModelError` about `what`."""
    with mujoco_errors(what):
        return spec.compile()


def model_builder(method: F, label: str) -> F:
    """`method(self, ...)` of an embodiment with MuJoCo's errors named after the embodiment."""
    if getattr(method, "__tcidm_mujoco_errors__", False):
        return method

    @wraps(method)
    def wrapped(self: Any, *args: Any, **kwargs: Any) -> Any:
        with mujoco_errors(f"{self.name}: {label}"):
            return method(self, *args, **kwargs)

    wrapped.__tcidm_mujoco_errors__ = True  # type: ignore[attr-defined]
    return wrapped  # type: ignore[return-value]
