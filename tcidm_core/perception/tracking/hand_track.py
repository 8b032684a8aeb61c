"""Wrist trajectory of a human hand from its image region (the 3D-tracking branch for hands).

The hand region is segmented by skin colour (HSV, largest component). At frame 0, features are
seeded inside the region near the palm (within `palm_radius_m` of the known frame-0 palm TCP),
lifted to 3D with the frame-0 metric depth, and tracked frame to frame with pyramidal
Lucas-Kanade and a forward-backward check. The rigid motion of the palm is a RANSAC PnP of the frame-0 3D points against those pixels (SQPNP, then LM refinement; curling
fingers are RANSAC outliers; implausible jumps are rejected and filled); the palm TCP follows:
``T_base_tcp[t] = T_base_camera @ M_t @ T_camera_base @ T_base_tcp[0]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import ToolNotVisibleError
from tcidm_core.geometry import rotation_angle_rad

SKIN_HSV_LO = (0, 40, 50)
SKIN_HSV_HI = (25, 200, 255)
LK: dict[str, Any] = {
    "winSize": (21, 21),
    "maxLevel": 4,
    "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
}


@dataclass(frozen=True)
class HandTrack:
    T_base_tcp: np.ndarray
    n_points: np.ndarray
    valid: np.ndarray


def skin_mask(rgb: np.ndarray) -> np.ndarray:
    """uint8 mask (255 = skin) of the largest skin-coloured component."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, SKIN_HSV_LO, SKIN_HSV_HI)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask)
    if n <= 1:
        return np.zeros_like(mask)
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return np.where(labels == best, 255, 0).astype(np.uint8)


def track_hand_region(
    frames: np.ndarray,
    depth0_m: np.ndarray,
    camera: PinholeCamera,
    T_base_tcp0: np.ndarray,
    palm_radius_m: float = 0.15,
    max_points: int = 300,
    max_step_m: float = 0.04,
    max_step_rad: float = 0.3,
    median_half_window: int = 3,
    max_depth_spread_m: float = 0.01,
) -> HandTrack:
    """(N, H, W, 3) RGB frames -> palm TCP poses (N, 4, 4) in the base frame."""
    n = len(frames)
    mask = skin_mask(frames[0])
    uv_c, _ = camera.project(T_base_tcp0[:3, 3][None])
    depth_c = camera.T_camera_base[:3, :3] @ T_base_tcp0[:3, 3] + camera.T_camera_base[:3, 3]
    r_px = palm_radius_m * camera.K[0, 0] / max(depth_c[2], 1e-6)
    near = np.zeros_like(mask)
    cv2.circle(near, tuple(int(v) for v in uv_c[0]), int(r_px), 255, -1)
    seed_mask = cv2.bitwise_and(cv2.erode(mask, np.ones((7, 7), np.uint8)), near)
    gray = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    pts = cv2.goodFeaturesToTrack(gray[0], max_points, 0.001, 2, mask=seed_mask)
    if pts is None or len(pts) < 8:
        raise ToolNotVisibleError(
            f"hand region: {0 if pts is None else len(pts)} features near the palm in frame 0; "
            "expected >= 8 (is the hand visible at its frame-0 pose?)"
        )
    uv0 = pts.reshape(-1, 2)
    z = depth0_m[np.clip(np.rint(uv0[:, 1]).astype(int), 0, depth0_m.shape[0] - 1),
                 np.clip(np.rint(uv0[:, 0]).astype(int), 0, depth0_m.shape[1] - 1)]  # fmt: skip
    # Drop seeds on depth edges: their frame-0 depth may belong to the background.
    kernel = np.ones((5, 5), np.uint8)
    spread = cv2.dilate(depth0_m, kernel) - cv2.erode(depth0_m, kernel)
    iy = np.clip(np.rint(uv0[:, 1]).astype(int), 0, depth0_m.shape[0] - 1)
    ix = np.clip(np.rint(uv0[:, 0]).astype(int), 0, depth0_m.shape[1] - 1)
    keep = (z > 0) & (spread[iy, ix] < max_depth_spread_m)
    uv0, anchors = uv0[keep], camera.backproject(uv0[keep], z[keep])
    K = camera.K
    T = np.tile(np.eye(4), (n, 1, 1))
    valid = np.ones(n, dtype=bool)
    counts = np.zeros(n, dtype=int)
    counts[0] = len(uv0)
    uv = uv0.astype(np.float32)
    alive = np.arange(len(uv0))
    for t in range(1, n):
        nxt, st, _ = cv2.calcOpticalFlowPyrLK(
            gray[t - 1], gray[t], uv.reshape(-1, 1, 2), None, **LK
        )
        back, st2, _ = cv2.calcOpticalFlowPyrLK(gray[t], gray[t - 1], nxt, None, **LK)
        fb = np.linalg.norm(back.reshape(-1, 2) - uv, axis=1)
        ok = (st.ravel() == 1) & (st2.ravel() == 1) & (fb < 1.0)
        # Points must stay on the hand: an object pushed in front of the palm steals tracks.
        px = np.rint(nxt.reshape(-1, 2)).astype(int)
        h, w = mask.shape
        inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
        mask_t = skin_mask(frames[t])
        ok &= inside
        ok[ok] = mask_t[px[ok, 1], px[ok, 0]] > 0
        uv, alive = nxt.reshape(-1, 2)[ok], alive[ok]
        counts[t] = len(alive)
        last = int(np.flatnonzero(valid[:t])[-1])
        if len(alive) < 6:
            T[t], valid[t] = T[last], False
            continue
        obj = anchors[alive].astype(np.float64)
        img = uv.astype(np.float64)
        found, rv, tv, inl = cv2.solvePnPRansac(
            obj, img, K, None, iterationsCount=200, reprojectionError=2.0, flags=cv2.SOLVEPNP_SQPNP
        )
        if not found or inl is None or len(inl) < 6:
            T[t], valid[t] = T[last], False
            continue
        rv, tv = cv2.solvePnPRefineLM(obj[inl[:, 0]], img[inl[:, 0]], K, None, rv, tv)
        M = np.eye(4)
        M[:3, :3] = cv2.Rodrigues(rv)[0]
        M[:3, 3] = tv.ravel()
        # A hand moves less than `max_step_m` / `max_step_rad` between frames: a larger jump is a
        # bad RANSAC draw; hold the last pose and fill the gap afterwards.
        dp = np.linalg.norm(M[:3, 3] - T[last, :3, 3])
        dr = rotation_angle_rad(M, T[last])
        if dp > max_step_m * (t - last) or dr > max_step_rad * (t - last):
            T[t], valid[t] = T[last], False
            continue
        T[t] = M
    good = np.flatnonzero(valid)
    for axis in range(3):  # fill rejected frames: positions interpolated between good ones
        T[:, axis, 3] = np.interp(np.arange(n), good, T[good, axis, 3])
    # A running median removes single-frame outliers and does not lag a monotonic motion.
    half = median_half_window
    padded = np.pad(T[:, :3, 3], ((half, half), (0, 0)), mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1, axis=0)
    T[:, :3, 3] = np.median(windows, axis=-1)
    T_base_tcp = camera.T_base_camera @ T @ camera.T_camera_base @ T_base_tcp0
    return HandTrack(T_base_tcp=T_base_tcp, n_points=counts, valid=valid)
