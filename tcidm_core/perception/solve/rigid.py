"""Rigid motion from point correspondences: Kabsch, RANSAC Kabsch, the paper's rigid top-K filter,
and scale/shift depth alignment."""

from __future__ import annotations

import numpy as np

from tcidm_core.errors import DepthError


def kabsch(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """T (4x4) minimising sum w_i |R src_i + p - dst_i|^2 (src, dst: (N, 3), N >= 3)."""
    w = np.ones(src.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    mu_s, mu_d = w @ src, w @ dst
    H = (src - mu_s).T @ ((dst - mu_d) * w[:, None])
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = mu_d - R @ mu_s
    return T


def apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def twist_jacobian(d: np.ndarray) -> np.ndarray:
    """(N, 3, 6) Jacobian [I, -[d]x] of points X = centre + d (N, 3) under a twist (v, w) about the
    centre: X' = X + v + w x d."""
    J = np.zeros((d.shape[0], 3, 6))
    J[:, [0, 1, 2], [0, 1, 2]] = 1.0
    J[:, 0, 4], J[:, 0, 5] = d[:, 2], -d[:, 1]
    J[:, 1, 3], J[:, 1, 5] = -d[:, 2], d[:, 0]
    J[:, 2, 3], J[:, 2, 4] = d[:, 1], -d[:, 0]
    return J


def ransac_kabsch(
    src: np.ndarray,
    dst: np.ndarray,
    threshold_m: float,
    rng: np.random.Generator,
    iterations: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """Robust rigid fit: RANSAC over minimal triples, then Kabsch on the inliers (refined twice).

    Returns T and the inlier mask. Points that move relative to the rest (fingers against the
    palm, tracks that slid onto the background) are rejected as outliers.
    """
    n = src.shape[0]
    if n < 3:
        raise ValueError("ransac_kabsch needs at least 3 correspondences")
    best = np.zeros(n, dtype=bool)
    for _ in range(iterations):
        idx = rng.choice(n, 3, replace=False)
        T = kabsch(src[idx], dst[idx])
        inl = np.linalg.norm(apply(T, src) - dst, axis=1) < threshold_m
        if inl.sum() > best.sum():
            best = inl
            if best.mean() > 0.8:  # a clear consensus: more samples will not beat it
                break
    if best.sum() < 3:
        best = np.ones(n, dtype=bool)
    T = kabsch(src[best], dst[best])
    for _ in range(2):
        inl = np.linalg.norm(apply(T, src) - dst, axis=1) < threshold_m
        if inl.sum() < 3:
            break
        best = inl
        T = kabsch(src[best], dst[best])
    return T, best


def rigid_top_k(prev: np.ndarray, curr: np.ndarray, k: int) -> np.ndarray:
    """Indices of the `k` tracks most consistent with a rigid motion between two frames.

    The paper's Select_rigid: a track's inconsistency is the median change, between the frames,
    of its distances to all other tracks (a rigid motion preserves every pairwise distance).
    """
    d_prev = np.linalg.norm(prev[:, None] - prev[None], axis=2)
    d_curr = np.linalg.norm(curr[:, None] - curr[None], axis=2)
    score = np.median(np.abs(d_curr - d_prev), axis=1)
    return np.argsort(score)[: min(k, prev.shape[0])]


MIN_ALIGNMENT_PIXELS = 10
"""Fewest pixel pairs (relative, metric) an affine depth alignment is fitted on."""


def fit_scale_shift(
    relative: np.ndarray, metric: np.ndarray, trim: float = 0.2, iterations: int = 3
) -> tuple[float, float]:
    """(s, d) minimising sum |s * relative + d - metric|^2 (the paper's alignment), trimmed.

    After each least-squares fit the `trim` fraction of largest residuals is dropped and the fit
    redone, so that moving pixels and depth-edge smear do not bias the result.
    """
    x = np.asarray(relative, dtype=np.float64).ravel()
    y = np.asarray(metric, dtype=np.float64).ravel()
    if x.shape[0] < MIN_ALIGNMENT_PIXELS:
        raise DepthError(
            f"relative depth: {x.shape[0]} pixels valid in both it and the metric depth; "
            f"expected at least {MIN_ALIGNMENT_PIXELS} to fit its scale and shift"
        )
    keep = np.ones(x.shape[0], dtype=bool)
    s, d = 1.0, 0.0
    for _ in range(iterations):
        A = np.column_stack([x[keep], np.ones(int(keep.sum()))])
        (s, d), *_ = np.linalg.lstsq(A, y[keep], rcond=None)
        res = np.abs(s * x + d - y)
        keep = res <= np.quantile(res, 1.0 - trim)
    return float(s), float(d)
