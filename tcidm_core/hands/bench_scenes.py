"""`tcidm bench hands`, per scene: MediaPipe on a rendered human-hand clip, then the robot hands.

One scene = one task (`ball`, `cloth`) rendered with one scene seed (`hand_look.sample_look`:
skin, colours, lights, camera). Measured against the render's `ground_truth.npz`:

  * detection rate: frames in which MediaPipe finds the hand;
  * 3D keypoint error (mm, mean over the 21 keypoints of the detected frames): in the wrist frame
    (MediaPipe's hand shape alone) and in the camera frame (the shape placed by the perceived
    wrist trajectory: both errors together);
  * wrist error: the perceived palm TCP against the true one, position (mm) and rotation (deg),
    mean over the clip, and its position at frame 0 (PnP + depth);
  * per robot hand and keypoint source (`mediapipe`, `oracle` = the ground truth): retarget + IK,
    execute in MuJoCo, success = the object moved far enough (`hand_tasks.execute_hand_plan`).

`run_scene` is a plain function of plain arguments, so scenes can run in worker processes.
"""

from __future__ import annotations

import traceback
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.effector import HandState
from tcidm_core.geometry import rotation_angle_rad
from tcidm_core.hands import human

NAN = float("nan")


def keypoint_metrics(bundle: Path, T_base_tcp: np.ndarray, kp_wrist: np.ndarray,
                     seen: np.ndarray) -> dict[str, float]:  # fmt: skip
    """Detection and keypoint / wrist errors of perceived keypoints `kp_wrist` (N, 21, 3, wrist
    frame, m) on the frames `seen` (N,) and of the palm TCP trajectory `T_base_tcp` (N, 4, 4)."""
    from tcidm_core.perception.bundle_meta import parse_camera, read_meta

    T_base_camera = parse_camera(read_meta(bundle)).T_base_camera
    with np.load(bundle / "ground_truth.npz", allow_pickle=False) as gt:
        kp_gt, kp_gt_base, T_gt = gt["keypoints"], gt["keypoints_base"], gt["T_base_tcp"]
    T_camera_wrist = np.linalg.inv(T_base_camera) @ T_base_tcp @ np.linalg.inv(human.T_WRIST_TCP)
    kp_cam = np.einsum("nij,nkj->nki", T_camera_wrist[:, :3, :3], kp_wrist)
    kp_cam += T_camera_wrist[:, None, :3, 3]
    T_camera_base = np.linalg.inv(T_base_camera)
    kp_cam_gt = kp_gt_base @ T_camera_base[:3, :3].T + T_camera_base[:3, 3]
    pos = np.linalg.norm(T_base_tcp[:, :3, 3] - T_gt[:, :3, 3], axis=1) * 1e3
    s = np.asarray(seen, dtype=bool)
    mm = 1e3 if s.any() else NAN
    return {
        "frames": int(s.size),
        "detected": int(s.sum()),
        "detection_rate": float(s.mean()),
        "kp_wrist_mm": float(np.linalg.norm(kp_wrist[s] - kp_gt[s], axis=-1).mean() * mm),
        "kp_camera_mm": float(np.linalg.norm(kp_cam[s] - kp_cam_gt[s], axis=-1).mean() * mm),
        "wrist0_mm": float(pos[0]),
        "wrist_mm": float(pos.mean()),
        "wrist_deg": float(np.degrees(rotation_angle_rad(T_base_tcp, T_gt)).mean()),
    }


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"


def run_scene(
    task: str,
    seed: int,
    hands: list[str],
    sources: list[str],
    width: int,
    height: int,
    out: str,
) -> dict[str, Any]:
    """Render scene (`task`, `seed`) into `out`, perceive it with each keypoint source, execute
    every hand's plan; returns the metrics, each run's result, and the MediaPipe keypoints
    (`keypoints`, (N, 21, 3), wrist frame; None without them) for the retargeter comparison."""
    from tcidm_core.demos.hand_tasks import execute_hand_plan, render_hand_bundle
    from tcidm_core.perception.hands.pipeline import perceive_hand_frames
    from tcidm_core.registry import load_registry

    folder = Path(out) / f"{task}_{seed}"
    row: dict[str, Any] = {"task": task, "seed": seed, "keypoints": None, "runs": {}}
    bundle = render_hand_bundle(task, folder / "bundle", width, height, seed)
    plans: dict[str, Any] = {}
    for source in sources:
        try:
            plan, report, seen = perceive_hand_frames(bundle, source)
        except Exception as exc:  # noqa: BLE001 - a bench row, reported
            plans[source] = _error(exc)
            continue
        plans[source] = (plan, report)
        if source == "mediapipe":
            track = plan.tools[0]
            assert isinstance(track.effector, HandState)  # perceive_hand's one tool `hand`
            kp = track.effector.keypoints
            row |= keypoint_metrics(bundle, track.T_base_tcp, kp, seen)
            row["keypoints"] = kp
    registry = load_registry()
    for hand in hands:
        embodiment = registry.create(hand)  # as configured: on the Panda, its retargeter
        for source, perceived in plans.items():
            if isinstance(perceived, str):
                row["runs"].setdefault(hand, {})[source] = {"success": False, "error": perceived}
                continue
            try:
                r = execute_hand_plan(
                    embodiment, task, bundle, perceived[0], perceived[1],
                    folder / f"{hand}_{source}", seed=seed,
                )  # fmt: skip
                result = {"success": bool(r["success"]), "moved_cm": r["object_moved_m"] * 100}
            except Exception as exc:  # noqa: BLE001 - a bench row, reported
                result = {"success": False, "error": _error(exc)}
                (folder / f"{hand}_{source}.error.txt").write_text(traceback.format_exc())
            row["runs"].setdefault(hand, {})[source] = result
    return row
