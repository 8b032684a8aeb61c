"""Argument values shared by the CLI's commands (kept out of `cli` so commands need not import it)."""

from __future__ import annotations

import json

import numpy as np

from tcidm_core.errors import JointMismatchError, PlanValidationError, TcidmError
from tcidm_core.validate import as_array


def parse_size(text: str) -> tuple[int, int]:
    """`"640x480"` -> (640, 480), width and height in pixels; a one-line error otherwise."""
    w, sep, h = str(text).lower().partition("x")
    if not sep or not w.strip().isdigit() or not h.strip().isdigit() or int(w) < 1 or int(h) < 1:
        raise TcidmError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 640x480")
    return int(w), int(h)


def parse_q0(text: str) -> np.ndarray:
    """`--q0 '[0, -0.78, ...]'` -> joint values (rad); a one-line error for anything else (the
    joint count and ranges are the embodiment's check, `Embodiment.check_q`)."""
    try:
        value = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise JointMismatchError(
            f"--q0 {text[:60]!r}: not JSON; expected a JSON list of joint values (rad), e.g. "
            "[0, -0.785, 0, -2.356, 0, 1.571, 0.785]"
        ) from None
    try:
        return as_array(value, (None,), "--q0")
    except PlanValidationError as exc:
        raise JointMismatchError(f"{exc} (a JSON list of joint values, rad)") from None
