"""Local colour histograms: per body of a model, the colours just inside its contour against the
colours just outside it (temporally consistent local histograms, as in RBOT, Tjaden et al. 2018).

One global pair of histograms mixes the white arm with the dark gripper: the gripper's dark shades
are a small share of all the robot's colours and lose against a dark floor elsewhere in the
image. A body's own pair, learnt along that body's correspondence lines at the fitted pose,
weighs the gripper's shades against the floor next to the gripper only. Each body's pair is read
blended with the global one (`global_weight`), so that a body seen little falls back on it.
"""

from __future__ import annotations

import numpy as np

from tcidm_core.perception.solve.colour_model import ColourModel


def bilinear_corners(pos: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The 4 pixels (..., 4, 2: x, y int, clipped to the image) around sub-pixel positions
    (..., 2) px and their bilinear weights (..., 4)."""
    h, w = shape
    p = np.clip(pos, 0.0, [w - 1.0, h - 1.0])
    base = np.minimum(np.floor(p), [w - 2.0, h - 2.0]).astype(np.int64)
    f = p - base
    corners = base[..., None, :] + np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    fx, fy = f[..., 0:1], f[..., 1:2]
    weights = np.concatenate([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=-1)
    return corners, weights


class LocalColours:
    """Normalised colour histograms (bins^3 each) inside and outside the contour of each slot
    (an int key: one body's outer contour, say), learnt from line samples up to `reach_px` from
    the contour; a slot's histograms exist once it has been seen.

    A histogram h is stored as (raw, c) with h = c raw, so that forgetting (h <- (1 - r) h +
    r new) touches only the bins of the new samples: c <- (1 - r) c, raw += r new / c."""

    def __init__(self, bins: int, reach_px: float) -> None:
        self.bins = bins
        self.reach_px = reach_px
        self._hists: tuple[dict[int, list], dict[int, list]] = ({}, {})
        """Inside and outside: slot -> [raw (bins^3,) float32, c]."""

    def histogram(self, slot: int, inside: bool) -> np.ndarray | None:
        """A slot's normalised histogram (bins^3,) inside or outside its contour; None unseen."""
        entry = self._hists[0 if inside else 1].get(slot)
        return None if entry is None else entry[0] * np.float32(entry[1])

    def learn(
        self,
        bin_image: np.ndarray,
        pos: np.ndarray,
        model: np.ndarray,
        slot: np.ndarray,
        k_px: np.ndarray,
        rate: float,
    ) -> None:
        """Blend in the colours (bin image H x W, `ColourModel.bin_image`) at line samples `pos`
        (N, K, 2) px, at offsets `k_px` (K,) along the outward normal from the contour, of lines
        in slots `slot` (N,): inside where the model's own mask reads `model` (N, K) > 0.5,
        outside where it reads < 0.5, both beyond 1 px and within `reach_px`. A slot's first
        view is taken whole."""
        px = np.rint(np.clip(pos, 0, [bin_image.shape[1] - 1, bin_image.shape[0] - 1]))
        idx = bin_image[px[..., 1].astype(np.int64), px[..., 0].astype(np.int64)]
        near = (np.abs(k_px) > 1.0) & (np.abs(k_px) <= self.reach_px)
        sides = ((model > 0.5) & (k_px < 0) & near, (model < 0.5) & (k_px > 0) & near)
        for hists, take in zip(self._hists, sides):
            for s in np.unique(slot).tolist():
                values = idx[(slot == s)[:, None] & take]
                if values.size < 10:
                    continue
                entry = hists.get(s)
                if entry is None:
                    entry = hists[s] = [np.zeros(self.bins**3, np.float32), 1.0]
                    r = 1.0
                else:
                    r = rate
                    entry[1] *= 1.0 - r
                if entry[1] < 1e-20:  # fold c back into raw before float32 overflows
                    entry[0] *= np.float32(entry[1])
                    entry[1] = 1.0
                np.add.at(entry[0], values, np.float32(r / entry[1] / values.size))

    def posterior(
        self,
        bin_image: np.ndarray,
        pos: np.ndarray,
        slot: np.ndarray,
        colours: ColourModel | None,
        global_weight: float,
    ) -> np.ndarray:
        """P(inside | colour) (N, K) at line samples `pos` (N, K, 2) px of lines in slots
        `slot` (N,), bilinear between pixels: each slot's histograms blended with the global
        `colours` (weight `global_weight`), which also stand in for a side not yet seen (None:
        no global model; an unseen side reads 0.5). Clipped to [0.01, 0.99]."""
        corners, weights = bilinear_corners(pos, bin_image.shape)
        idx = bin_image[corners[..., 1], corners[..., 0]]  # (N, K, 4)
        P = np.full(idx.shape, 0.5)
        for s in np.unique(slot).tolist():
            rows = slot == s
            i = idx[rows]
            g_fg = colours.fg[i] if colours is not None else np.zeros(i.shape)
            g_bg = colours.bg[i] if colours is not None else np.zeros(i.shape)
            inside, outside = self._hists[0].get(s), self._hists[1].get(s)
            fg = g_fg if inside is None else inside[0][i] * inside[1]
            bg = g_bg if outside is None else outside[0][i] * outside[1]
            w = global_weight if colours is not None else 0.0
            P[rows] = (fg + w * g_fg + 1e-6) / (fg + bg + w * (g_fg + g_bg) + 2e-6)
        return np.clip((P * weights).sum(-1), 0.01, 0.99)
