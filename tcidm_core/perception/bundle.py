"""Reading a plan bundle (docs/design.md §2) with a specific error for each kind of bad input.

A bundle folder holds `video.mp4` (or `frames/000000.png ...`), `depth0.npy` (float32 m) or
`depth0.png` (uint16 mm), optionally `depth/000000.npy ...` (relative depth per frame), and
`meta.json`. Any other file (e.g. `ground_truth.npz`) is ignored.
"""

from __future__ import annotations

import tokenize
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import DepthError, MissingFileError, VideoError
from tcidm_core.perception.bundle_meta import (
    parse_camera,
    parse_camera_poses,
    parse_effector0,
    parse_fps,
    parse_handedness,
    parse_joint_names,
    parse_poses_by_tool,
    parse_q0,
    parse_relative_kind,
    parse_text,
    read_meta,
)

DEPTH_MAX_M = 20.0
"""Depths above this are taken for millimetres or garbage: depth0 must be metric (m)."""

RELATIVE_MIN_VALID = 0.01
"""The least share of valid pixels (non-zero, finite) a relative depth map may have."""


@dataclass(frozen=True)
class PlanBundle:
    """A loaded bundle. `frames` (N, H, W, 3) uint8 RGB; depths in metres (0 = invalid)."""

    path: Path
    frames: np.ndarray
    fps: float
    camera: PinholeCamera
    depth0_m: np.ndarray
    relative_depth: np.ndarray | None
    embodiment: str
    joint_names: tuple[str, ...]
    q0: np.ndarray | None
    T_base_tcp0: dict[str, np.ndarray]
    effector0: dict[str, dict[str, Any]]
    camera_poses: np.ndarray | None
    instruction: str
    meta: dict[str, Any]
    relative_kind: str = "depth"
    """What `relative_depth` is affine in: "depth" (m) or "disparity" (1/m); 0 = invalid
    (meta.json `relative_kind`, default "depth")."""

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.fps


def read_frames(folder: Path) -> np.ndarray:
    """(N, H, W, 3) uint8 RGB frames of a bundle's `video.mp4`, else its `frames/*.png`."""
    video = folder / "video.mp4"
    frames_dir = folder / "frames"
    frames: list[np.ndarray] = []
    if video.is_file():
        cap = cv2.VideoCapture(str(video))
        if not cap.isOpened():
            raise VideoError(f"{video}: cannot be opened as a video (expected an MP4 file)")
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        cap.release()
        source = str(video)
    elif frames_dir.is_dir():
        for png in sorted(frames_dir.glob("*.png")):
            image = cv2.imread(str(png), cv2.IMREAD_COLOR)
            if image is None:
                raise VideoError(f"{png}: unreadable image")
            frames.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
        source = str(frames_dir)
    else:
        raise VideoError(f"{folder}: no plan video (expected video.mp4 or frames/000000.png ...)")
    if not frames:
        raise VideoError(f"{source}: the plan video has zero frames")
    shapes = {f.shape for f in frames}
    if len(shapes) != 1:
        raise VideoError(f"{source}: frames have different sizes {sorted(shapes)}")
    return np.stack(frames)


def _read_depth0(folder: Path, height: int, width: int) -> np.ndarray:
    npy, png = folder / "depth0.npy", folder / "depth0.png"
    if npy.is_file():
        depth = _load_npy(npy)
        if depth.dtype not in (np.float32, np.float64):
            raise DepthError(
                f"{npy}: dtype {depth.dtype}; expected float32 metres (or depth0.png as uint16 mm)"
            )
        depth = depth.astype(np.float32)
    elif png.is_file():
        raw = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
        if raw is None or raw.dtype != np.uint16 or raw.ndim != 2:
            got = "unreadable" if raw is None else f"{raw.dtype} with shape {raw.shape}"
            raise DepthError(
                f"{png}: expected a single-channel uint16 PNG in millimetres, got {got}"
            )
        depth = raw.astype(np.float32) / 1000.0
    else:
        raise DepthError(f"{folder}: no frame-0 metric depth (expected depth0.npy or depth0.png)")
    if depth.shape != (height, width):
        raise DepthError(f"depth0: shape {depth.shape}, expected (H, W) = ({height}, {width})")
    depth = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    valid = depth > 0
    if not valid.any():
        raise DepthError("depth0: no valid pixel (all zero, negative or non-finite)")
    median = float(np.median(depth[valid]))
    if median > DEPTH_MAX_M:
        raise DepthError(
            f"depth0: median valid depth {median:.1f} is not a plausible distance in metres "
            "(millimetres in a .npy? depth0.npy must be metres, depth0.png millimetres)"
        )
    depth[depth < 0] = 0.0
    return depth


def _read_relative_depth(folder: Path, n: int, height: int, width: int) -> np.ndarray | None:
    depth_dir = folder / "depth"
    if not depth_dir.is_dir():
        return None
    files = sorted(depth_dir.glob("*.npy"))
    if len(files) != n:
        raise DepthError(f"{depth_dir}: {len(files)} depth maps for {n} video frames")
    out = np.empty((n, height, width), dtype=np.float32)
    for i, f in enumerate(files):
        d = _load_npy(f)
        if d.shape != (height, width) or d.dtype.kind != "f":
            raise DepthError(f"{f}: expected float ({height}, {width}), got {d.dtype} {d.shape}")
        out[i] = np.where(np.isfinite(d), d, 0.0)  # NaN / inf: invalid, as 0 is
        valid = np.count_nonzero(out[i])
        if valid < RELATIVE_MIN_VALID * out[i].size:
            raise DepthError(
                f"{f}: {valid} of {out[i].size} pixels valid (non-zero, finite); expected a "
                f"relative depth map with at least {RELATIVE_MIN_VALID:.0%} of them valid"
            )
    return out


def _load_npy(path: Path) -> np.ndarray:
    """One `.npy` array (no pickles), or a `DepthError` naming the file and what it was."""
    try:
        arr = np.load(path, allow_pickle=False)
    except (SyntaxError, tokenize.TokenError):  # numpy parses the header as a Python literal
        raise DepthError(f"{path}: not a readable .npy array (garbled header)") from None
    except (ValueError, OSError, EOFError) as exc:
        raise DepthError(f"{path}: not a readable .npy array ({_one_line(exc)})") from None
    if not isinstance(arr, np.ndarray):  # an .npz archive under a .npy name
        arr.close()
        raise DepthError(f"{path}: an .npz archive, expected one .npy array")
    return arr


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200] or type(exc).__name__


def load_bundle(path: str | Path) -> PlanBundle:
    """Load and check a bundle. Embodiment-specific checks (joint ranges, forward kinematics,
    visibility) come later (`perception.pipeline.initial_poses`), before any perception."""
    folder = Path(path)
    if not folder.is_dir():
        raise MissingFileError(f"plan bundle folder not found: {folder}")
    meta = read_meta(folder)
    fps = parse_fps(meta["fps"])
    camera = parse_camera(meta)
    joint_names = parse_joint_names(meta.get("joint_names"))
    q0_arr = parse_q0(meta.get("q0"), joint_names)
    T_base_tcp0 = parse_poses_by_tool(meta.get("T_base_tcp0"), "T_base_tcp0")
    effector0 = parse_effector0(meta.get("effector0"))
    relative_kind = parse_relative_kind(meta.get("relative_kind", "depth"))
    instruction = parse_text(meta, "instruction", "")
    parse_handedness(meta.get("handedness", "right"))
    frames = read_frames(folder)
    n, h, w = frames.shape[:3]
    if (w, h) != (camera.width, camera.height):
        raise VideoError(
            f"video frames are {w}x{h} but the camera in meta.json is {camera.width}x{camera.height}"
        )
    camera_poses = parse_camera_poses(meta.get("camera_poses"), n)
    depth0 = _read_depth0(folder, h, w)
    return PlanBundle(
        path=folder,
        frames=frames,
        fps=fps,
        camera=camera,
        depth0_m=depth0,
        relative_depth=_read_relative_depth(folder, n, h, w),
        relative_kind=relative_kind,
        embodiment=meta["embodiment"],
        joint_names=joint_names,
        q0=q0_arr,
        T_base_tcp0=T_base_tcp0,
        effector0=effector0,
        camera_poses=camera_poses,
        instruction=instruction,
        meta=meta,
    )
