"""Tool-region crops aligned with the gripper: the image of the TCP's y-z plane, scale-normalised.

The crop is centred on the fingers (`centre_z` along the TCP z axis, towards the wrist) and
covers `2 * half_extent` metres of the TCP y-z plane at any camera distance. Its in-plane
rotation is the rotation nearest (polar decomposition) to the projection of that plane, so the
closing axis (+y) runs left-right and the approach axis (+z) top-down whenever the view allows.
All lengths are multiples of the gripper stroke, so one crop geometry fits any parallel gripper.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import ShapeError


@dataclass(frozen=True)
class CropGeometry:
    """Crop side (px) and extents as fractions of the stroke (m / m)."""

    size_px: int = 64
    half_extent: float = 1.0
    centre_z: float = -0.35

    def metres(self, stroke_m: float) -> tuple[float, float]:
        """(half extent, centre offset along TCP z) in metres."""
        return self.half_extent * stroke_m, self.centre_z * stroke_m


def crop_affine(
    camera: PinholeCamera, T_base_tcp: np.ndarray, stroke_m: float, geometry: CropGeometry
) -> np.ndarray:
    """2x3 map from crop pixels to image pixels (for `cv2.WARP_INVERSE_MAP`)."""
    half_m, centre_m = geometry.metres(stroke_m)
    R, p = T_base_tcp[:3, :3], T_base_tcp[:3, 3]
    centre = p + centre_m * R[:, 2]
    d = 0.25 * stroke_m
    pts = np.stack([centre, centre + d * R[:, 1], centre + d * R[:, 2]])
    uv, z = camera.project(pts)
    if z[0] <= 1e-3:
        return np.zeros((2, 3))
    A = np.column_stack([uv[1] - uv[0], uv[2] - uv[0]]) / d  # px per metre along TCP y, z
    U, _, Vt = np.linalg.svd(A)
    rot = U @ Vt
    px_per_m = camera.K[0, 0] / z[0]
    m_per_px = 2.0 * half_m / geometry.size_px
    L = rot * (px_per_m * m_per_px)
    c = (geometry.size_px - 1) / 2.0
    return np.column_stack([L, uv[0] - L @ np.array([c, c])])


def tool_crops(
    frames_rgb: np.ndarray,
    camera: PinholeCamera,
    T_base_tcp: np.ndarray,
    stroke_m: float,
    geometry: CropGeometry | None = None,
) -> np.ndarray:
    """(N, H, W, 3) uint8 frames + (N, 4, 4) TCP poses (base frame) -> (N, S, S, 3) uint8 crops."""
    geometry = geometry or CropGeometry()
    frames = np.asarray(frames_rgb)
    poses = np.asarray(T_base_tcp, dtype=np.float64)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ShapeError(
            f"frames: expected (N, H, W, 3) uint8 RGB, got {frames.shape} {frames.dtype}"
        )
    if poses.shape != (frames.shape[0], 4, 4):
        raise ShapeError(f"T_base_tcp: expected ({frames.shape[0]}, 4, 4), got {poses.shape}")
    s = geometry.size_px
    out = np.zeros((frames.shape[0], s, s, 3), dtype=np.uint8)
    h, w = frames.shape[1:3]
    corners = np.array([[0, 0, 1], [s - 1, 0, 1], [0, s - 1, 1], [s - 1, s - 1, 1]], float).T
    for i in range(frames.shape[0]):
        M = crop_affine(camera, poses[i], stroke_m, geometry)
        if not M.any():
            continue
        # Work on the source region only; anti-alias it before shrinking (sigma ~ half the
        # source pixels per crop pixel).
        quad = M @ corners
        x0, y0 = np.maximum(np.floor(quad.min(axis=1)) - 4, 0).astype(int)
        x1, y1 = np.minimum(np.ceil(quad.max(axis=1)) + 5, [w, h]).astype(int)
        if x1 <= x0 or y1 <= y0:
            continue
        roi = frames[i, y0:y1, x0:x1]
        shrink = float(np.sqrt(abs(np.linalg.det(M[:, :2]))))
        if shrink > 1.5:
            roi = cv2.GaussianBlur(roi, (0, 0), 0.5 * shrink)
        M_roi = M - np.array([[0, 0, x0], [0, 0, y0]], float)
        out[i] = cv2.warpAffine(
            roi, M_roi, (s, s), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderValue=(0, 0, 0)
        )
    return out
