"""Per-frame hand keypoints over time: gaps between detections bridged, then a One-Euro filter.

A detector reads every frame on its own: its keypoints jitter from frame to frame, and frames
where it finds no hand have none. Gaps are bridged by interpolating between the detections
either side (held before the first and after the last); the One-Euro filter (Casiez, Roussel &
Vogel, CHI 2012) then smooths each keypoint with a low-pass whose cutoff rises with the
keypoint's speed, so that a still hand is steady and a closing one does not lag.

Frames: keypoints (N, 21, 3) in the wrist frame (m); times in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcidm_core.errors import ShapeError


@dataclass(frozen=True)
class OneEuro:
    """One-Euro filter settings: the low-pass cutoff at rest (`min_cutoff_hz`), its rise with
    a keypoint's filtered speed (`beta_s_per_m`: Hz per m/s) and the cutoff of that speed's
    own low-pass (`d_cutoff_hz`)."""

    min_cutoff_hz: float = 1.0
    beta_s_per_m: float = 5.0
    d_cutoff_hz: float = 1.0


def _alpha(cutoff_hz: np.ndarray | float, dt_s: float) -> np.ndarray:
    """Smoothing factor of a first-order low-pass at `cutoff_hz` sampled every `dt_s`."""
    tau = 1.0 / (2.0 * np.pi * np.asarray(cutoff_hz, dtype=np.float64))
    return 1.0 / (1.0 + tau / dt_s)


def one_euro(points: np.ndarray, dt_s: float, settings: OneEuro | None = None) -> np.ndarray:
    """Filter (N, K, 3) points sampled every `dt_s` seconds; each point has its own cutoff."""
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 3:
        raise ShapeError(f"keypoints to filter: expected (N, K, 3), got {x.shape}")
    if not dt_s > 0:
        raise ShapeError(f"keypoint filter: frame interval {dt_s!r} s; expected > 0")
    s = settings or OneEuro()
    out = np.empty_like(x)
    if x.shape[0] == 0:
        return out
    out[0] = x[0]
    speed = np.zeros(x.shape[1:])
    a_d = _alpha(s.d_cutoff_hz, dt_s)
    for i in range(1, x.shape[0]):
        speed = a_d * (x[i] - out[i - 1]) / dt_s + (1.0 - a_d) * speed
        cutoff = s.min_cutoff_hz + s.beta_s_per_m * np.linalg.norm(speed, axis=1, keepdims=True)
        a = _alpha(cutoff, dt_s)
        out[i] = a * x[i] + (1.0 - a) * out[i - 1]
    return out


def bridge_gaps(points: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """(N, K, 3) points where only frames `seen` (N,) hold detections: the others interpolated
    between the nearest detections either side, held before the first and after the last."""
    x = np.asarray(points, dtype=np.float64)
    seen = np.asarray(seen, dtype=bool)
    if seen.shape != x.shape[:1]:
        raise ShapeError(f"detected frames: expected ({x.shape[0]},), got {seen.shape}")
    if not seen.any():
        raise ShapeError("keypoints to bridge: no frame has a detection")
    frames = np.arange(x.shape[0])
    known = np.flatnonzero(seen)
    flat = x[known].reshape(known.size, -1)
    out = np.column_stack([np.interp(frames, known, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape(x.shape)
