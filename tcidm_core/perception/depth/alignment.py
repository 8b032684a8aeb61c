"""Metric depth per frame from relative depth (the paper's scale/shift alignment) and per-frame
cameras from relative camera poses."""

from __future__ import annotations

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import ConfigError
from tcidm_core.perception.bundle import PlanBundle
from tcidm_core.perception.depth.imaging import sample_at
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.rigid import (
    fit_scale_shift,
)


def moving_cameras(
    camera: PinholeCamera, poses_rel: np.ndarray, scale: float
) -> list[PinholeCamera]:
    """Metric per-frame cameras from relative camera poses, as in the paper: scale the
    translations by the depth scale `scale`, then the rigid transform that maps pose 0 onto the
    known `T_base_camera`."""
    P = np.array(poses_rel, dtype=np.float64)
    P[:, :3, 3] *= scale
    align = camera.T_base_camera @ np.linalg.inv(P[0])
    return [PinholeCamera(camera.width, camera.height, camera.K, align @ Pt) for Pt in P]


def as_seen_by_first_camera(cameras: list[PinholeCamera], T_base_tcp: np.ndarray) -> np.ndarray:
    """(N, 4, 4) poses that frame 0's camera sees as frame t's camera sees `T_base_tcp[t]`:
    image-space consumers that take one camera (the aperture heads) then crop the right pixels."""
    T_base_cam0 = cameras[0].T_base_camera
    return np.stack(
        [T_base_cam0 @ cam.T_camera_base @ T for cam, T in zip(cameras, T_base_tcp, strict=True)]
    )


class DepthSource:
    """Metric depth per frame: frame 0 is given; later frames from aligned relative depth."""

    def __init__(self, bundle: PlanBundle, settings: PerceptionSettings) -> None:
        self.bundle = bundle
        self.settings = settings
        self.frame0_fit: tuple[float, float] | None = None
        self.sigma_rel = 0.0
        """The last `metric` depth's relative error (1 sigma) on the static background."""
        self.corr_px: float | None = None
        """The correlation length (px) of that error (None: not measured)."""
        self.frame_corr = 0.0
        """Frame-to-frame correlation of that error (`error_frame_correlation`), a running mean."""
        self._error_prev: np.ndarray | None = None
        self._corr_frames = 0
        mode = settings.depth_mode
        if mode == "auto":
            mode = "per_frame" if bundle.relative_depth is not None else "frame0"
        if mode == "per_frame" and bundle.relative_depth is None:
            raise ConfigError(
                "[perception].depth_mode = 'per_frame' needs a relative depth per frame (depth/*.npy) "
                "in the bundle; use 'frame0' or 'auto'"
            )
        self.per_frame = mode == "per_frame"
        h, w = bundle.depth0_m.shape
        rng = np.random.default_rng(settings.seed)
        self.sample_uv = np.column_stack([rng.uniform(0, w - 1, 4000), rng.uniform(0, h - 1, 4000)])

    def frame0_scale(self) -> float:
        """Scale of the relative depth against the metric frame 0 (1 without relative depth:
        relative camera poses are then taken as metric)."""
        if self.bundle.relative_depth is None or self.bundle.relative_kind == "disparity":
            return 1.0
        d0 = sample_at(self.bundle.depth0_m, self.sample_uv)
        rel0 = sample_at(self.bundle.relative_depth[0], self.sample_uv)
        return fit_scale_shift(rel0[d0 > 0], d0[d0 > 0])[0]

    def metric(
        self,
        t: int,
        gray_t: np.ndarray,
        gray_0: np.ndarray,
        moving: np.ndarray,
        focus_uv: np.ndarray | None = None,
    ) -> tuple[np.ndarray | None, tuple[float, float]]:
        """Metric depth of frame t (H, W) or None; static background pixels fix scale/shift.

        With `focus_uv` (px), the scale/shift are re-fitted on the background within a fifth of
        the image width of it (a video-depth model's error is smooth: locally it is mostly an
        affine error, which this removes). Sets `sigma_rel`: the aligned depth's relative error
        (1 sigma, robust) on the background it was fitted on."""
        self.sigma_rel, self.corr_px = 0.0, None
        if t == 0:
            return self.bundle.depth0_m, (1.0, 0.0)
        if not self.per_frame:
            return None, (np.nan, np.nan)
        assert self.bundle.relative_depth is not None
        rel = self.bundle.relative_depth[t]
        uv = self.sample_uv
        d0 = sample_at(self.bundle.depth0_m, uv)
        if self.settings.depth_fit == "frame0":
            if self.frame0_fit is None:
                keep = (d0 > 0) & ~sample_at(moving, uv)
                rel0 = sample_at(self.bundle.relative_depth[0], uv)
                self.frame0_fit = self._fit(rel0[keep], d0[keep])
            s, d = self.frame0_fit
            return self._apply(rel, s, d), (s, d)
        still = np.abs(sample_at(gray_t, uv).astype(int) - sample_at(gray_0, uv).astype(int)) < 4
        rel_t = sample_at(rel, uv)
        keep = (d0 > 0) & ~sample_at(moving, uv) & still & np.isfinite(rel_t) & (rel_t != 0)
        if focus_uv is not None:
            near = np.linalg.norm(uv - np.asarray(focus_uv, float), axis=1) < 0.2 * moving.shape[1]
            if np.count_nonzero(keep & near) >= 100:
                keep &= near
        s, d = self._fit(rel_t[keep], d0[keep])
        error = self._error(rel_t, s, d, d0, keep)
        finite = error[np.isfinite(error)]
        self.sigma_rel = robust_sigma(finite) if finite.size else 1.0
        if self._error_prev is None:  # frame 0's own error at the same samples, fitted alike
            rel_0 = sample_at(self.bundle.relative_depth[0], uv)
            keep_0 = keep & np.isfinite(rel_0) & (rel_0 != 0)
            if np.count_nonzero(keep_0) >= 50:
                s0, d0_shift = self._fit(rel_0[keep_0], d0[keep_0])
                self._error_prev = self._error(rel_0, s0, d0_shift, d0, keep_0)
        rho = error_frame_correlation(error, self._error_prev)
        if rho is not None:
            rate = FRAME_CORR_RATE if self._corr_frames else 1.0
            self.frame_corr += rate * (rho - self.frame_corr)
            self._corr_frames += 1
        self._error_prev = error
        metric = self._apply(rel, s, d)
        self.corr_px = error_correlation_px(metric, self.bundle.depth0_m, moving)
        return metric, (s, d)

    def _error(
        self, rel: np.ndarray, s: float, d: float, d0: np.ndarray, keep: np.ndarray
    ) -> np.ndarray:
        """Relative error of the aligned depth against frame 0's at the `keep` samples (NaN
        elsewhere)."""
        error = np.full(rel.shape[0], np.nan)
        z = self._apply(rel[keep], s, d).astype(np.float64)
        error[keep] = (z - d0[keep]) / d0[keep]
        return error

    def _fit(self, rel: np.ndarray, metric: np.ndarray) -> tuple[float, float]:
        if self.bundle.relative_kind == "disparity":
            return fit_scale_shift(rel, 1.0 / metric)
        return fit_scale_shift(rel, metric)

    def _apply(self, rel: np.ndarray, s: float, d: float) -> np.ndarray:
        """Metric depth (m) of relative depth `rel`; holes (0) and implausible values -> 0."""
        out = s * rel + d
        if self.bundle.relative_kind == "disparity":
            out = np.where(out > 1e-6, 1.0 / np.maximum(out, 1e-6), 0.0)
        out = np.where((rel != 0) & np.isfinite(out) & (out > 0), out, 0.0)
        return out.astype(np.float32)


def robust_sigma(x: np.ndarray) -> float:
    """Standard deviation of `x` from its median absolute deviation (a Gaussian's 1 sigma)."""
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


FRAME_CORR_RATE = 0.2
"""Weight of each frame's correlation in `DepthSource.frame_corr`'s running mean."""
FRAME_CORR_MAX = 0.95
"""Largest correlation taken (the depth then weighs 1/39 of a fresh measurement)."""


def error_frame_correlation(error: np.ndarray, previous: np.ndarray | None) -> float | None:
    """Correlation (0 .. `FRAME_CORR_MAX`) between two frames' relative depth errors at the same
    background samples (NaN: not background in that frame); samples beyond 3 robust sigmas in
    either frame (flying pixels) are left out; None when fewer than 50 samples remain. A
    video-depth model's error persists from frame to frame (the same scene, the same mistakes),
    so successive frames do not measure the arm independently."""
    if previous is None:
        return None
    both = np.isfinite(error) & np.isfinite(previous)
    for x in (error, previous):
        if both.sum() < 50:
            return None
        centre = np.median(x[both])
        spread = 3.0 * robust_sigma(x[both])
        both &= np.abs(np.nan_to_num(x - centre)) <= spread + 1e-12
    if both.sum() < 50:
        return None
    a, b = error[both] - error[both].mean(), previous[both] - previous[both].mean()
    denom = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
    if denom < 1e-18:
        return 0.0
    return float(np.clip(np.sum(a * b) / denom, 0.0, FRAME_CORR_MAX))


def error_correlation_px(
    metric_m: np.ndarray, depth0_m: np.ndarray, moving: np.ndarray, cell_px: int = 8
) -> float | None:
    """Correlation length (px) of the relative error of `metric_m` against the frame-0 depth on
    the background (valid in both, not `moving`): the lag at which the masked autocorrelation of
    the error (on a grid of `cell_px` cells, clipped at 3 robust sigmas so that flying pixels
    and holes do not pass for fine-grained error) falls below 1/e, the mean over x and y; None
    when too little background is seen."""
    h, w = depth0_m.shape
    gh, gw = h // cell_px, w // cell_px
    size = (gw, gh)
    z = cv2.resize(metric_m, size, interpolation=cv2.INTER_AREA).astype(np.float64)
    z0 = cv2.resize(depth0_m, size, interpolation=cv2.INTER_AREA).astype(np.float64)
    still = cv2.resize((~moving).astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0.99
    mask = still & (z > 0) & (z0 > 0)
    if mask.sum() < 50:
        return None
    e = np.where(mask, z / np.where(mask, z0, 1.0) - 1.0, 0.0)
    centre = float(np.median(e[mask]))
    spread = 3.0 * robust_sigma(e[mask]) + 1e-9
    e = np.where(mask, np.clip(e - centre, -spread, spread), 0.0)  # flying pixels, holes
    e = np.where(mask, e - e[mask].mean(), 0.0)
    m = mask.astype(np.float64)
    shape = (2 * gh, 2 * gw)
    fe, fm = np.fft.rfft2(e, shape), np.fft.rfft2(m, shape)
    num = np.fft.irfft2(fe * np.conj(fe), shape)
    den = np.fft.irfft2(fm * np.conj(fm), shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(den > 20, num / np.maximum(den, 1e-9), np.nan)
    if not np.isfinite(corr[0, 0]) or corr[0, 0] <= 0:
        return None
    corr /= corr[0, 0]
    lengths = []
    for profile in (corr[0, : gw // 2], corr[: gh // 2, 0]):
        below = np.flatnonzero(~(profile > np.exp(-1.0)))
        lengths.append(float(below[0]) if below.size else float(profile.size))
    return cell_px * float(np.mean(lengths))
