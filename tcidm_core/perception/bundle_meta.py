"""A plan bundle's `meta.json` (docs/design.md §2): its keys and each field's checks, with a
specific error for each kind of bad value (`bundle.py` reads the rest of the bundle;
`tcidm_core.bundle_writer` writes it).

Units: fps in Hz, camera sizes in px, `K` in px, poses 4x4 rigid transforms (m), `q0` in rad.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import BundleError, CameraError, MissingFileError, PlanValidationError
from tcidm_core.validate import as_array, check_poses, finite_number

RELATIVE_KINDS = ("depth", "disparity")
"""What a bundle's relative depth can be affine in (meta.json `relative_kind`)."""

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
            f"meta.json embodiment: {short(name)}; expected the name of a registered "
            "embodiment (a non-empty string) or 'human_hand'"
        )
    return meta


def short(value: Any, limit: int = 60) -> str:
    """`repr(value)`, cut to `limit` characters, for one-line messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def parse_fps(value: Any) -> float:
    lo, hi = FPS_RANGE
    if not finite_number(value) or not lo <= value <= hi:
        raise BundleError(
            f"meta.json fps: {short(value)}; expected the video's frame rate, a number in "
            f"[{lo:g}, {hi:g}] (Hz)"
        )
    return float(value)


def parse_camera(meta: dict[str, Any]) -> PinholeCamera:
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
                f"meta.json camera.{key}: {short(size)}; expected a whole number of pixels in "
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


def parse_joint_names(value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if (
        not isinstance(value, list)
        or not all(isinstance(v, str) and v for v in value)
        or len(set(value)) != len(value)
    ):
        raise BundleError(
            f"meta.json joint_names: {short(value)}; expected a list of distinct joint names "
            "(non-empty strings) in the embodiment's joint order"
        )
    return tuple(value)


def parse_q0(value: Any, joint_names: tuple[str, ...]) -> np.ndarray | None:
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


def parse_poses_by_tool(value: Any, what: str) -> dict[str, np.ndarray]:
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


def parse_camera_poses(value: Any, n: int) -> np.ndarray | None:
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


def parse_text(meta: dict[str, Any], key: str, default: str) -> str:
    value = meta.get(key, default)
    if not isinstance(value, str):
        raise BundleError(f"meta.json {key}: {short(value)}; expected a string")
    return value


def parse_effector0(value: Any) -> dict[str, dict[str, Any]]:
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
                f"meta.json {where}.aperture: {short(a)}; expected a number in [0, 1] (the "
                "normalised opening: 0 closed, 1 open)"
            )
    return states


def parse_relative_kind(value: Any) -> str:
    """meta.json `relative_kind`: what the relative depth is affine in (`RELATIVE_KINDS`)."""
    if not isinstance(value, str) or value not in RELATIVE_KINDS:
        raise BundleError(
            f"meta.json relative_kind: {short(value)}; expected one of {list(RELATIVE_KINDS)}"
        )
    return value


def parse_handedness(value: Any) -> str:
    """meta.json `handedness` of a human-hand bundle: "left" or "right"."""
    if not isinstance(value, str) or value not in ("left", "right"):
        raise BundleError(f"meta.json handedness: {short(value)}; expected 'left' or 'right'")
    return value
