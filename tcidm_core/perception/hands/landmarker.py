"""MediaPipe hand landmarker (optional `hand` extra), built offline from registry files.

The mediapipe 0.10.21 wheel (Apache-2.0) carries `palm_detection_full.tflite` and
`hand_landmark_full.tflite`; zipped as `hand_detector.tflite` + `hand_landmarks_detector.tflite`
they are a `.task` file that the current mediapipe Tasks API runs with no download.
`build_task_file` makes it with `pip download` (the package registry, never a model hub);
`./run setup-hand` installs mediapipe without its non-headless OpenCV and calls it.

`HandLandmarker.detect(rgb)` returns image landmarks (pixels) and world landmarks (metres,
centred on the hand), and `keypoints_in_wrist_frame` expresses those in the wrist frame of
`tcidm_core.hands.human` (what `HandState` carries).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tcidm_core.errors import CheckpointError, MissingDependencyError, ShapeError
from tcidm_core.hands import human

WHEEL_VERSION = "0.10.21"
WHEEL_MEMBERS = {
    "hand_detector.tflite": "mediapipe/modules/palm_detection/palm_detection_full.tflite",
    "hand_landmarks_detector.tflite": "mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
}
ENV_TASK = "TCIDM_HAND_TASK"


def default_task_path() -> Path:
    """`$TCIDM_HAND_TASK`, else `~/.cache/tcidm/hand_landmarker.task` (XDG cache home)."""
    if os.environ.get(ENV_TASK):
        return Path(os.environ[ENV_TASK])
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return cache / "tcidm" / "hand_landmarker.task"


def task_from_wheel(wheel: Path, out: Path) -> Path:
    """Zip the two models of a mediapipe 0.10.21 wheel into a `.task` file at `out`."""
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        missing = [m for m in WHEEL_MEMBERS.values() if m not in names]
        if missing:
            raise CheckpointError(f"{wheel}: lacks {missing}; expected a mediapipe 0.10.21 wheel")
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".part")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as task:
            for name, member in WHEEL_MEMBERS.items():
                task.writestr(name, z.read(member))
    tmp.replace(out)
    return out


def build_task_file(out: Path | None = None) -> Path:
    """Download the mediapipe 0.10.21 wheel from the package registry (no dependencies; the
    models are platform-independent, so any manylinux wheel serves) and build the `.task`."""
    out = Path(out) if out is not None else default_task_path()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable, "-m", "pip", "download", "-q", f"mediapipe=={WHEEL_VERSION}",
            "--no-deps", "--only-binary=:all:", "--platform", "manylinux_2_28_x86_64",
            "--python-version", "3.11", "-d", tmp,
        ]  # fmt: skip
        subprocess.run(cmd, check=True)
        wheel = next(Path(tmp).glob("mediapipe-*.whl"))
        return task_from_wheel(wheel, out)


@dataclass(frozen=True)
class HandDetection:
    """One hand: `image_px` (21, 2) pixels, `world_m` (21, 3) metres (MediaPipe world frame,
    centred on the hand), `handedness` of the person's hand, and the detector's `score`."""

    image_px: np.ndarray
    world_m: np.ndarray
    handedness: Literal["left", "right"]
    score: float


def keypoints_in_wrist_frame(world_m: np.ndarray, handedness: str) -> np.ndarray:
    """(21, 3) landmarks in any metric frame -> the same in the hand's wrist frame (m)."""
    kp = np.asarray(world_m, dtype=np.float64)
    if kp.shape != (21, 3):
        raise ShapeError(f"hand landmarks: expected (21, 3), got {kp.shape}")
    T = human.wrist_frame(kp, handedness)
    return (kp - T[:3, 3]) @ T[:3, :3]


class HandLandmarker:
    """MediaPipe Tasks hand landmarker on RGB frames, offline from a local `.task` file."""

    def __init__(self, task_path: Path | None = None, min_confidence: float = 0.3) -> None:
        try:
            import mediapipe as mp
            from mediapipe.tasks.python import BaseOptions, vision
        except ImportError:
            raise MissingDependencyError(
                "the MediaPipe hand landmarker needs mediapipe: run `./run setup-hand` (installs "
                "it beside the headless OpenCV and builds the .task file)"
            ) from None
        path = Path(task_path) if task_path is not None else default_task_path()
        if not path.is_file():
            raise CheckpointError(f"hand landmarker model not found: {path} (run ./run setup-hand)")
        options = vision.HandLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(path)),
            running_mode=vision.RunningMode.IMAGE,
            num_hands=1,
            min_hand_detection_confidence=min_confidence,
            min_hand_presence_confidence=min_confidence,
        )
        self._mp: Any = mp
        self._landmarker = vision.HandLandmarker.create_from_options(options)

    def detect(self, rgb: np.ndarray) -> HandDetection | None:
        """The most confident hand in an (H, W, 3) uint8 RGB frame, or None."""
        frame = np.ascontiguousarray(rgb, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ShapeError(f"frame: expected (H, W, 3) RGB, got {frame.shape}")
        image = self._mp.Image(image_format=self._mp.ImageFormat.SRGB, data=frame)
        result = self._landmarker.detect(image)
        if not result.hand_landmarks:
            return None
        h, w = frame.shape[:2]
        lm = result.hand_landmarks[0]
        world = result.hand_world_landmarks[0]
        cat = result.handedness[0][0]
        # The label is the person's hand in the image as given (the Tasks API no longer assumes a
        # mirrored selfie image): a rendered right hand is "Right", and its world landmarks fit a
        # right hand (22 mm) rather than a left one (60 mm); tests/test_hand_perception.py.
        label: Literal["left", "right"] = "right" if cat.category_name == "Right" else "left"
        return HandDetection(
            image_px=np.array([[p.x * w, p.y * h] for p in lm]),
            world_m=np.array([[p.x, p.y, p.z] for p in world]),
            handedness=label,
            score=float(cat.score),
        )

    def close(self) -> None:
        self._landmarker.close()


if __name__ == "__main__":  # `python -m tcidm_core.perception.hands.landmarker [OUT]`
    print(build_task_file(Path(sys.argv[1]) if len(sys.argv) > 1 else None))
