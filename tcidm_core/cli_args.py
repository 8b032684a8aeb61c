"""Argument values shared by the CLI's commands (kept out of `cli` so commands need not import it)."""

from __future__ import annotations

from tcidm_core.errors import TcidmError


def parse_size(text: str) -> tuple[int, int]:
    """`"640x480"` -> (640, 480), width and height in pixels; a one-line error otherwise."""
    w, sep, h = str(text).lower().partition("x")
    if not sep or not w.strip().isdigit() or not h.strip().isdigit() or int(w) < 1 or int(h) < 1:
        raise TcidmError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 640x480")
    return int(w), int(h)
