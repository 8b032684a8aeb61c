"""Aperture accuracy: MAE (m) and open/close event timing (frames) against the ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EVENT_WINDOW = 2
"""Frames either side of a true event within which a predicted one is on time."""
MIN_HOLD = 3
"""Frames a crossing must hold to be an event."""


@dataclass(frozen=True)
class Event:
    frame: int
    kind: str  # "close" (open -> closed) or "open"


def events(aperture: np.ndarray, threshold: float, min_hold: int = MIN_HOLD) -> list[Event]:
    """Crossings of `threshold` (normalised aperture) that then hold for `min_hold` frames (a
    crossing in the last `min_hold - 1` frames is not seen to hold, and is not one)."""
    closed = np.asarray(aperture) < threshold
    out: list[Event] = []
    state = bool(closed[0])
    for i in range(1, closed.shape[0] - min_hold + 1):
        if closed[i] != state and np.all(closed[i : i + min_hold] == closed[i]):
            state = bool(closed[i])
            out.append(Event(i, "close" if state else "open"))
    return out


@dataclass(frozen=True)
class ApertureScore:
    mae_m: float
    event_errors: tuple[float, ...]
    """Per ground-truth event: |frame error| to the nearest predicted event of its kind (inf: missed)."""
    spurious_events: int

    @property
    def max_event_error(self) -> float:
        return max(self.event_errors, default=0.0)


MIN_EVENT_RANGE = 0.1
"""Smallest range of a true aperture (normalised) whose mid-level makes events: a clip that holds
one level (a carried cube: 0.589-0.591) has no events, only simulation noise about that level."""


def score_aperture(
    predicted: np.ndarray, truth: np.ndarray, stroke_m: float, threshold: float | None = None
) -> ApertureScore:
    """Normalised apertures (N,) -> score. Events cross `threshold` (default: mid-way between the
    truth's open and closed levels; a truth that spans less than `MIN_EVENT_RANGE` then has no
    events, true or predicted: pass the level the robot acts on to count spurious crossings).
    A true event in the clip's last `EVENT_WINDOW + MIN_HOLD - 1` frames is not scored: a
    prediction inside its window could not be seen to hold there."""
    predicted, truth = np.asarray(predicted, float), np.asarray(truth, float)
    flat = threshold is None and float(truth.max() - truth.min()) < MIN_EVENT_RANGE
    if threshold is None:
        threshold = 0.5 * (truth.max() + truth.min())
    last = truth.size - EVENT_WINDOW - MIN_HOLD  # the last frame whose window fits the clip
    true_events = [] if flat else [e for e in events(truth, threshold) if e.frame <= last]
    pred_events = [] if flat else events(predicted, threshold)
    errors = []
    used: set[int] = set()
    for ev in true_events:
        cands = [
            (abs(p.frame - ev.frame), k) for k, p in enumerate(pred_events) if p.kind == ev.kind
        ]
        if not cands:
            errors.append(float("inf"))
            continue
        err, k = min(cands)
        used.add(k)
        errors.append(float(err))
    return ApertureScore(
        mae_m=float(np.mean(np.abs(predicted - truth)) * stroke_m),
        event_errors=tuple(errors),
        spurious_events=len(pred_events) - len(used),
    )
