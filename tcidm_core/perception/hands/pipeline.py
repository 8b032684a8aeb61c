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

import numpy as np

from tcidm_core.effector import HandState
from tcidm_core.errors import BundleError, ConfigError, MissingDependencyError, ToolNotVisibleError
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.hands.filtering import OneEuro, bridge_gaps, one_euro
from tcidm_core.perception.hands.palm0 import tcp0_from_landmarks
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
