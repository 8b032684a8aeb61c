"""A stand-in for a monocular video-depth model: affine-invariant depth or disparity whose errors
are smooth fields, blur and flying pixels at silhouettes, as learned depth errs.

Per frame t (of N), from the rendered metric z-depth D_t(p) (m, p a pixel; 0 = invalid):

    D'_t  = D_t where valid, else sky_m                       (sky: a large finite depth, m)
    x_t   = D'_t (kind "depth", m)   or   1 / D'_t (kind "disparity", 1/m)
    b_t   = G_blur * x_t                                      (Gaussian, sigma blur_px px)
    b_t(p) = lo_t(p) + a_t(p) (hi_t(p) - lo_t(p))  at flying pixels, a_t(p) ~ U(0, 1)
    e_t   = b_t (1 + S(p) + F_t(p)) (1 + noise n_t(p)),       n_t(p) ~ N(0, 1) white
    rel_t = s_t e_t + d_t,    then rel_t(p) = 0 in holes.

- Affine: base scale s0 ~ log-U(0.2, 5); shift d0 = s0 u (m) for "depth", u ~ U(-0.1, 0.5), and
  d0 = s0 ((u + 0.1) / 2 + drift) (1/m) for "disparity" (so rel > 0 up to the sky). Both drift
  over half a sine period: s_t = s0 (1 + drift sin(pi t / (N-1) + phi_s)),
  d_t = d0 + drift s0 sin(pi t / (N-1) + phi_d) (m or 1/m), and the scale flickers per frame:
  s_t *= 1 + flicker e_t, e_t ~ N(0, 1). A per-frame least-squares refit removes exactly these.
- Errors are multiplicative on depth for "depth" and on disparity for "disparity" (x above).
  S: static field, std `static_error`, correlation length `static_corr` (fraction of the image
  height), the same in every frame. F_t: per-frame field, std `frame_error`, correlation length
  `frame_corr` (fraction of the height), AR(1) in time: its white noise is
  W_t = rho W_{t-1} + sqrt(1 - rho^2) N_t (rho = `frame_rho`; 0 = independent per frame), so
  F_t drifts; corr(F_t, F_{t+k}) = rho^k. Both fields are filtered white noise
  (`correlated_field`): zero mean, exactly the given std per frame, autocorrelation e^-1 at the
  correlation length.
- Silhouettes: blur smears near and far across every edge. Flying pixels: a pixel whose
  (2 flying_px + 1)^2 window spans a depth jump of more than JUMP (5 %) of its nearest depth
  takes a value between the window's smallest (lo_t) and largest (hi_t) x, a_t drawn per frame.
- Holes (a sensor's, not a network's: off by default): a fraction `holes` of the pixels is 0
  (invalid) in each frame, the peaks of a field of correlation length HOLE_CORR_PX (blobs of a
  few px); elsewhere rel > 0 (for "depth": at depths above 0.15 m).
Output: float32 (H, W) per frame, unitless (affine in m, or in 1/m for "disparity").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import cv2
import numpy as np

from tcidm_core.errors import ConfigError
from tcidm_core.render.correlated_field import FieldGrid

RelativeKind = Literal["depth", "disparity"]
RELATIVE_KINDS = ("depth", "disparity")
JUMP = 0.05
"""A depth discontinuity: a window's depth range above this fraction of its nearest depth."""
HOLE_CORR_PX = 16.0
"""Correlation length (px) of the field whose top `holes` fraction makes the holes (its peaks:
blobs of a few px for holes of a few per mille)."""
_STATIC, _FRAME, _FLYING, _HOLES = 1, 2, 3, 4  # random stream tags

_RANGES: dict[str, tuple[float, float, str]] = {
    "flicker": (0.0, 0.2, "fraction"),
    "drift": (0.0, 0.5, "fraction"),
    "blur_px": (0.0, 20.0, "px"),
    "noise": (0.0, 0.2, "fraction"),
    "static_error": (0.0, 0.2, "fraction"),
    "static_corr": (0.01, 1.0, "of the image height"),
    "frame_error": (0.0, 0.2, "fraction"),
    "frame_corr": (0.002, 1.0, "of the image height"),
    "frame_rho": (0.0, 0.99, "per frame"),
    "flying_px": (0, 10, "px"),
    "holes": (0.0, 0.2, "fraction of the pixels"),
    "sky_m": (0.1, 1000.0, "m"),
}


@dataclass(frozen=True)
class DepthModel:
    """The knobs of the stand-in (module docstring); the defaults are the legacy flicker model."""

    kind: RelativeKind = "depth"
    flicker: float = 0.0
    drift: float = 0.03
    blur_px: float = 1.5
    noise: float = 0.002
    static_error: float = 0.0
    static_corr: float = 0.25
    frame_error: float = 0.0
    frame_corr: float = 0.05
    frame_rho: float = 0.9
    flying_px: int = 0
    holes: float = 0.0
    sky_m: float = 4.0

    def __post_init__(self) -> None:
        if self.kind not in RELATIVE_KINDS:
            raise ConfigError(
                f"relative depth kind {self.kind!r}: expected one of {RELATIVE_KINDS}"
            )
        for name, (lo, hi, unit) in _RANGES.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise ConfigError(f"{name} = {value!r}: expected {lo:g} to {hi:g} ({unit})")
        if not isinstance(self.flying_px, int):
            raise ConfigError(f"flying_px = {self.flying_px!r}: expected a whole number of px")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class RelativeDepth:
    """One realisation of the stand-in for a clip: the per-frame affine parameters
    (rel = scale * x + shift, x depth in m or disparity in 1/m) and the seeded error fields.
    `frame(k, depth_m)` is fastest called for k = 0, 1, 2, ... (the AR(1) field steps forward)."""

    scale: np.ndarray
    shift: np.ndarray
    model: DepthModel
    seed: int
    _static: np.ndarray | None = field(default=None, init=False, repr=False)
    _white: tuple[int, np.ndarray] | None = field(default=None, init=False, repr=False)

    @property
    def kind(self) -> RelativeKind:
        return self.model.kind

    @classmethod
    def draw(cls, rng: np.random.Generator, n_frames: int, model: DepthModel) -> RelativeDepth:
        """Draw the clip's affine parameters and the seed of its fields from `rng`."""
        s0 = float(np.exp(rng.uniform(np.log(0.2), np.log(5.0))))
        u0 = float(rng.uniform(-0.1, 0.5))
        d0 = s0 * (u0 if model.kind == "depth" else (u0 + 0.1) / 2.0 + model.drift)
        u = np.arange(n_frames) / max(n_frames - 1, 1)
        phase_s, phase_d = rng.uniform(0, 2 * np.pi, 2)
        scale = s0 * (1.0 + model.drift * np.sin(np.pi * u + phase_s))
        shift = d0 + model.drift * s0 * np.sin(np.pi * u + phase_d)
        scale *= 1.0 + model.flicker * rng.standard_normal(n_frames)
        return cls(scale, shift, model, int(rng.integers(2**31)))

    @classmethod
    def sample(
        cls,
        rng: np.random.Generator,
        n_frames: int,
        flicker: float,
        drift: float,
        blur_px: float,
        noise: float,
        far_m: float,
    ) -> RelativeDepth:
        """The legacy model: affine depth, per-frame scale flicker, blur, white noise; invalid
        pixels at `far_m`."""
        model = DepthModel(flicker=flicker, drift=drift, blur_px=blur_px, noise=noise, sky_m=far_m)
        return cls.draw(rng, n_frames, model)

    def frame(self, k: int, depth_m: np.ndarray) -> np.ndarray:
        """Relative depth (H x W float32) of frame `k` from its metric z-depth (m, 0 = invalid)."""
        m = self.model
        d = np.where(depth_m > 0, depth_m, m.sky_m).astype(np.float64)
        x = d if m.kind == "depth" else 1.0 / d
        b = x
        if m.blur_px > 0:
            b = np.asarray(cv2.GaussianBlur(x, (0, 0), sigmaX=m.blur_px, sigmaY=m.blur_px))
        if m.flying_px > 0:
            b = self._flying(k, d, b)
        fields = self.error_field(k, d.shape)
        if fields is not None:
            b = b * (1.0 + fields)
        if m.noise > 0:
            rng = np.random.default_rng([self.seed, k])
            b = b * (1.0 + m.noise * rng.standard_normal(b.shape))
        rel = self.scale[k] * b + self.shift[k]
        if m.holes > 0:
            rel[self.holes_mask(k, d.shape)] = 0.0
        return rel.astype(np.float32)

    def error_field(self, k: int, shape: tuple[int, int]) -> np.ndarray | None:
        """S + F_k (H, W): the multiplicative error of frame `k` (None without fields)."""
        m = self.model
        out: np.ndarray | None = None
        if m.static_error > 0:
            out = m.static_error * self.static_field(shape)
        if m.frame_error > 0:
            f = m.frame_error * self.frame_field(k, shape)
            out = f if out is None else out + f
        return out

    def static_field(self, shape: tuple[int, int]) -> np.ndarray:
        """S / static_error: the unit-std static field, the same in every frame."""
        if self._static is None or self._static.shape != shape:
            grid = FieldGrid(shape, self.model.static_corr * shape[0])
            self._static = grid.smooth(grid.white(np.random.default_rng([self.seed, _STATIC])))
        return self._static

    def frame_field(self, k: int, shape: tuple[int, int]) -> np.ndarray:
        """F_k / frame_error: the unit-std per-frame field of frame `k` (AR(1) over frames)."""
        grid = FieldGrid(shape, self.model.frame_corr * shape[0])
        rho = self.model.frame_rho
        if self._white is None or self._white[0] > k or self._white[1].shape != grid.grid_shape:
            self._white = (0, grid.white(np.random.default_rng([self.seed, _FRAME, 0])))
        t, w = self._white
        while t < k:
            t += 1
            fresh = grid.white(np.random.default_rng([self.seed, _FRAME, t]))
            w = rho * w + np.sqrt(1.0 - rho * rho) * fresh
        self._white = (t, w)
        return grid.smooth(w)

    def holes_mask(self, k: int, shape: tuple[int, int]) -> np.ndarray:
        """(H, W) bool: the holes of frame `k`, a fraction `holes` of the pixels."""
        grid = FieldGrid(shape, HOLE_CORR_PX)
        f = grid.smooth(grid.white(np.random.default_rng([self.seed, _HOLES, k])))
        n = int(round(self.model.holes * f.size))
        mask = np.zeros(f.size, dtype=bool)
        if n > 0:
            mask[np.argpartition(f.ravel(), f.size - n)[f.size - n :]] = True
        return mask.reshape(shape)

    def flying_mask(self, depth_m: np.ndarray) -> np.ndarray:
        """(H, W) bool: pixels within `flying_px` of a depth jump (depth_m with sky filled)."""
        return self._window(depth_m)[0]

    def _window(self, depth_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Jump mask, nearest and farthest depth (m) of each pixel's (2 flying_px + 1)^2 window."""
        r = self.model.flying_px
        kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
        near = cv2.erode(depth_m, kernel)
        far = cv2.dilate(depth_m, kernel)
        return np.asarray(far - near > JUMP * near), near, far

    def _flying(self, k: int, d: np.ndarray, b: np.ndarray) -> np.ndarray:
        band, near, far = self._window(d)
        if not band.any():
            return b
        near, far = near[band], far[band]
        lo, hi = (near, far) if self.model.kind == "depth" else (1.0 / far, 1.0 / near)
        a = np.random.default_rng([self.seed, _FLYING, k]).uniform(0.0, 1.0, lo.size)
        out = b.copy()
        out[band] = lo + a * (hi - lo)
        return out
