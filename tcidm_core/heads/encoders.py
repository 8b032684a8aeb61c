"""Frozen image encoders for the effector heads: tool crops (N, S, S, 3) uint8 -> (N, D) float32.

- `hog` (embedded default): histograms of oriented gradients (Dalal-Triggs: 8 px cells, 2x2-cell
  blocks, 9 unsigned bins, L2-Hys) over the aligned crop, batched in numpy (OpenCV 5 moved its
  HOGDescriptor to the contrib modules). It needs no weights, so it runs offline on any CPU at
  thousands of crops per second, and it describes what the aperture is: where the finger edges
  are and which way they run. Block normalisation makes it robust to each scene's lighting.
- `dinov3`: pooled DINOv3 features from a user-supplied local checkpoint (the paper's choice).
"""

from __future__ import annotations

from typing import Any, Protocol

import cv2
import numpy as np

from tcidm_core.errors import ConfigError

ENCODERS = ("hog", "dinov3")


class Encoder(Protocol):
    name: str
    dim: int

    def encode(self, crops_rgb: np.ndarray) -> np.ndarray: ...


class HogEncoder:
    """HOG of the grey crop: 8 px cells, blocks of 2 x 2 cells at a 1-cell stride, 9 bins."""

    name = "hog"
    cell_px = 8
    bins = 9
    batch = 1024
    """Crops encoded at once (about 0.3 GB of working memory for 64 px crops), as the DINOv3
    adapter batches its forward passes."""

    def __init__(self, size_px: int = 64) -> None:
        if size_px % 16:
            raise ConfigError(f"hog encoder: crop size {size_px} px must be a multiple of 16")
        self.size_px = size_px
        cells = size_px // self.cell_px
        self.dim = (cells - 1) ** 2 * 4 * self.bins

    def encode(self, crops_rgb: np.ndarray) -> np.ndarray:
        s = self.size_px
        if crops_rgb.ndim != 4 or crops_rgb.shape[1:] != (s, s, 3):
            raise ConfigError(f"hog encoder: crops must be (N, {s}, {s}, 3), got {crops_rgb.shape}")
        if crops_rgb.shape[0] <= self.batch:
            return self._encode(crops_rgb)
        return np.concatenate(
            [
                self._encode(crops_rgb[i : i + self.batch])
                for i in range(0, crops_rgb.shape[0], self.batch)
            ]
        )

    def _encode(self, crops_rgb: np.ndarray) -> np.ndarray:
        n, s = crops_rgb.shape[0], self.size_px
        gray = crops_rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
        gx = np.zeros_like(gray)
        gy = np.zeros_like(gray)
        gx[:, :, 1:-1] = gray[:, :, 2:] - gray[:, :, :-2]
        gy[:, 1:-1, :] = gray[:, 2:, :] - gray[:, :-2, :]
        mag, ang = cv2.cartToPolar(gx.reshape(n * s, s), gy.reshape(n * s, s))
        # Linear vote into the two nearest orientation bins (centres at (b + 0.5) * pi / bins).
        pos = (ang.reshape(-1) % np.pi) * (self.bins / np.pi) - 0.5
        lo = np.floor(pos)
        frac = (pos - lo).astype(np.float32)
        lo = lo.astype(np.int64) % self.bins
        c, k = s // self.cell_px, self.cell_px
        rows, cols = np.divmod(np.arange(s * s), s)
        cell = np.tile((rows // k) * c + cols // k, n) + np.repeat(np.arange(n) * c * c, s * s)
        base = cell * self.bins
        m = mag.reshape(-1)
        size = n * c * c * self.bins
        hist = np.bincount(base + lo, m * (1 - frac), size)
        hist += np.bincount(base + (lo + 1) % self.bins, m * frac, size)
        cells = hist.reshape(n, c, c, self.bins).astype(np.float32)
        blocks = np.concatenate(
            [cells[:, :-1, :-1], cells[:, 1:, :-1], cells[:, :-1, 1:], cells[:, 1:, 1:]], axis=3
        ).reshape(n, (c - 1) ** 2, 4 * self.bins)
        # L2-Hys: normalise, clip at 0.2, normalise again.
        blocks = blocks / np.sqrt((blocks**2).sum(axis=2, keepdims=True) + 1e-6)
        blocks = np.minimum(blocks, 0.2)
        blocks = blocks / np.sqrt((blocks**2).sum(axis=2, keepdims=True) + 1e-6)
        return blocks.reshape(n, self.dim).astype(np.float32)


class Dinov3Encoder:
    """CLS + mean-patch DINOv3 features of each crop (local checkpoint, no hub)."""

    name = "dinov3"

    def __init__(self, checkpoint_dir: str, device: str = "cpu") -> None:
        from tcidm_core.perception.adapters.dinov3 import Dinov3Features

        self._features = Dinov3Features(checkpoint_dir, device=device, pooling="cls+mean")
        self.dim = int(self._features.dim)

    def encode(self, crops_rgb: np.ndarray) -> np.ndarray:
        return self._features.features(crops_rgb)


def create_encoder(name: str, size_px: int, options: dict[str, Any] | None = None) -> Encoder:
    """The encoder `name` (`hog` or `dinov3`; dinov3 needs `checkpoint`)."""
    options = options or {}
    if name == "hog":
        return HogEncoder(size_px)
    if name == "dinov3":
        checkpoint = options.get("checkpoint")
        if not checkpoint:
            raise ConfigError(
                "[effector].checkpoint: the dinov3 encoder needs a local DINOv3 checkpoint folder"
            )
        return Dinov3Encoder(str(checkpoint), device=str(options.get("device", "cpu")))
    raise ConfigError(f"[effector].encoder: {name!r} is not an encoder; valid: {list(ENCODERS)}")
