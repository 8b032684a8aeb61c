"""Fusing the learned (image) and geometric (depth) aperture heads by what each one sees.

The two heads fail in complementary ways:
- The learned head reads the fingers in the image. Its levels are precise (about 1 mm), but an
  opening change moves the fingers in the image only by (change) x sin(angle between the closing
  axis, TCP +y, and the line of sight): seen edge-on, one finger behind the other or behind the
  held object, it is blind and holds a stale value. On transitions it can also lag by a few frames.
- The geometric head fits the articulated tool model to the depth of every frame. It sees the
  changes on time (depth resolves the component along the line of sight), but its levels are
  biased by several millimetres (held objects and depth smear pull the fingers' fit).

Fused aperture: a complementary filter (the low frequencies from the learned head, the changes
from the geometric one) where the closing axis is visible; where it is not, the geometric head
shifted by its level difference to the learned head at the last frames where both were steady and
the axis at least partly seen (`held_offset`: a held cube biases the geometric fit, and the offset
removes that bias, so a blind release crosses the mid-level on time). A smoothstep of the
visibility blends the two.

The geometric head's level errors are one-sided: what sits between the fingers (a held cube, an
occluder) pulls the fit closed, while a finger fitted wider than it is would cover background,
which the depth shows far behind. Over 30 held-out pick-and-place scenes (9,030 frames) it read
more than 0.05 above the truth on 1.6 % of frames and more than 0.05 below on 39 %, down to 1.0
below. So the fused aperture never falls below the geometric one by more than `OPEN_MARGIN`: the
learned head cannot read closed while depth shows the fingers open (a red cube filling the gap
between dark open fingers).
"""

from __future__ import annotations

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera

SIGMA_FRAMES = 3.0
"""Crossover of the complementary filter (Gaussian sigma, frames)."""
STEADY_TOL = 0.03
"""Largest deviation of a head from its own 3-frame smoothing for that frame to count as steady."""
OFFSET_FRAMES = 15
"""Trusted frames whose median level difference gives the held offset."""
OFFSET_CAP = 0.15
"""Largest held offset (normalised; 13 mm on the 2F-85). A held cube biases the geometric fit by
0.05-0.1; a larger difference is the fit collapsing (or the learned head misreading), and held
into a blind stretch it would open the gripper there (seed 1036: a release 53 frames early)."""
OPEN_MARGIN = 0.05
"""How far (normalised) the fused aperture may sit below the geometric head."""
BLIND_BELOW = 0.6
SEEN_ABOVE = 0.8
"""Closing-axis visibility below which the learned head is ignored, above which it is trusted."""
LEVEL_SEEN_ABOVE = 0.5
"""Closing-axis visibility above which a steady learned level counts for the held offset: a
partly seen opening gives the level of a hold; what it cannot give is a change on time, and
steady frames exclude changes."""


def closing_axis_visibility(camera: PinholeCamera, T_base_tcp: np.ndarray) -> np.ndarray:
    """(N,) sin of the angle between each TCP's +y (closing) axis and the camera ray through the
    TCP origin: 1 when the opening moves across the image, 0 when it moves along the ray."""
    T = np.asarray(T_base_tcp, dtype=np.float64)
    ray = T[:, :3, 3] - camera.T_base_camera[:3, 3]
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-9)
    return np.asarray(np.linalg.norm(np.cross(T[:, :3, 1], ray), axis=1))


def smooth(values: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Zero-phase Gaussian low-pass of a per-frame signal (N,), edges replicated."""
    x = np.asarray(values, dtype=np.float64).reshape(1, -1)
    radius = int(np.ceil(3.0 * sigma_frames))
    out = cv2.GaussianBlur(
        x, (2 * radius + 1, 1), sigmaX=sigma_frames, borderType=cv2.BORDER_REPLICATE
    )
    return np.asarray(out).ravel()


def fuse_apertures(
    learned: np.ndarray,
    geometric: np.ndarray,
    visibility: np.ndarray,
    sigma_frames: float = SIGMA_FRAMES,
) -> np.ndarray:
    """(N,) normalised aperture from the learned and geometric heads' (N,) normalised apertures
    and the closing-axis `visibility` (N,) of each frame."""
    learned = np.asarray(learned, dtype=np.float64)
    geometric = np.asarray(geometric, dtype=np.float64)
    if not learned.shape == geometric.shape == np.shape(visibility):
        raise ValueError(
            f"fuse_apertures: shapes differ: learned {learned.shape}, geometric "
            f"{geometric.shape}, visibility {np.shape(visibility)}"
        )
    complementary = smooth(learned, sigma_frames) + geometric - smooth(geometric, sigma_frames)
    blind = geometric + held_offset(learned, geometric, visibility)
    x = np.clip((np.asarray(visibility) - BLIND_BELOW) / (SEEN_ABOVE - BLIND_BELOW), 0.0, 1.0)
    w = x * x * (3.0 - 2.0 * x)
    fused = np.maximum(w * complementary + (1.0 - w) * blind, geometric - OPEN_MARGIN)
    return np.clip(fused, 0.0, 1.0)


def held_offset(learned: np.ndarray, geometric: np.ndarray, visibility: np.ndarray) -> np.ndarray:
    """(N,) learned minus geometric aperture: the median over the last `OFFSET_FRAMES` trusted
    frames up to each frame (trusted: both heads steady, and the closing axis at least partly
    seen, visibility >= `LEVEL_SEEN_ABOVE`), held through the untrusted frames after them;
    before the first trusted frames, theirs; zero without any; within +-`OFFSET_CAP`."""
    learned = np.asarray(learned, dtype=np.float64)
    geometric = np.asarray(geometric, dtype=np.float64)
    steady = (np.abs(learned - smooth(learned, 3.0)) < STEADY_TOL) & (
        np.abs(geometric - smooth(geometric, 3.0)) < STEADY_TOL
    )
    trusted = np.flatnonzero(steady & (np.asarray(visibility) >= LEVEL_SEEN_ABOVE))
    if trusted.size == 0:
        return np.zeros_like(learned)
    diff = (learned - geometric)[trusted]
    last = np.searchsorted(trusted, np.arange(learned.size), side="right")  # trusted frames <= t
    end = np.maximum(last, min(OFFSET_FRAMES, trusted.size))
    offset = np.array([np.median(diff[max(0, e - OFFSET_FRAMES) : e]) for e in end])
    return np.clip(offset, -OFFSET_CAP, OFFSET_CAP)
