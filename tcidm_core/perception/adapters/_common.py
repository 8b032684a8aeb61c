"""Shared helpers of the pretrained-model adapters: checkpoint checks, offline hub, image settings.

Nothing here imports torch, so the plugin that registers the adapters stays cheap to import.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tcidm_core.errors import CheckpointError, MissingDependencyError, ShapeError

LEARN_EXTRA = "pip install 'tcidm[learn]' (torch 2.13 and transformers)"
WEIGHT_FILES = (
    "model.safetensors",
    "model.safetensors.index.json",
    "pytorch_model.bin",
    "pytorch_model.bin.index.json",
)
TOKENIZER_FILES = ("tokenizer.json", "vocab.json")
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
# PIL resampling codes, as preprocessor_config.json stores them -> torch interpolate modes
_RESAMPLE = {0: "nearest", 2: "bilinear", 3: "bicubic"}


def learn_import_error(model: str, exc: ImportError) -> MissingDependencyError:
    return MissingDependencyError(
        f"the {model} adapter needs torch and transformers ({exc}); install them with {LEARN_EXTRA}"
    )


def checkpoint_folder(path: str | Path, model: str, extra: Sequence[str] = ()) -> Path:
    """A local checkpoint folder holding config.json, weights and each of `extra` (any one of a
    tuple entry's names). Raises `CheckpointError` listing what is missing; never a hub id."""
    folder = Path(path).expanduser()
    if not folder.is_dir():
        raise CheckpointError(
            f"{model} checkpoint folder {str(folder)!r} does not exist; expected a local folder "
            "with config.json and model weights (tcidm never downloads models)"
        )
    missing = [] if (folder / "config.json").is_file() else ["config.json"]
    if not any((folder / name).is_file() for name in WEIGHT_FILES):
        missing.append("weights (one of " + ", ".join(WEIGHT_FILES) + ")")
    for need in extra:
        names = need.split("|")
        if not any((folder / name).is_file() for name in names):
            missing.append(" or ".join(names))
    if missing:
        raise CheckpointError(
            f"{model} checkpoint folder {str(folder)!r} is incomplete: missing {'; '.join(missing)}"
        )
    return folder.resolve()


def checkpoint_file(path: str | Path, model: str) -> Path:
    """A local checkpoint file (e.g. `scaled_offline.pth`); raises `CheckpointError` if absent."""
    file = Path(path).expanduser()
    if not file.is_file():
        raise CheckpointError(
            f"{model} checkpoint file {str(file)!r} does not exist; download it yourself and pass "
            "its local path (tcidm never downloads models)"
        )
    return file.resolve()


def read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"cannot read {path}: {exc}") from exc
    if not isinstance(data, dict):
        raise CheckpointError(f"{path} must hold a JSON object")
    return data


def model_type(folder: Path) -> str:
    return str(read_json(folder / "config.json").get("model_type", ""))


@contextmanager
def offline_hub() -> Iterator[None]:
    """`HF_HUB_OFFLINE=1` for the duration: the environment and huggingface_hub's cached flag."""
    keys = ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE")
    saved_env = {key: os.environ.get(key) for key in keys}
    constants = sys.modules.get("huggingface_hub.constants")
    saved_flag = getattr(constants, "HF_HUB_OFFLINE", None)
    os.environ.update({key: "1" for key in keys})
    if constants is not None:
        setattr(constants, "HF_HUB_OFFLINE", True)  # noqa: B010 - a module found at run time
    try:
        yield
    finally:
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        if constants is not None:
            setattr(constants, "HF_HUB_OFFLINE", saved_flag)  # noqa: B010


def import_external(module: str, model: str, package: str, repo: str) -> ModuleType:
    """Import the user's installed code for a model that is not on PyPI."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(
            f"{model} needs the module {module!r} ({exc}); install {package} from {repo} "
            "(clone it and `pip install -e .`, or put its root on PYTHONPATH)"
        ) from exc


@dataclass(frozen=True)
class ImageSettings:
    """How a model wants its pixels: target size, normalisation, resampling (HF processor keys)."""

    height: int
    width: int
    mean: tuple[float, ...] = IMAGENET_MEAN
    std: tuple[float, ...] = IMAGENET_STD
    keep_aspect_ratio: bool = False
    multiple: int = 1
    resample: str = "bilinear"

    def with_processor_config(self, folder: Path) -> ImageSettings:
        """Override from the folder's `preprocessor_config.json` (or `processor_config.json`)."""
        cfg: dict[str, Any] = {}
        if (folder / "preprocessor_config.json").is_file():
            cfg = read_json(folder / "preprocessor_config.json")
        elif (folder / "processor_config.json").is_file():
            cfg = read_json(folder / "processor_config.json").get("image_processor") or {}
        size = cfg.get("size") or {}
        out = self
        if isinstance(size, dict) and "height" in size and "width" in size:
            out = replace(out, height=int(size["height"]), width=int(size["width"]))
        if cfg.get("image_mean") is not None:
            out = replace(out, mean=tuple(float(v) for v in cfg["image_mean"]))
        if cfg.get("image_std") is not None:
            out = replace(out, std=tuple(float(v) for v in cfg["image_std"]))
        if cfg.get("keep_aspect_ratio") is not None:
            out = replace(out, keep_aspect_ratio=bool(cfg["keep_aspect_ratio"]))
        if cfg.get("ensure_multiple_of") is not None:
            out = replace(out, multiple=max(1, int(cfg["ensure_multiple_of"])))
        if cfg.get("resample") in _RESAMPLE:
            out = replace(out, resample=_RESAMPLE[int(cfg["resample"])])
        return out

    def input_size(self, height: int, width: int) -> tuple[int, int]:
        """Model input (h, w) for a (height, width) image, as the HF DPT processor computes it."""
        scale_h, scale_w = self.height / height, self.width / width
        if self.keep_aspect_ratio:  # scale as little as possible
            scale_h = scale_w = scale_w if abs(1 - scale_w) < abs(1 - scale_h) else scale_h
        m = self.multiple
        return (
            max(m, int(round(scale_h * height / m)) * m),
            max(m, int(round(scale_w * width / m)) * m),
        )


def check_frames(frames: Any, what: str = "frames_rgb") -> NDArray[np.uint8]:
    """(N, H, W, 3) uint8 RGB (a single (H, W, 3) frame becomes N = 1)."""
    arr = np.asarray(frames)
    if arr.ndim == 3:
        arr = arr[None]
    if arr.ndim != 4 or arr.shape[-1] != 3 or arr.dtype != np.uint8 or 0 in arr.shape:
        raise ShapeError(
            f"{what}: expected uint8 RGB of shape (H, W, 3) or (N, H, W, 3), got "
            f"{arr.dtype} {arr.shape}"
        )
    return arr


def check_boxes(boxes: Any, n: int, height: int, width: int) -> NDArray[np.float64]:
    """(n, 4) boxes `x0, y0, x1, y1` in pixels, clipped to the frame, at least 1 px wide."""
    arr = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if arr.shape[0] != n or not np.all(np.isfinite(arr)):
        raise ShapeError(f"boxes_xyxy: expected {n} finite boxes (x0, y0, x1, y1), got {arr.shape}")
    x0 = np.clip(np.minimum(arr[:, 0], arr[:, 2]), 0, width - 1)
    y0 = np.clip(np.minimum(arr[:, 1], arr[:, 3]), 0, height - 1)
    x1 = np.clip(np.maximum(arr[:, 0], arr[:, 2]), x0 + 1, width)
    y1 = np.clip(np.maximum(arr[:, 1], arr[:, 3]), y0 + 1, height)
    return np.stack([x0, y0, x1, y1], axis=1)


def scale_intrinsics(K: NDArray[np.float64], sx: float, sy: float) -> NDArray[np.float64]:
    """K of an image resized by (sx, sy), pixel centres at integer coordinates (OpenCV)."""
    S = np.array([[sx, 0.0, 0.5 * (sx - 1.0)], [0.0, sy, 0.5 * (sy - 1.0)], [0.0, 0.0, 1.0]])
    return np.asarray(S @ K, dtype=np.float64)


def scale_pixels(xy: NDArray[Any], sx: float, sy: float) -> NDArray[np.float32]:
    """Pixel coordinates (x, y), centres at integers, of an image resized by (sx, sy)."""
    out = np.asarray(xy, dtype=np.float64).copy()
    out[..., 0] = (out[..., 0] + 0.5) * sx - 0.5
    out[..., 1] = (out[..., 1] + 0.5) * sy - 0.5
    return out.astype(np.float32)
