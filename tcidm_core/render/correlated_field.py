"""Spatially correlated Gaussian fields (filtered white noise) and their measured correlation.

A field of correlation length L (px) is white noise N(0, 1) on a coarse grid of `cell` px,
Gaussian-blurred there with sigma L / (2 cell) cells, resized bilinearly to the image and
normalised to zero mean and unit std over the image. Gaussian-filtered white noise has the
autocorrelation C(r) = exp(-r^2 / (4 sigma^2)), so C(L) = e^-1: the correlation length is the lag
(px) at which the normalised autocorrelation falls to e^-1 (`correlation_length_px` measures it).
The grid keeps the blur at about 4 cells, so a field of a quarter of the image costs about as
little as one of a few pixels, and a margin of 3 sigma avoids border effects of the blur.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

CELLS_PER_SIGMA = 4.0
"""Blur sigma on the coarse grid (cells): cell = L / (2 * 4), at least 1 px."""


@dataclass(frozen=True)
class FieldGrid:
    """The coarse grid of white noise behind fields of correlation length `corr_px` on an
    image of `shape` (H, W) px."""

    shape: tuple[int, int]
    corr_px: float

    @property
    def cell_px(self) -> int:
        return max(1, int(self.corr_px / (2.0 * CELLS_PER_SIGMA)))

    @property
    def sigma_cells(self) -> float:
        return self.corr_px / (2.0 * self.cell_px)

    @property
    def margin_cells(self) -> int:
        return int(np.ceil(3.0 * self.sigma_cells))

    @property
    def grid_shape(self) -> tuple[int, int]:
        c, m = self.cell_px, self.margin_cells
        return (-(-self.shape[0] // c) + 2 * m, -(-self.shape[1] // c) + 2 * m)

    def white(self, rng: np.random.Generator) -> np.ndarray:
        """White noise N(0, 1) on the grid."""
        return rng.standard_normal(self.grid_shape)

    def smooth(self, white: np.ndarray) -> np.ndarray:
        """The (H, W) float64 field of `white` (grid noise): zero mean, unit std over the image."""
        s = self.sigma_cells
        g = cv2.GaussianBlur(white, (0, 0), sigmaX=s, sigmaY=s, borderType=cv2.BORDER_REFLECT)
        c, m = self.cell_px, self.margin_cells
        gh, gw = g.shape
        up = cv2.resize(g, (gw * c, gh * c), interpolation=cv2.INTER_LINEAR) if c > 1 else g
        h, w = self.shape
        f = up[m * c : m * c + h, m * c : m * c + w].astype(np.float64)
        f -= f.mean()
        std = float(f.std())
        return f / std if std > 0 else f


def correlated_field(
    rng: np.random.Generator, shape: tuple[int, int], corr_px: float, std: float
) -> np.ndarray:
    """An (H, W) float64 field of correlation length `corr_px` (px) with exactly std `std`."""
    grid = FieldGrid(shape, corr_px)
    return std * grid.smooth(grid.white(rng))


def autocorrelation(field: np.ndarray, max_lag_px: int, axis: int = 1) -> np.ndarray:
    """Normalised autocorrelation C(r), r = 0..max_lag_px px, of `field` along `axis`
    (1 = image x, 0 = image y), each lag over its overlapping pixels."""
    f = np.moveaxis(np.asarray(field, dtype=np.float64), axis, -1)
    f = f - f.mean()
    var = float(np.mean(f * f))
    n = f.shape[-1]
    lags = range(min(max_lag_px, n - 1) + 1)
    return np.array([float(np.mean(f[..., : n - r] * f[..., r:])) / var for r in lags])


def correlation_length_px(field: np.ndarray, axis: int = 1) -> float:
    """The lag (px) where the autocorrelation of `field` along `axis` first falls to e^-1
    (linear between lags); inf if it never does within the image."""
    f = np.moveaxis(np.asarray(field, dtype=np.float64), axis, -1)
    f = f - f.mean()
    var = float(np.mean(f * f))
    n = f.shape[-1]
    target = float(np.exp(-1.0))
    prev = 1.0
    for r in range(1, n):
        c = float(np.mean(f[..., : n - r] * f[..., r:])) / var
        if c <= target:
            return r - 1 + (prev - target) / (prev - c)
        prev = c
    return float("inf")
