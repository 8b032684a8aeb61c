"""The plan-bundle writer (docs/design.md §2): every scene that films a plan writes through it.

A scene streams its frames into a `BundleWriter` (`add_frame`: RGB, and optionally the frame's
relative depth and camera pose), then `finish`es with frame 0's metric depth and `BundleMeta`.
The folder gets
- `video.mp4`: the RGB frames, OpenCV `mp4v` at `fps` (perception's measured figures were made
  on these pixels, `tcidm_core.video`); with `png_frames` also `frames/000000.png ...`;
- `depth0.npy`: frame 0's z-depth, float32 H x W (m), 0 = invalid;
- `depth/000000.npy ...`: relative depth per frame, if the scene gives it (every frame or none);
- `meta.json`: fps, camera (K, `T_base_camera`), then `BundleMeta`, and `camera_poses` if given.
Ground truth (`ground_truth.npz`) is the scene's own; it writes it beside. The writer writes
into `folder` as it goes: a scene that must leave nothing partial passes a staging folder
(`tcidm_core.outdir.staged_output`).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import TcidmError


@dataclass(frozen=True)
class BundleMeta:
    """meta.json's keys besides `fps`, `camera` and `camera_poses` (the writer's); None: absent.

    Poses are 4x4 in the robot base frame (m). `T_base_tcp0` is one pose (one tool) or a
    mapping tool name -> pose; `effector0` (normalised states) is a dict, keyed by tool name
    where `T_base_tcp0` is."""

    embodiment: str
    effector0: dict[str, Any]
    instruction: str | None = None
    joint_names: Sequence[str] | None = None
    q0: np.ndarray | None = None
    """Measured joint state at frame 0 (rad), in `joint_names` order."""
    T_base_tcp0: np.ndarray | Mapping[str, np.ndarray] | None = None
    handedness: str | None = None
    """A human-hand bundle: `left` | `right`."""
    relative_kind: str | None = None
    """`depth` | `disparity`: what `depth/*.npy` is affine in (absent: depth)."""


def per_tool(values: Mapping[str, Any]) -> Any:
    """The contract's convention for per-tool keys: the value itself for one tool, else keyed."""
    return next(iter(values.values())) if len(values) == 1 else dict(values)


def camera_json(camera: PinholeCamera) -> dict[str, Any]:
    """meta.json's `camera`: size (px), K (3x3, px), `T_base_camera` (4x4, OpenCV optical)."""
    return {
        "width": camera.width,
        "height": camera.height,
        "K": camera.K.tolist(),
        "T_base_camera": camera.T_base_camera.tolist(),
    }


class BundleWriter:
    """Streams a plan bundle into the existing folder `folder`: frames at `fps` (Hz) seen by
    `camera`. `json_indent`: meta.json's indent (the hand bundles' 1 predates this writer)."""

    def __init__(
        self,
        folder: Path,
        fps: float,
        camera: PinholeCamera,
        png_frames: bool = False,
        json_indent: int = 2,
    ) -> None:
        self.folder = Path(folder)
        self.fps = fps
        self.camera = camera
        self.png_frames = png_frames
        self.json_indent = json_indent
        self.frames = 0
        self.relative_frames = 0
        self.camera_poses: list[np.ndarray] = []
        self._video: cv2.VideoWriter | None = None
        if png_frames:
            (self.folder / "frames").mkdir(exist_ok=True)

    def add_frame(
        self,
        rgb: np.ndarray,
        relative_depth: np.ndarray | None = None,
        camera_pose: np.ndarray | None = None,
    ) -> None:
        """Frame `self.frames`: RGB (H x W x 3, uint8), its relative depth (H x W), its camera
        pose (4x4, relative: meta.json's `camera_poses`)."""
        size = (self.camera.width, self.camera.height)
        if rgb.shape != (size[1], size[0], 3):
            raise TcidmError(
                f"bundle {self.folder}: frame {self.frames} is {rgb.shape}, the camera {size}"
            )
        if self._video is None:
            path = self.folder / "video.mp4"
            self._video = cv2.VideoWriter(
                str(path), cv2.VideoWriter.fourcc(*"mp4v"), self.fps, size
            )
            if not self._video.isOpened():
                raise TcidmError(f"cannot open video file {path} for writing (OpenCV mp4v)")
        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        self._video.write(bgr)
        if self.png_frames:
            cv2.imwrite(str(self.folder / "frames" / f"{self.frames:06d}.png"), bgr)
        if relative_depth is not None:
            (self.folder / "depth").mkdir(exist_ok=True)
            np.save(self.folder / "depth" / f"{self.frames:06d}.npy", relative_depth)
            self.relative_frames += 1
        if camera_pose is not None:
            self.camera_poses.append(np.asarray(camera_pose, dtype=np.float64))
        self.frames += 1

    def finish(self, depth0: np.ndarray, meta: BundleMeta) -> None:
        """Close the video (checked: it reads back), write `depth0.npy` (m) and meta.json."""
        self.close()
        n = self.frames
        if n == 0:
            raise TcidmError(f"bundle {self.folder}: no frames")
        for what, count in (
            ("relative depth", self.relative_frames),
            ("camera poses", len(self.camera_poses)),
        ):
            if count not in (0, n):
                raise TcidmError(f"bundle {self.folder}: {what} for {count} of {n} frames")
        _check_video(self.folder / "video.mp4", n, self.camera.width, self.camera.height)
        if depth0.shape != (self.camera.height, self.camera.width):
            size = f"{self.camera.width}x{self.camera.height}"
            raise TcidmError(f"bundle {self.folder}: depth0 is {depth0.shape}, the camera {size}")
        np.save(self.folder / "depth0.npy", np.asarray(depth0, dtype=np.float32))
        text = json.dumps(self.meta_json(meta), indent=self.json_indent)
        (self.folder / "meta.json").write_text(text + "\n")

    def meta_json(self, meta: BundleMeta) -> dict[str, Any]:
        """meta.json's content, in the contract's key order."""
        out: dict[str, Any] = {}
        if meta.instruction is not None:
            out["instruction"] = meta.instruction
        out["fps"] = self.fps
        out["camera"] = camera_json(self.camera)
        out["embodiment"] = meta.embodiment
        if meta.joint_names is not None:
            out["joint_names"] = list(meta.joint_names)
        if meta.q0 is not None:
            out["q0"] = [float(v) for v in meta.q0]
        T0 = meta.T_base_tcp0
        if isinstance(T0, Mapping):
            out["T_base_tcp0"] = {tool: _pose(T) for tool, T in T0.items()}
        elif T0 is not None:
            out["T_base_tcp0"] = _pose(T0)
        if meta.handedness is not None:
            out["handedness"] = meta.handedness
        out["effector0"] = meta.effector0
        if meta.relative_kind is not None:
            out["relative_kind"] = meta.relative_kind
        if self.camera_poses:
            out["camera_poses"] = [T.tolist() for T in self.camera_poses]
        return out

    def close(self) -> None:
        """Release the video file (also after an error); `finish` calls it."""
        if self._video is not None:
            self._video.release()
            self._video = None

    def __enter__(self) -> BundleWriter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def write_bundle(
    folder: Path,
    fps: float,
    camera: PinholeCamera,
    frames: Iterable[np.ndarray],
    depth0: np.ndarray,
    meta: BundleMeta,
    relative_depth: Iterable[np.ndarray] | None = None,
) -> None:
    """A whole bundle at once from RGB `frames` (and per-frame relative depth) held in memory."""
    relative = iter(relative_depth if relative_depth is not None else ())
    with BundleWriter(folder, fps, camera) as writer:
        for rgb in frames:
            writer.add_frame(rgb, next(relative, None))
        if next(relative, None) is not None:
            raise TcidmError(f"bundle {folder}: more relative depth maps than frames")
        writer.finish(depth0, meta)


def _pose(T: np.ndarray) -> list[list[float]]:
    return np.asarray(T).tolist()  # type: ignore[no-any-return]


def _check_video(path: Path, n_frames: int, width: int, height: int) -> None:
    """The MP4 must read back with OpenCV: `n_frames` frames of width x height."""
    cap = cv2.VideoCapture(str(path))
    try:
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        ok = cap.isOpened()
    finally:
        cap.release()
    if not ok or count != n_frames or size != (width, height):
        raise TcidmError(
            f"{path.name} reads back as {count} frames of {size[0]}x{size[1]}; expected "
            f"{n_frames} frames of {width}x{height}"
        )
