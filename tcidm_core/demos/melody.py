"""Melodies for the xylophone demo: a plain text file a user can edit, and onset scoring.

File format (one note per line, `#` starts a comment):

    tempo 120            # beats per minute (required, once, before the notes)
    lead_in 1.5          # seconds before beat 0 (optional, default 1.5)
    0.0   L  C5          # beat, hand (L or R), bar
    1.0   R  G5

Scoring follows RoboPianist's onset metrics: a detected onset matches an intended note of the
same bar within +-`window_s` (50 ms), each used at most once (greedy by time error); precision,
recall and F1 over the matches. A wrong-bar hit is a detection with no intended note of its bar
within +-`WRONG_BAR_WINDOW_S` (a bar that should not have sounded then, not merely a late onset).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.errors import ConfigError, MissingFileError

HANDS = {"L": "left_mallet", "R": "right_mallet"}
WINDOW_S = 0.05
WRONG_BAR_WINDOW_S = 0.25


@dataclass(frozen=True)
class Note:
    """An intended note: onset time (s, plan clock), bar name, the tool that plays it."""

    time_s: float
    note: str
    tool: str


@dataclass(frozen=True)
class Melody:
    tempo_bpm: float
    notes: tuple[Note, ...]
    source: str = ""

    @property
    def duration_s(self) -> float:
        return max(n.time_s for n in self.notes)


TEMPO_RANGE = (1.0, 600.0)
"""Beats per minute a melody file may ask for."""
LEAD_IN_MAX_S = 60.0
"""The longest lead-in (s) before beat 0."""


def parse_melody(text: str, source: str = "<melody>", valid_notes: Sequence[str] = ()) -> Melody:
    """Parse the text format above; errors name the line and what was expected.

    `tempo` and `lead_in` are given at most once, before the notes; beats are finite, >= 0 and
    in order (non-decreasing down the file: the two hands may strike together, one hand not
    twice at the same beat)."""
    tempo: float | None = None
    lead_in: float | None = None
    rows: list[tuple[float, str, str]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        where = f"{source}:{number}"
        if parts[0] in ("tempo", "lead_in"):
            key = parts[0]
            if len(parts) != 2:
                raise ConfigError(f"{where}: expected '{key} <number>', got {line!r}")
            if (tempo if key == "tempo" else lead_in) is not None:
                raise ConfigError(f"{where}: {key} given twice; expected it once")
            if rows:
                raise ConfigError(f"{where}: {key} after the notes; expected it before them")
            value = _number(parts[1], f"{where}: {key}")
            if key == "tempo":
                lo, hi = TEMPO_RANGE
                if not lo <= value <= hi:
                    raise ConfigError(
                        f"{where}: tempo {parts[1]!r}; expected beats per minute in "
                        f"[{lo:g}, {hi:g}]"
                    )
                tempo = value
            else:
                if not 0.0 <= value <= LEAD_IN_MAX_S:
                    raise ConfigError(
                        f"{where}: lead_in {parts[1]!r}; expected seconds in [0, {LEAD_IN_MAX_S:g}]"
                    )
                lead_in = value
            continue
        if len(parts) != 3:
            raise ConfigError(f"{where}: expected 'BEAT HAND NOTE' (e.g. '0.5 L C5'), got {line!r}")
        if tempo is None:
            raise ConfigError(f"{where}: the 'tempo <bpm>' line must come before the notes")
        beat = _number(parts[0], f"{where}: beat")
        if beat < 0:
            raise ConfigError(f"{where}: beat {parts[0]!r}; expected a beat >= 0")
        hand = parts[1].upper()
        if hand not in HANDS:
            raise ConfigError(f"{where}: hand {parts[1]!r}; valid: {sorted(HANDS)}")
        if valid_notes and parts[2] not in valid_notes:
            raise ConfigError(f"{where}: no bar {parts[2]!r}; bars: {list(valid_notes)}")
        if rows and beat < rows[-1][0]:
            raise ConfigError(
                f"{where}: beat {beat:g} comes before the previous note's beat "
                f"{rows[-1][0]:g}; notes must be in time order"
            )
        if any(b == beat and t == HANDS[hand] for b, t, _ in rows):
            raise ConfigError(
                f"{where}: hand {hand} strikes twice at beat {beat:g}; one mallet plays one note "
                "at a time"
            )
        rows.append((beat, HANDS[hand], parts[2]))
    if tempo is None or not rows:
        raise ConfigError(f"{source}: a melody needs a 'tempo <bpm>' line and at least one note")
    beat_s = 60.0 / tempo
    start = 1.5 if lead_in is None else lead_in
    notes = tuple(Note(start + beat * beat_s, note, tool) for beat, tool, note in rows)
    return Melody(tempo, notes, source)


def _number(text: str, what: str) -> float:
    """A finite decimal number, else a `ConfigError` naming `what`."""
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{what} must be a finite number, got {text!r}")
    return value


def load_melody(path: Path, valid_notes: Sequence[str] = ()) -> Melody:
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"melody file not found: {path}")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {exc.start}); expected a melody file"
        ) from None
    return parse_melody(text, str(path), valid_notes)


def score_onsets(
    intended: Sequence[Note], detected: Sequence[tuple[float, str]], window_s: float = WINDOW_S
) -> dict[str, Any]:
    """Onset precision / recall / F1 within +-`window_s`, median |onset error| (ms), wrong bars."""
    pairs = sorted(
        (abs(t - n.time_s), i, j)
        for i, n in enumerate(intended)
        for j, (t, bar) in enumerate(detected)
        if bar == n.note and abs(t - n.time_s) <= window_s
    )
    used_i: set[int] = set()
    used_j: set[int] = set()
    errors = []
    for err, i, j in pairs:
        if i in used_i or j in used_j:
            continue
        used_i.add(i)
        used_j.add(j)
        errors.append(err)
    tp = len(errors)
    precision = tp / len(detected) if detected else 0.0
    recall = tp / len(intended) if intended else 0.0
    f1 = 2 * precision * recall / (precision + recall) if tp else 0.0
    wrong = [
        (t, bar)
        for j, (t, bar) in enumerate(detected)
        if j not in used_j
        and not any(n.note == bar and abs(t - n.time_s) <= WRONG_BAR_WINDOW_S for n in intended)
    ]
    return {
        "intended": len(intended),
        "detected": len(detected),
        "matched": tp,
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "median_abs_onset_error_ms": float(np.median(errors) * 1e3) if errors else float("nan"),
        "wrong_bar_hits": len(wrong),
        "wrong_bars": [{"time_s": t, "note": b} for t, b in wrong],
    }
