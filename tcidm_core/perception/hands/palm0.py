"""The frame-0 palm pose of a human hand from its landmark pixels, keypoints and the depth.

A human-hand video has no proprioception: the palm TCP at frame 0, which seeds the wrist track,
comes from the detector's 21 landmarks (pixels, and its 3D hand shape in the wrist frame) and
the bundle's frame-0 metric depth (`tcp0_from_landmarks`).

Frames: keypoints in the wrist frame (`hands/human.py`, m); poses in the base frame; the
camera is OpenCV optical.
"""

from __future__ import annotations

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import ToolNotVisibleError
from tcidm_core.hands import human
from tcidm_core.perception.solve.rigid import apply, kabsch

SURFACE_TO_JOINT_M = 0.008
"""Keypoints are joint centres; the depth map sees the skin in front of them (about half a finger)."""


PALM_IDS = np.array([0, 5, 9, 13, 17])
"""Landmarks fixed on the palm whatever the fingers do: the wrist and the four finger MCPs."""
PALM_AGREE_M = 0.015
"""A lifted MCP landmark farther than this from the palm fitted to the others is dropped (an
occluder or a depth edge in front of it)."""
PALM_HULL_IDS = np.array([0, 1, 5, 9, 13, 17])
"""Landmarks whose image hull is the palm (or the back of the hand): wrist, thumb CMC, MCPs."""
PNP_AGREE_M = 0.02
"""PnP's pose is kept when its palm landmarks lie within this of the lifted palm's."""

PNP_REFINE_IDS = np.arange(5, 21)
"""Landmarks PnP is refined on: the four fingers, MCP to tip (a detector's wrist and thumb-base
landmarks lie in the blend of palm and forearm and are its least sure)."""


def tcp0_from_landmarks(
    image_px: np.ndarray,
    keypoints_wrist_m: np.ndarray,
    depth0_m: np.ndarray,
    camera: PinholeCamera,
) -> np.ndarray:
    """Frame-0 palm TCP (4x4, base) from 21 landmark pixels, the same keypoints in the wrist
    frame (m), and the metric depth map: PnP of the 21 keypoints (`_tcp0_pnp`) where their 3D
    shape agrees with the depth, else the palm lifted from the depth (`_tcp0_lifted`).

    PnP trusts the keypoints' 3D shape; a detector's is least sure in depth (the fingers'
    flexion seen from behind), its pixels are not. MediaPipe on 8 development clips (640x480):
    PnP put the palm 16-81 mm / 23-60 deg off, its palm landmarks 27-106 mm (max) from the
    lifted palm's, and the lifted palm lay 6-10 mm / 3-10 deg off (mean 7.6 mm / 5.9 deg; 8.5
    deg without the palm's surface normal); with the true keypoints (1 px of noise) PnP was 1-5
    mm / 0-2 deg off, 7-12 mm from the lifted palm. So PnP is kept when its palm lies within
    `PNP_AGREE_M` of the lifted one."""
    kp = np.asarray(keypoints_wrist_m, dtype=np.float64).reshape(21, 3)
    px = np.asarray(image_px, dtype=np.float64).reshape(21, 2)
    lifted = _tcp0_lifted(px, kp, depth0_m, camera)
    try:
        pnp = _tcp0_pnp(px, kp, depth0_m, camera)
    except ToolNotVisibleError:
        if lifted is None:
            raise
        return lifted
    if lifted is None:
        return pnp
    T_tcp_wrist = np.linalg.inv(human.T_WRIST_TCP)
    palm = kp[PALM_IDS]
    gap = apply(pnp @ T_tcp_wrist, palm) - apply(lifted @ T_tcp_wrist, palm)
    return pnp if np.linalg.norm(gap, axis=1).max() <= PNP_AGREE_M else lifted


def _depth_at(px: np.ndarray, depth0_m: np.ndarray) -> np.ndarray:
    """(N,) the depth map (m, 0 = invalid) at the nearest pixels of `px` (N, 2), clipped to it."""
    ij = np.clip(np.rint(px).astype(int), 0, [depth0_m.shape[1] - 1, depth0_m.shape[0] - 1])
    return depth0_m[ij[:, 1], ij[:, 0]].astype(np.float64)


def _tcp0_lifted(
    px: np.ndarray, kp: np.ndarray, depth0_m: np.ndarray, camera: PinholeCamera
) -> np.ndarray | None:
    """Frame-0 palm TCP (4x4, base; None without the wrist and two MCPs on valid depth): the
    palm landmarks (`PALM_IDS`) lifted to 3D by their pixels' depth (plus `SURFACE_TO_JOINT_M`)
    and the rigid transform (Kabsch) of the same keypoints (wrist frame) onto them; the MCP
    farthest off is dropped while it is over `PALM_AGREE_M` off and two are left (the wrist
    stays: the MCPs alone lie nearly on a line). The palm's normal is then that of its whole
    surface in the depth (`_palm_normal`; five landmarks leave its roll about the fingers to a
    few millimetres of depth across the knuckles), turned about the fitted palm's centre."""
    z = _depth_at(px, depth0_m)
    palm = PALM_IDS[z[PALM_IDS] > 0]
    if palm.size < 3 or palm[0] != 0:
        return None
    X = camera.backproject(px[palm], z[palm] + SURFACE_TO_JOINT_M)  # camera frame
    while True:
        T_cam_wrist = kabsch(kp[palm], X)
        off = np.linalg.norm(apply(T_cam_wrist, kp[palm]) - X, axis=1)
        worst = 1 + int(np.argmax(off[1:]))
        if off[worst] <= PALM_AGREE_M or palm.size <= 3:
            break
        keep = np.arange(palm.size) != worst
        palm, X = palm[keep], X[keep]
    normal = _palm_normal(px, depth0_m, camera)
    if normal is not None:  # the palm's roll about the fingers from its whole surface
        R = T_cam_wrist[:3, :3]
        y = normal if normal @ R[:, 1] > 0 else -normal
        fingers = R[:, 2] - (R[:, 2] @ y) * y
        fingers /= np.linalg.norm(fingers)
        R_new = np.column_stack([np.cross(y, fingers), y, fingers])
        centre = kp[palm].mean(axis=0)  # the fitted palm stays where Kabsch put it
        T_cam_wrist[:3, 3] = apply(T_cam_wrist, centre[None])[0] - R_new @ centre
        T_cam_wrist[:3, :3] = R_new
    return camera.T_base_camera @ T_cam_wrist @ human.T_WRIST_TCP


def _palm_normal(px: np.ndarray, depth0_m: np.ndarray, camera: PinholeCamera) -> np.ndarray | None:
    """Unit normal (camera frame, either sign) of the plane fitted to the depth inside the palm
    landmarks' hull (`PALM_HULL_IDS`, eroded 3 px; points over 2.5 median residuals and 4 mm
    off dropped, 4 passes); None with fewer than 50 pixels of valid depth there."""
    hull = cv2.convexHull(np.round(px[PALM_HULL_IDS]).astype(np.int32))
    drawn = np.zeros(depth0_m.shape, np.uint8)
    cv2.fillConvexPoly(drawn, hull, 1)
    inside = cv2.erode(drawn, np.ones((7, 7), np.uint8)) > 0
    v, u = np.nonzero(inside & (depth0_m > 0))
    if u.size < 50:
        return None
    X = camera.backproject(np.column_stack([u, v]).astype(np.float64), depth0_m[v, u].astype(float))
    keep = np.ones(u.size, dtype=bool)
    for _ in range(4):
        centre = X[keep].mean(axis=0)
        normal = np.linalg.svd(X[keep] - centre)[2][2]
        off = np.abs((X - centre) @ normal)
        keep = off < max(0.004, 2.5 * float(np.median(off[keep])))
    return normal


def _tcp0_pnp(
    image_px: np.ndarray,
    keypoints_wrist_m: np.ndarray,
    depth0_m: np.ndarray,
    camera: PinholeCamera,
) -> np.ndarray:
    """Frame-0 palm TCP (4x4, base) by PnP of the 21 keypoints (wrist frame, m) against their
    pixels (SQPnP on all, then Levenberg-Marquardt on `PNP_REFINE_IDS`), its range corrected by
    the depth of the keypoints the depth map confirms (within 3 cm of the PnP solution, and of
    those the ones that see farthest: an occluded keypoint sees a finger in front of it), scaled
    along the wrist's viewing ray so that the projection is kept."""
    obj = np.ascontiguousarray(keypoints_wrist_m, dtype=np.float64).reshape(21, 1, 3)
    img = np.ascontiguousarray(image_px, dtype=np.float64).reshape(21, 1, 2)
    K = np.asarray(camera.K, dtype=np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_SQPNP)
    if ok:
        f = PNP_REFINE_IDS
        ok, rvec, tvec = cv2.solvePnP(
            np.ascontiguousarray(obj[f]), np.ascontiguousarray(img[f]), K, None, rvec, tvec,
            useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE,
        )  # fmt: skip
    if not ok:
        raise ToolNotVisibleError("frame 0: no hand pose fits the 21 landmarks (PnP failed)")
    T_cam_wrist = np.eye(4)
    T_cam_wrist[:3, :3] = cv2.Rodrigues(rvec)[0]
    T_cam_wrist[:3, 3] = tvec.ravel()
    z_pnp = (keypoints_wrist_m @ T_cam_wrist[:3, :3].T + T_cam_wrist[:3, 3])[:, 2]
    d = _depth_at(image_px, depth0_m)
    z, valid = d + SURFACE_TO_JOINT_M, d > 0
    if valid.sum() < 3:
        raise ToolNotVisibleError("frame 0: hand landmarks without valid depth")
    r = (z - z_pnp)[valid]
    r = r[np.abs(r) < 0.03]  # agrees with PnP within 3 cm
    # Occluded keypoints see a finger in front of them (r < 0): keep the farthest-seeing ones.
    shift = float(np.median(r[r >= r.max() - 0.01])) if r.size else 0.0
    T_cam_wrist[:3, 3] *= (T_cam_wrist[2, 3] + shift) / T_cam_wrist[2, 3]
    return camera.T_base_camera @ T_cam_wrist @ human.T_WRIST_TCP
