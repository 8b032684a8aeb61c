"""Reading a plan bundle (docs/design.md §2) with a specific error for each kind of bad input.

A bundle folder holds `video.mp4` (or `frames/000000.png ...`), `depth0.npy` (float32 m) or
`depth0.png` (uint16 mm), optionally `depth/000000.npy ...` (relative depth per frame), and
`meta.json`. Any other file (e.g. `ground_truth.npz`) is ignored.
"""

from __future__ import annotations

import json
import tokenize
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
from tcidm_core.validate import as_array, check_poses, finite_number

DEPTH_MAX_M = 20.0
"""Depths above this are taken for millimetres or garbage: depth0 must be metric (m)."""


RELATIVE_KINDS = ("depth", "disparity")
"""What a bundle's relative depth can be affine in (meta.json `relative_kind`)."""

RELATIVE_MIN_VALID = 0.01
"""The least share of valid pixels (non-zero, finite) a relative depth map may have."""
FPS_RANGE = (0.1, 1000.0)
"""Frame rates (Hz) a plan video may have: a plausible video, not a typo or a period."""
IMAGE_MAX_PX = 16384
"""The largest camera width or height (px) a bundle may declare."""
META_KEYS = (
    "fps",
    "camera",
    "embodiment",
    "joint_names",
    "q0",
    "T_base_tcp0",
    "effector0",
    "instruction",
    "relative_kind",
    "camera_poses",
    "handedness",
)
"""Every key a meta.json may hold (docs/design.md §2; `handedness`: a human-hand bundle)."""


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


def read_meta(folder: Path) -> dict[str, Any]:
    """A bundle's `meta.json` as a dict with its required keys, or a specific error."""
    path = folder / "meta.json"
    if not path.is_file():
        raise MissingFileError(f"{folder}: no meta.json")
    try:
        meta = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise BundleError(
            f"{path}: not UTF-8 text (byte {exc.start}); expected a JSON object"
        ) from None
    except json.JSONDecodeError as exc:
        raise BundleError(f"{path}: malformed JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise BundleError(f"{path}: JSON nested too deeply; expected a flat JSON object") from None
    if not isinstance(meta, dict):
        raise BundleError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    missing = [k for k in ("fps", "camera", "embodiment") if k not in meta]
    if missing:
        raise BundleError(f"{path}: missing keys {missing}")
    unknown = sorted(set(meta) - set(META_KEYS))
    if unknown:
        raise BundleError(f"meta.json: unknown key(s) {unknown}; valid keys are {list(META_KEYS)}")
    name = meta["embodiment"]
    if not isinstance(name, str) or not name:
        raise BundleError(
            f"meta.json embodiment: {_short(name)}; expected the name of a registered "
            "embodiment (a non-empty string) or 'human_hand'"
        )
    return meta


def _short(value: Any, limit: int = 60) -> str:
    """`repr(value)`, cut to `limit` characters, for one-line messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fps(value: Any) -> float:
    lo, hi = FPS_RANGE
    if not finite_number(value) or not lo <= value <= hi:
        raise BundleError(
            f"meta.json fps: {_short(value)}; expected the video's frame rate, a number in "
            f"[{lo:g}, {hi:g}] (Hz)"
        )
    return float(value)


def _camera(meta: dict[str, Any]) -> PinholeCamera:
    cam = meta["camera"]
    if not isinstance(cam, dict) or any(
        k not in cam for k in ("width", "height", "K", "T_base_camera")
    ):
        raise CameraError("meta.json camera: expected {width, height, K, T_base_camera}")
    unknown = sorted(set(cam) - {"width", "height", "K", "T_base_camera"})
    if unknown:
        raise CameraError(
            f"meta.json camera: unknown key(s) {unknown}; valid keys are "
            "['width', 'height', 'K', 'T_base_camera']"
        )
    for key in ("width", "height"):
        size = cam[key]
        if isinstance(size, bool) or not isinstance(size, int) or not 1 <= size <= IMAGE_MAX_PX:
            raise CameraError(
                f"meta.json camera.{key}: {_short(size)}; expected a whole number of pixels in "
                f"[1, {IMAGE_MAX_PX}]"
            )
    try:
        K = as_array(cam["K"], (3, 3), "camera.K")
    except PlanValidationError as exc:
        raise CameraError(f"meta.json {exc}") from None
    if not (K[0, 0] > 0 and K[1, 1] > 0 and K[0, 2] > 0 and K[1, 2] > 0):
        raise CameraError(f"meta.json camera.K: fx, fy, cx, cy must be positive, got {K.tolist()}")
    try:
        T = as_array(cam["T_base_camera"], (4, 4), "camera.T_base_camera")
        check_poses(T[None], "camera.T_base_camera", tol=1e-5)
    except PlanValidationError as exc:
        raise CameraError(f"meta.json {exc} (T_base_camera must be a rigid transform)") from None
    try:
        return PinholeCamera(cam["width"], cam["height"], K, T)
    except PlanValidationError as exc:
        raise CameraError(f"meta.json {exc}") from None


def _joint_names(value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if (
        not isinstance(value, list)
        or not all(isinstance(v, str) and v for v in value)
        or len(set(value)) != len(value)
    ):
        raise BundleError(
            f"meta.json joint_names: {_short(value)}; expected a list of distinct joint names "
            "(non-empty strings) in the embodiment's joint order"
        )
    return tuple(value)


def _q0(value: Any, joint_names: tuple[str, ...]) -> np.ndarray | None:
    if value is None:
        return None
    try:
        q0 = as_array(value, (None,), "meta.json q0")
    except PlanValidationError as exc:
        raise BundleError(f"{exc} (rad, one value per joint)") from None
    if joint_names and q0.shape[0] != len(joint_names):
        raise BundleError(
            f"meta.json q0: {q0.shape[0]} values for the {len(joint_names)} joint_names "
            f"{list(joint_names)}; expected one value per joint"
        )
    return q0


def _poses_by_tool(value: Any, what: str) -> dict[str, np.ndarray]:
    if value is None:
        return {}
    if isinstance(value, dict) and not value:
        raise BundleError(
            f"meta.json {what}: an empty object; expected a 4x4 pose, or one per tool name"
        )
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


def _camera_poses(value: Any, n: int) -> np.ndarray | None:
    if value is None:
        return None
    try:
        poses = as_array(value, (n, 4, 4), "camera_poses")
        check_poses(poses, "camera_poses", tol=1e-5)
    except PlanValidationError as exc:
        raise CameraError(
            f"meta.json {exc} (one rigid 4x4 camera pose per video frame, {n} frames)"
        ) from None
    return poses


def _text(meta: dict[str, Any], key: str, default: str) -> str:
    value = meta.get(key, default)
    if not isinstance(value, str):
        raise BundleError(f"meta.json {key}: {_short(value)}; expected a string")
    return value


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
        if a is not None and (not finite_number(a) or not -1e-3 <= a <= 1.0 + 1e-3):
            raise BundleError(
                f"meta.json {where}.aperture: {_short(a)}; expected a number in [0, 1] (the "
                "normalised opening: 0 closed, 1 open)"
            )
    return states


def load_bundle(path: str | Path) -> PlanBundle:
    """Load and check a bundle. Embodiment-specific checks (joint ranges, forward kinematics,
    visibility) come later (`perception.pipeline.initial_poses`), before any perception."""
    folder = Path(path)
    if not folder.is_dir():
        raise MissingFileError(f"plan bundle folder not found: {folder}")
    meta = read_meta(folder)
    fps = _fps(meta["fps"])
    camera = _camera(meta)
    joint_names = _joint_names(meta.get("joint_names"))
    q0_arr = _q0(meta.get("q0"), joint_names)
    T_base_tcp0 = _poses_by_tool(meta.get("T_base_tcp0"), "T_base_tcp0")
    effector0 = _effector0(meta.get("effector0"))
    relative_kind = meta.get("relative_kind", "depth")
    if not isinstance(relative_kind, str) or relative_kind not in RELATIVE_KINDS:
        raise BundleError(
            f"meta.json relative_kind: {_short(relative_kind)}; expected one of "
            f"{list(RELATIVE_KINDS)}"
        )
    instruction = _text(meta, "instruction", "")
    handedness = meta.get("handedness", "right")
    if not isinstance(handedness, str) or handedness not in ("left", "right"):
        raise BundleError(f"meta.json handedness: {_short(handedness)}; expected 'left' or 'right'")
    frames = read_frames(folder)
    n, h, w = frames.shape[:3]
    if (w, h) != (camera.width, camera.height):
        raise VideoError(
            f"video frames are {w}x{h} but the camera in meta.json is {camera.width}x{camera.height}"
        )
    camera_poses = _camera_poses(meta.get("camera_poses"), n)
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
