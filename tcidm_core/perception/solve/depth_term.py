"""Per-frame depth as a noisy measurement inside the arm's joint fit (not a pass/fail gate).

Relative depth from a video-depth model, once aligned to metres, errs in low spatial
frequencies (a few per cent over a tenth of the image), is blurred and wrong at silhouettes, and
the error level differs from clip to clip. So each sample of the arm's surface enters the joint
fit as a point-to-plane residual (m) along its surface normal,

    r_i = n_i . (X_obs(u_i) - X_model(u_i)),
    sigma_i^2 = (1 + rho) / (1 - rho) (N / M) (sigma_rel z_i)^2 + floor_m^2,

weighed by 1 / sigma_i^2 under a Huber loss (knee 2 sigma_i), where `sigma_rel` is the depth's
own relative error measured on the static background of that frame (`DepthSource`), N the
number of samples and M the number of independent patches they cover: that error is spatially
correlated (over `corr_px`, a tenth of the image by default, the shortest length a video-depth
model's smooth error fields have), so the N samples carry as much as M, while the floor (the
model's own inexactness) averages out. It is correlated in time as well (`rho`, its
frame-to-frame correlation on the background, `DepthSource.frame_corr`): the joint filter
combines many frames, and an error that persists with correlation rho from frame to frame
averages out as slowly as (1 + rho) / (1 - rho) times fewer independent frames would (an AR(1)
error). Exact depth then pins the arm to millimetres; depth a few per cent off, with errors that
persist, weighs little beside the silhouette (on 6 development scenes with 1 % correlated
relative depth, rho 0.8, it had pulled the arm fit 1-5 cm off). Samples the depth puts well in
front of the model (an occluder, a held object) are dropped.

Frames: points in the base frame (m); the camera is OpenCV optical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.perception.depth.imaging import erode


@dataclass(frozen=True)
class DepthMeasurement:
    """One frame's metric depth (H, W, m; 0 = invalid) and its 1-sigma relative error."""

    depth_m: np.ndarray
    sigma_rel: float
    floor_m: float = 0.002
    """Error floor (m) of even exact depth: the model's own geometry is not exact."""
    occluded_m: float = 0.03
    """Samples the depth puts this much (plus 3 sigma) in front of the model are dropped."""
    corr_px: float | None = None
    """Correlation length (px) of the depth's error (None: a tenth of the image width)."""
    frame_corr: float = 0.0
    """Frame-to-frame correlation (0 .. < 1) of the depth's error."""


@dataclass(frozen=True)
class DepthSamples:
    """Pixels (N, 2) px at which the arm's depth is read in one frame, and what they read."""

    uv: np.ndarray
    z_m: np.ndarray
    area_px: float
    """Pixels of the (eroded) mask they were drawn from."""


def sample_pixels(
    mask: np.ndarray,
    box: tuple[int, int, int, int],
    depth: DepthMeasurement,
    margin_px: float,
    count: int,
    rng: np.random.Generator,
) -> DepthSamples | None:
    """Up to `count` pixels of the model's mask (drawn in `box`), eroded by `margin_px` (learned
    depth is blurred at silhouettes), where the depth is valid; None when fewer than 30."""
    x0, y0, _, _ = box
    ys, xs = np.nonzero(erode(mask > 0, margin_px))
    if ys.size == 0:
        return None
    z = depth.depth_m[ys + y0, xs + x0].astype(np.float64)
    ok = np.flatnonzero(np.isfinite(z) & (z > 0))
    if ok.size < 30:
        return None
    pick = ok[rng.choice(ok.size, min(count, ok.size), replace=False)]
    uv = np.column_stack([xs[pick] + x0, ys[pick] + y0]).astype(np.float64)
    return DepthSamples(uv, z[pick], float(ok.size))


def normal_equations(
    camera: PinholeCamera,
    samples: DepthSamples,
    X_model: np.ndarray,
    normals: np.ndarray,
    hit: np.ndarray,
    jacobians: np.ndarray,
    depth: DepthMeasurement,
) -> tuple[np.ndarray, np.ndarray, int]:
    """(A, b, used) of the depth term for joint updates: A (n, n) m^-2 rad^-2 information,
    b (n,) m^-2 rad^-1; from the model's ray hits `X_model` (N, 3), `normals` (N, 3), `hit` (N,)
    and the hit points' Jacobians (N, 3, n) m/rad."""
    n_joints = jacobians.shape[2]
    view = camera.T_base_camera[:3, 2]
    z_model = (X_model - camera.T_base_camera[:3, 3]) @ view
    sigma_corr = depth.sigma_rel * samples.z_m
    front = samples.z_m < z_model - depth.occluded_m - 3.0 * (sigma_corr + depth.floor_m)
    ok = hit & ~front
    used = int(ok.sum())
    if used < 30:
        return np.zeros((n_joints, n_joints)), np.zeros(n_joints), 0
    X_obs = camera.to_base(camera.backproject(samples.uv[ok], samples.z_m[ok]))
    nrm = normals[ok]
    r = np.sum(nrm * (X_obs - X_model[ok]), axis=1)
    corr_px = depth.corr_px or 0.1 * camera.width
    patches = float(np.clip(samples.area_px / corr_px**2, 1.0, used))
    persists = (1.0 + depth.frame_corr) / (1.0 - depth.frame_corr)
    s = np.sqrt(persists * used / patches * sigma_corr[ok] ** 2 + depth.floor_m**2)
    knee = 2.0 * np.sqrt(sigma_corr[ok] ** 2 + depth.floor_m**2)
    w = np.minimum(1.0, knee / np.maximum(np.abs(r), 1e-12)) / s**2
    J = np.einsum("ni,nij->nj", nrm, jacobians[ok])
    return (J * w[:, None]).T @ J, (J * w[:, None]).T @ r, used
