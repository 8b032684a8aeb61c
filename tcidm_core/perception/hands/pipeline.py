"""Human-hand plan bundle -> `ToolPlan` with one tool `hand` (palm TCP + `HandState`).

The wrist trajectory comes from the hand-region tracker (`hand_track`); the 21 keypoints per
frame from MediaPipe (the optional `hand` extra) or, for rendered bundles, from their
`ground_truth.npz` (reported as such). The frame-0 palm pose is `meta.json`'s `T_base_tcp0.hand`
when given, else the frame-0 landmark pixels (MediaPipe's, or the ground truth's projection)
lifted with the metric depth (docs/design.md §2: a human-hand video has no proprioception, and
the rendered bundles carry none).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.effector import HandState
from tcidm_core.errors import BundleError, ConfigError, MissingDependencyError, ToolNotVisibleError
from tcidm_core.hands import human
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.hands.filtering import OneEuro, bridge_gaps, one_euro
from tcidm_core.perception.solve.rigid import apply, kabsch
from tcidm_core.perception.tracking.hand_track import track_hand_region
from tcidm_core.tool_plan import ToolPlan

KEYPOINT_SOURCES = ("mediapipe", "oracle")
"""Where hand keypoints come from: perceived by MediaPipe (the default), or `oracle`, the
bundle's ground truth (rendered bundles only), which every output labels as such."""
ORACLE_WARNING = "ORACLE hand keypoints: the bundle's ground truth, not perceived"
KEYPOINT_FILTER = OneEuro(min_cutoff_hz=1.0, beta_s_per_m=5.0)
"""The detector's keypoints through time (`filtering.py`). On MediaPipe's keypoints of 8
development clips (seeds 0-3, ball and cloth, 640x480) the keypoint error in the wrist frame
fell from 36.0 to 34.6 mm and the mean |second difference| from 17.4 to 3.2 mm / frame^2;
lower cutoffs smooth more and lag a closing hand."""


def mediapipe_available() -> bool:
    try:
        import mediapipe  # noqa: F401
    except ImportError:
        return False
    from tcidm_core.perception.hands.landmarker import default_task_path

    return default_task_path().is_file()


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
    T_wrist_tcp = human.T_WRIST_TCP
    palm = kp[PALM_IDS]
    gap = apply(pnp @ np.linalg.inv(T_wrist_tcp), palm) - apply(
        lifted @ np.linalg.inv(T_wrist_tcp), palm
    )
    return pnp if np.linalg.norm(gap, axis=1).max() <= PNP_AGREE_M else lifted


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
    ij = np.clip(np.rint(px).astype(int), 0, [depth0_m.shape[1] - 1, depth0_m.shape[0] - 1])
    z = depth0_m[ij[:, 1], ij[:, 0]].astype(np.float64)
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
    pixels (SQPnP on all, then Levenberg-Marquardt on `PNP_REFINE_IDS`), its range corrected by the depth of the
    keypoints the depth map confirms (within 3 cm of the PnP solution, and of those the ones that
    see farthest: an occluded keypoint sees a finger in front of it), scaled along the wrist's
    viewing ray so that the projection is kept."""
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
    ij = np.clip(np.rint(image_px).astype(int), 0, [depth0_m.shape[1] - 1, depth0_m.shape[0] - 1])
    z = depth0_m[ij[:, 1], ij[:, 0]] + SURFACE_TO_JOINT_M
    valid = depth0_m[ij[:, 1], ij[:, 0]] > 0
    if valid.sum() < 3:
        raise ToolNotVisibleError("frame 0: hand landmarks without valid depth")
    r = (z - z_pnp)[valid]
    r = r[np.abs(r) < 0.03]  # agrees with PnP within 3 cm
    # Occluded keypoints see a finger in front of them (r < 0): keep the farthest-seeing ones.
    shift = float(np.median(r[r >= r.max() - 0.01])) if r.size else 0.0
    T_cam_wrist[:3, 3] *= (T_cam_wrist[2, 3] + shift) / T_cam_wrist[2, 3]
    return camera.T_base_camera @ T_cam_wrist @ human.T_WRIST_TCP


def perceive_hand(bundle: Path, keypoints: str = "mediapipe") -> tuple[ToolPlan, dict[str, Any]]:
    """Bundle -> ToolPlan with one tool `hand`; `keypoints` in `KEYPOINT_SOURCES`: perceived by
    MediaPipe (its `.task` file built by `./run`), or `oracle` (the bundle's ground truth)."""
    plan, report, _ = perceive_hand_frames(bundle, keypoints)
    return plan, report


def perceive_hand_frames(
    bundle: Path, keypoints: str = "mediapipe"
) -> tuple[ToolPlan, dict[str, Any], np.ndarray]:
    """`perceive_hand`, and which frames (N,) had keypoints of their own (MediaPipe found the
    hand; the others are bridged between detections); all of them for the oracle."""
    if keypoints not in KEYPOINT_SOURCES:
        raise ConfigError(f"keypoints: {keypoints!r}; valid: {list(KEYPOINT_SOURCES)}")
    if keypoints == "mediapipe" and not mediapipe_available():
        raise MissingDependencyError(
            "hand keypoints: the MediaPipe hand landmarker is not installed (./run installs it; "
            "by hand: ./run setup-hand); --keypoints oracle reads a rendered bundle's ground truth"
        )
    bundle = Path(bundle)
    loaded = load_bundle(bundle)  # every meta.json field, the video and depth0 checked
    frames = loaded.frames
    depth0 = loaded.depth0_m
    camera = loaded.camera
    meta = loaded.meta
    handedness = meta.get("handedness", "right")
    gt_path = bundle / "ground_truth.npz"
    source = keypoints
    kp_gt = None
    if gt_path.is_file():
        with np.load(gt_path, allow_pickle=False) as gt:
            kp_gt = gt["keypoints"]
    seen = np.ones(len(frames), dtype=bool)
    confidence = np.ones(len(frames))
    first_px = None
    if source == "mediapipe":
        raw, seen, score, first_px = _mediapipe_keypoints(frames, handedness)
        kp = one_euro(bridge_gaps(raw, seen), 1.0 / loaded.fps, KEYPOINT_FILTER)
        confidence = np.where(seen, score, 0.0)
    elif kp_gt is None:
        raise BundleError(
            f"{bundle}: --keypoints oracle needs the bundle's ground_truth.npz (a rendered bundle); "
            "without it use --keypoints mediapipe"
        )
    else:
        kp = kp_gt
        with np.load(
            gt_path, allow_pickle=False
        ) as gt:  # a perfect 2D detector at frame 0: the true landmarks
            first_px, _ = camera.project(gt["keypoints_base"][0])
    tcp0 = loaded.T_base_tcp0.get("hand")
    if tcp0 is not None:
        T0 = tcp0
    elif first_px is not None:
        T0 = tcp0_from_landmarks(first_px, kp[0], depth0, camera)
    else:
        raise BundleError(f"{bundle}: meta.json lacks T_base_tcp0.hand and no landmarks at frame 0")
    start = time.perf_counter()
    track = track_hand_region(frames, depth0, camera, T0)
    track_ms = (time.perf_counter() - start) / len(frames) * 1e3
    times = loaded.times
    hand = HandState(kp, handedness, confidence)
    plan = ToolPlan.single("hand", times, track.T_base_tcp, hand, loaded.fps)
    kp_err = None
    if source == "mediapipe" and kp_gt is not None:
        kp_err = float(np.linalg.norm(kp - kp_gt, axis=-1).mean() * 1e3)
    report = {
        "frames": len(frames),
        "track_ms_per_frame": track_ms,
        "tracked_points_min": int(track.n_points.min()),
        "keypoint_source": source,
        "keypoint_frames_detected": int(seen.sum()),
        "keypoint_filter": None if source == "oracle" else dataclasses.asdict(KEYPOINT_FILTER),
        "keypoint_err_mm": kp_err,
    }
    return plan, report, seen


def _mediapipe_keypoints(
    frames: np.ndarray, handedness: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Per-frame wrist-frame keypoints (zero where no hand was detected), which frames had a
    detection, the detector's score per frame (0 without one) and the frame-0 landmark pixels
    (None if missed)."""
    from tcidm_core.perception.hands.landmarker import HandLandmarker, keypoints_in_wrist_frame

    landmarker = HandLandmarker()
    out = np.zeros((len(frames), 21, 3))
    seen = np.zeros(len(frames), dtype=bool)
    score = np.zeros(len(frames))
    first_px = None
    try:
        for k, rgb in enumerate(frames):
            det = landmarker.detect(rgb)
            if det is not None:
                out[k] = keypoints_in_wrist_frame(det.world_m, handedness)
                seen[k] = True
                score[k] = float(np.clip(det.score, 0.0, 1.0))
                if k == 0:
                    first_px = det.image_px
    finally:
        landmarker.close()
    if not seen.any():
        raise ToolNotVisibleError("MediaPipe found no hand in any frame")
    return out, seen, score, first_px


def is_hand_bundle(folder: Path) -> bool:
    """A plan bundle of a human hand (`meta.json` embodiment `human_hand`)."""
    from tcidm_core.perception.bundle_meta import read_meta

    return read_meta(Path(folder)).get("embodiment") == "human_hand"


def run_hand_bundle(
    folder: Path, embodiment: Any, stage: Path, keypoints: str = "mediapipe"
) -> tuple[Any, dict[str, Any]]:
    """`tcidm run` on a human-hand bundle: perceive (`keypoints` as in `perceive_hand`),
    retarget + IK, write the plans."""
    plan, report = perceive_hand(Path(folder), keypoints)
    joint_plan = embodiment.solve(plan)
    plan.save(stage / "tool_plan.json")
    joint_plan.save(stage / "joint_plan.npz")
    report = {**report, "ms_per_frame": report["track_ms_per_frame"], "warnings": []}
    if report["keypoint_source"] == "oracle":
        report["warnings"].append(ORACLE_WARNING)
    return joint_plan, {"perception": report}
