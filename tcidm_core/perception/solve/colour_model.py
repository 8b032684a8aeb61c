"""Colour histograms of a tool and its surroundings: the per-pixel foreground posterior that
region-based silhouette refinement (`silhouette.py`) aligns the model contour with."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tcidm_core.perception.depth.imaging import dilate

BINS = 16
"""Default histogram bins per RGB channel (16^3 colours)."""


def _colour_index(rgb: np.ndarray, bins: int) -> np.ndarray:
    """Histogram bin (H, W) int of every pixel of an RGB uint8 image, `bins` per channel."""
    q = (rgb.astype(np.int32) * bins) >> 8
    return (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]


@dataclass
class ColourModel:
    """Normalised colour histograms (bins^3,) of the tool (`fg`) and its surroundings (`bg`)."""

    fg: np.ndarray
    bg: np.ndarray

    @property
    def bins(self) -> int:
        """Histogram bins per RGB channel."""
        return int(round(self.fg.size ** (1 / 3)))

    @staticmethod
    def histogram(rgb: np.ndarray, mask: np.ndarray, bins: int = BINS) -> np.ndarray:
        """Normalised histogram (bins^3,) of the pixels of `rgb` (H, W, 3) in `mask` (H, W)."""
        h = np.bincount(_colour_index(rgb, bins)[mask], minlength=bins**3).astype(np.float64)
        return h / max(1.0, h.sum())

    @classmethod
    def histograms(
        cls, rgb: np.ndarray, mask: np.ndarray, band_px: float, bins: int = BINS
    ) -> tuple[np.ndarray, np.ndarray]:
        """Normalised histograms (bins^3,) of the pixels in `mask` (H, W) bool and of a `band_px`
        ring around it (only the box around the mask is read)."""
        r = max(1, int(round(band_px)))
        x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
        x0, y0 = max(0, x - r), max(0, y - r)
        rgb, mask = rgb[y0 : y + h + r, x0 : x + w + r], mask[y0 : y + h + r, x0 : x + w + r]
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        ring = cv2.dilate(mask.astype(np.uint8), kernel).astype(bool) & ~mask
        return cls.histogram(rgb, mask, bins), cls.histogram(rgb, ring, bins)

    @classmethod
    def from_mask(
        cls, rgb: np.ndarray, mask: np.ndarray, band_px: float, bins: int = BINS
    ) -> ColourModel:
        """Histograms of the pixels in `mask` (H, W) bool and of a `band_px` ring around it."""
        return cls(*cls.histograms(rgb, mask, band_px, bins))

    def blend(self, other: ColourModel, rate: float) -> None:
        """Blend in `other`'s histograms (exponential forgetting with `rate` in [0, 1])."""
        self.fg = (1.0 - rate) * self.fg + rate * other.fg
        self.bg = (1.0 - rate) * self.bg + rate * other.bg

    def update(self, rgb: np.ndarray, mask: np.ndarray, band_px: float, rate: float) -> None:
        """Blend in this frame's histograms of `mask` and its `band_px` ring."""
        self.blend(ColourModel.from_mask(rgb, mask, band_px, self.bins), rate)

    def with_surroundings(self, rgb: np.ndarray, mask: np.ndarray, band_px: float) -> ColourModel:
        """This model with its background histogram averaged with this frame's ring around
        `mask` (clear of it by `band_px` / 3): the background changes as the tool moves, and
        colours neither histogram knows would read as an even 0.5."""
        _, bg_now = self.histograms(rgb, dilate(mask, band_px / 3.0), band_px, self.bins)
        return ColourModel(self.fg, 0.5 * (self.bg + bg_now))

    def bin_image(self, rgb: np.ndarray) -> np.ndarray:
        """The histogram bin (H, W) int of every pixel of an RGB uint8 image."""
        return _colour_index(rgb, self.bins)

    def posterior(self, rgb: np.ndarray) -> np.ndarray:
        """P(tool | colour) per pixel (H, W) float32, equal priors, clipped to [0.01, 0.99]."""
        lut = (self.fg + 1e-6) / (self.fg + self.bg + 2e-6)
        return np.clip(lut[_colour_index(rgb, self.bins)], 0.01, 0.99).astype(np.float32)
