"""Point tracks from a pretrained tracker backend (CoTracker3, SpatialTrackerV2), frame by frame.

The pipeline tracks online: at frame t it needs where the points of frame t-1 went. A backend
(`track(frames, queries_xy, query_frame)`, see `adapters/external.py`) is called on the sliding
window of the last `window` frames ending at t, with every point queried at frame t-1 of that
window, so the model sees some temporal context while the pipeline re-seeds freely. (SpatialTrackerV2
then estimates depth and camera itself: give it its `front_checkpoint`.)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tcidm_core.errors import ConfigError


class BackendPointTracks:
    """Online two-frame steps over a video (N, H, W, 3) uint8 with a sliding context window."""

    def __init__(self, backend: Any, name: str, frames_rgb: np.ndarray, window: int = 8) -> None:
        if not callable(getattr(backend, "track", None)):
            raise ConfigError(
                f"perception.tracker = {name!r}: the backend has no track(frames, queries_xy, "
                "query_frame) method"
            )
        if window < 2:
            raise ConfigError(f"[perception].tracker_window: {window}; expected >= 2 frames")
        self.backend = backend
        self.name = name
        self.frames = frames_rgb
        self.window = window

    def step(self, t: int, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (M, 2) of frame t-1 -> their pixels in frame t (M, 2) and a visibility flag."""
        if uv.shape[0] == 0 or t == 0:
            return uv.copy(), np.ones(uv.shape[0], dtype=bool)
        start = max(0, t - self.window + 1)
        clip = self.frames[start : t + 1]
        q = np.full(uv.shape[0], clip.shape[0] - 2)
        out = self.backend.track(clip, uv.astype(np.float32), query_frame=q)
        xy = np.asarray(out.xy_px, dtype=np.float64)
        if xy.shape != (clip.shape[0], uv.shape[0], 2):
            raise ConfigError(
                f"perception.tracker = {self.name!r}: tracks of shape {xy.shape}, expected "
                f"({clip.shape[0]}, {uv.shape[0]}, 2)"
            )
        ok = np.asarray(out.visible, dtype=bool)[-1] & np.all(np.isfinite(xy[-1]), axis=1)
        return xy[-1], ok
