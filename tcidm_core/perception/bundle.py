"""Reading a plan bundle (docs/design.md §2) with a specific error for each kind of bad input.

A bundle folder holds `video.mp4` (or `frames/000000.png ...`), `depth0.npy` (float32 m) or
`depth0.png` (uint16 mm), optionally `depth/000000.npy ...` (relative depth per frame), and
`meta.json`. Any other file (e.g. `ground_truth.npz`) is ignored.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import (
    BundleError,
    CameraError,
    DepthError,
    MissingFileError,
    PlanValidationError,
    VideoError,
)
from tcidm_core.validate import as_array, check_poses

DEPTH_MAX_M = 20.0
"""Depths above this are taken for millimetres or garbage: depth0 must be metric (m)."""


RELATIVE_KINDS = ("depth", "disparity")
"""What a bundle's relative depth can be affine in (meta.json `relative_kind`)."""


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
        try:
            depth = np.load(npy, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise DepthError(f"{npy}: not a readable .npy array ({exc})") from None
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
        d = np.load(f, allow_pickle=False)
        if d.shape != (height, width) or d.dtype.kind != "f":
            raise DepthError(f"{f}: expected float ({height}, {width}), got {d.dtype} {d.shape}")
        out[i] = d
    return out


def read_meta(folder: Path) -> dict[str, Any]:
    """A bundle's `meta.json` as a dict with its required keys, or a specific error."""
    path = folder / "meta.json"
    if not path.is_file():
        raise MissingFileError(f"{folder}: no meta.json")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise BundleError(f"{path}: malformed JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(meta, dict):
        raise BundleError(f"{path}: expected a JSON object")
    missing = [k for k in ("fps", "camera", "embodiment") if k not in meta]
    if missing:
        raise BundleError(f"{path}: missing keys {missing}")
    return meta


def _camera(meta: dict[str, Any]) -> PinholeCamera:
    cam = meta["camera"]
    if not isinstance(cam, dict) or any(
        k not in cam for k in ("width", "height", "K", "T_base_camera")
    ):
        raise CameraError("meta.json camera: expected {width, height, K, T_base_camera}")
    try:
        K = as_array(cam["K"], (3, 3), "camera.K")
    except PlanValidationError as exc:
        raise CameraError(f"meta.json {exc}") from None
    if not (K[0, 0] > 0 and K[1, 1] > 0 and K[0, 2] > 0 and K[1, 2] > 0):
        raise CameraError(f"camera.K: fx, fy, cx, cy must be positive, got {K.tolist()}")
    try:
        T = as_array(cam["T_base_camera"], (4, 4), "camera.T_base_camera")
        check_poses(T[None], "camera.T_base_camera", tol=1e-5)
        return PinholeCamera(int(cam["width"]), int(cam["height"]), K, T)
    except PlanValidationError as exc:
        raise CameraError(f"meta.json {exc} (T_base_camera must be a rigid transform)") from None


def _poses_by_tool(value: Any, what: str) -> dict[str, np.ndarray]:
    if value is None:
        return {}
    items = value.items() if isinstance(value, dict) else [("", value)]
    out = {}
    for name, T in items:
        label = f"{what}[{name!r}]" if name else what
        try:
            arr = as_array(T, (4, 4), label)
            check_poses(arr[None], label, tol=1e-5)
        except PlanValidationError as exc:
            raise BundleError(f"meta.json {exc}") from None
        out[name] = arr
    return out


def _effector0(value: Any) -> dict[str, dict[str, Any]]:
    """meta.json `effector0` by tool ("" for one untargeted state); an `aperture` must be a
    normalised opening (0 closed .. 1 open)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise BundleError(f"meta.json effector0: expected an object, got {value!r}")
    states = value if any(isinstance(v, dict) for v in value.values()) else {"": value}
    for tool, state in states.items():
        where = f"effector0[{tool!r}]" if tool else "effector0"
        if not isinstance(state, dict):
            raise BundleError(f"meta.json {where}: expected an object, got {state!r}")
        a = state.get("aperture")
        if a is not None and (
            isinstance(a, bool)
            or not isinstance(a, (int, float))
            or not np.isfinite(a)
            or not -1e-3 <= a <= 1.0 + 1e-3
        ):
            raise BundleError(
                f"meta.json {where}.aperture: {a!r}; expected a number in [0, 1] (the "
                "normalised opening: 0 closed, 1 open)"
            )
    return states


def load_bundle(path: str | Path) -> PlanBundle:
    """Load and check a bundle. Embodiment-specific checks (joint count, visibility) come later."""
    folder = Path(path)
    if not folder.is_dir():
        raise MissingFileError(f"plan bundle folder not found: {folder}")
    meta = read_meta(folder)
    fps = meta["fps"]
    if not isinstance(fps, (int, float)) or fps <= 0:
        raise BundleError(f"meta.json fps: expected a positive number, got {fps!r}")
    camera = _camera(meta)
    frames = read_frames(folder)
    n, h, w = frames.shape[:3]
    if (w, h) != (camera.width, camera.height):
        raise VideoError(
            f"video frames are {w}x{h} but the camera in meta.json is {camera.width}x{camera.height}"
        )
    depth0 = _read_depth0(folder, h, w)
    q0 = meta.get("q0")
    q0_arr = None
    if q0 is not None:
        try:
            q0_arr = as_array(q0, (None,), "meta.json q0")
        except PlanValidationError as exc:
            raise BundleError(str(exc)) from None
    effector0 = _effector0(meta.get("effector0"))
    camera_poses = meta.get("camera_poses")
    relative_kind = meta.get("relative_kind", "depth")
    if relative_kind not in RELATIVE_KINDS:
        raise BundleError(
            f"meta.json relative_kind: {relative_kind!r}; expected one of {list(RELATIVE_KINDS)}"
        )
    return PlanBundle(
        path=folder,
        frames=frames,
        fps=float(fps),
        camera=camera,
        depth0_m=depth0,
        relative_depth=_read_relative_depth(folder, n, h, w),
        relative_kind=relative_kind,
        embodiment=str(meta["embodiment"]),
        joint_names=tuple(meta.get("joint_names", [])),
        q0=q0_arr,
        T_base_tcp0=_poses_by_tool(meta.get("T_base_tcp0"), "T_base_tcp0"),
        effector0=effector0,
        camera_poses=None
        if camera_poses is None
        else as_array(camera_poses, (n, 4, 4), "camera_poses"),
        instruction=str(meta.get("instruction", "")),
        meta=meta,
    )
