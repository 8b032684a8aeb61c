"""Model-based refinement of one tool's pose (4x4, base frame) about a first guess: against
the depth of the frame (projective ICP, `refine_depth`) or, without depth, against the image's
edges (`refine_edges`); both weigh in the tool's point tracks on their TCP-frame anchors and
take Gauss-Newton steps on SE(3) about the TCP."""

from __future__ import annotations

import cv2
import numpy as np

from tcidm_core.perception.depth.imaging import erode, sample_at
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.projection import projection_jacobian
from tcidm_core.perception.solve.rigid import apply, twist_jacobian
from tcidm_core.perception.tracking.tracker import ToolTracker


def refine_depth(
    tr: ToolTracker, T: np.ndarray, depth: np.ndarray, prior: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """Model-based refinement of `tr`'s tool at pose `T` against the depth (H, W m) of this
    frame (Gauss-Newton on SE(3)); sets `tr.support`, the share of the model's unoccluded pixels
    that the depth confirms.

    Residuals: point-to-plane distances between the measured surface and the tool model along
    camera rays (projective ICP: fixes depth and rotation), plus the 3D tracks against their
    anchors (they pin the sliding directions that a box-like model leaves free), plus a weak
    motion prior pulling towards `prior` (the predicted pose), which holds the directions that
    the visible part leaves free under occlusion. Linearised about the TCP so that rotation
    and translation stay decoupled. Returns the pose and the RMS point-to-plane residual (m).
    """
    s = tr.settings
    tr.support = 0.0
    ys, xs = _eroded_pixels(tr.model.mask(tr.camera, T), s.refine_margin_px * tr.scale)
    # Sample only pixels not plainly occluded: depth more than 2 cm in front of the model's
    # nearest point is an occluder (or invalid), and would waste the pixel budget.
    _, z_model = tr.camera.project(apply(T, tr.model.points_tcp))
    front = depth[ys, xs] > float(z_model.min()) - 0.02
    ys, xs = ys[front], xs[front]
    if ys.size < 30:
        return T, np.nan
    pick = tr.rng.choice(ys.size, min(s.refine_pixels, ys.size), replace=False)
    uv = np.column_stack([xs[pick], ys[pick]]).astype(np.float64)
    z = depth[ys[pick], xs[pick]].astype(np.float64)
    x_obs = tr.camera.to_base(tr.camera.backproject(uv, z))
    z_trk = sample_at(depth, tr.uv.astype(np.float64)) if tr.uv.size else np.zeros(0)
    trk = z_trk > 0
    x_trk = tr.camera.to_base(tr.camera.backproject(tr.uv[trk].astype(np.float64), z_trk[trk]))
    a_trk = tr.anchor[trk]
    rms = np.nan
    for it in range(s.refine_iterations):
        p_tcp, z_mod, hit, normals = tr.model.raycast(tr.camera, uv, T)
        gate = max(0.006, 0.02 * 0.6**it)  # coarse to fine: shed the table and held objects
        ok = hit & (z > 0) & (np.abs(z - z_mod) < gate)
        # Support: the share of the model's unoccluded pixels that the depth confirms (pixels
        # seen in front of the model are occluders, not evidence against the pose).
        seen = hit & (z > 0) & (z > z_mod - gate)
        tr.support = float(ok.sum() / max(1, seen.sum()))
        if ok.sum() < 20:
            return T, rms
        c = T[:3, 3]
        x_mod = apply(T, p_tcp[ok])
        n = normals[ok]
        r = np.sum(n * (x_obs[ok] - x_mod), axis=1)
        rms = float(np.sqrt(np.mean(r**2)))
        w = np.minimum(1.0, 0.003 / np.maximum(np.abs(r), 1e-9))
        J = np.column_stack([n, np.cross(x_mod - c, n)])
        A = J.T @ (J * w[:, None])
        b = J.T @ (w * r)
        if a_trk.shape[0]:
            d = apply(T, a_trk) - c
            e = x_trk - (d + c)
            wt = np.minimum(1.0, 0.004 / np.maximum(np.linalg.norm(e, axis=1), 1e-9))
            wt *= s.track_weight * ok.sum() / max(1, a_trk.shape[0]) / 3.0
            Jk = twist_jacobian(d)
            A += np.einsum("n,nij,nik->jk", wt, Jk, Jk)
            b += np.einsum("n,nij,ni->j", wt, Jk, e)
        if prior is not None:
            A, b = _add_prior(A, b, T, prior, s)
        T, converged = _gauss_newton_step(T, A, b)
        if converged:
            break
    return T, rms


def refine_edges(tr: ToolTracker, T: np.ndarray, gray: np.ndarray) -> tuple[np.ndarray, float]:
    """Model-based refinement of `tr`'s tool at pose `T` without depth: align the model's
    silhouette with the edges of the grey frame `gray`.

    Points just inside the projected silhouette are lifted onto the model (ray casting);
    Gauss-Newton moves the pose so that they project onto Canny edges (distance-transform
    residuals, robustly capped), together with the reprojection of the tracked points.
    Returns the pose and the RMS edge distance (px).
    """
    s = tr.settings
    x0, y0, x1, y1 = tr.roi(margin=30 * tr.scale)
    roi = gray[y0:y1, x0:x1]
    edges = cv2.Canny(cv2.GaussianBlur(roi, (3, 3), 0), 20, 60)
    dist = cv2.distanceTransform((edges == 0).astype(np.uint8), cv2.DIST_L2, 3)
    gy, gx = np.gradient(dist)
    cap = 6.0 * tr.scale
    rms = np.nan
    for _ in range(s.edge_iterations):
        mask = tr.model.mask(tr.camera, T).astype(np.uint8)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return T, rms
        c = np.vstack([cc.reshape(-1, 2) for cc in contours]).astype(np.float64)
        c = c[:: max(1, c.shape[0] // s.edge_points)]
        inner = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
        g = np.stack(np.gradient(inner)[::-1], axis=-1)  # (dx, dy) pointing inwards
        step = sample_at(g, c)
        step /= np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-9)
        p_tcp, _, hit, _ = tr.model.raycast(tr.camera, c + 1.5 * step, T)
        X = apply(T, p_tcp[hit])
        if X.shape[0] < 10:
            return T, rms
        A = np.zeros((6, 6))
        b = np.zeros(6)
        ctr = T[:3, 3]
        for pts, kind in ((X, "edge"), (apply(T, tr.anchor), "track")):
            if pts.shape[0] == 0:
                continue
            uv, Juv = projection_jacobian(tr.camera, pts, ctr)  # Juv: (n, 2, 6)
            if kind == "edge":
                local = uv - [x0, y0]
                inside = (
                    (local[:, 0] >= 0)
                    & (local[:, 0] < x1 - x0 - 1)
                    & (local[:, 1] >= 0)
                    & (local[:, 1] < y1 - y0 - 1)
                )
                r = np.where(inside, sample_at(dist, local), cap)
                grad = np.stack([sample_at(gx, local), sample_at(gy, local)], axis=1)
                w = np.where(inside & (r < cap), 1.0, 0.0)
                J = np.einsum("ni,nij->nj", grad, Juv)
                A += (J * w[:, None]).T @ J
                b -= (J * w[:, None]).T @ r
                rms = float(np.sqrt(np.mean(np.minimum(r, cap) ** 2)))
            else:
                e = (tr.uv - uv).reshape(-1)
                J = Juv.reshape(-1, 6)
                wt = s.track_weight * X.shape[0] / max(1, tr.anchor.shape[0])
                hub = np.minimum(1.0, 2.0 * tr.scale / np.maximum(np.abs(e), 1e-9))
                A += wt * (J * hub[:, None]).T @ J
                b += wt * (J * hub[:, None]).T @ e
        T, converged = _gauss_newton_step(T, A, b)
        if converged:
            break
    return T, rms


def _eroded_pixels(mask: np.ndarray, px: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the pixels of `mask` (H, W) bool eroded by `px` (read in its box)."""
    x, y, w, h = cv2.boundingRect(mask.view(np.uint8))
    if w == 0:
        return np.zeros(0, int), np.zeros(0, int)
    pad = int(np.ceil(px)) + 1  # erosion reads outside the box: keep the zeros around it there
    x0, y0 = max(0, x - pad), max(0, y - pad)
    ys, xs = np.nonzero(erode(mask[y0 : y + h + pad, x0 : x + w + pad], px))
    return ys + y0, xs + x0


def _add_prior(
    A: np.ndarray, b: np.ndarray, T: np.ndarray, prior: np.ndarray, s: PerceptionSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Add to the normal equations a Gaussian prior on the pose about `prior` (TCP position and
    base-frame rotation vector, standard deviations `s.prior_m`, `s.prior_rad`), scaled to the
    depth residuals' robust scale (3 mm)."""
    rvec, _ = cv2.Rodrigues(T[:3, :3] @ prior[:3, :3].T)
    dev = np.concatenate([T[:3, 3] - prior[:3, 3], rvec.ravel()])
    L = np.diag([(0.003 / s.prior_m) ** 2] * 3 + [(0.003 / s.prior_rad) ** 2] * 3)
    return A + L, b - L @ dev


def _gauss_newton_step(T: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """Solve the (lightly damped) normal equations A delta = b for delta = (v, w) about the TCP,
    clip it to 1 cm / 0.05 rad, and apply it. Returns the new pose and whether it converged."""
    A = A + 1e-6 * np.trace(A) * np.eye(6) + 1e-9 * np.eye(6)
    delta = np.linalg.solve(A, b)
    delta[:3] = np.clip(delta[:3], -0.01, 0.01)
    delta[3:] = np.clip(delta[3:], -0.05, 0.05)
    dR, _ = cv2.Rodrigues(delta[3:].reshape(3, 1))
    T = T.copy()
    T[:3, :3] = dR @ T[:3, :3]
    T[:3, 3] += delta[:3]
    return T, bool(np.linalg.norm(delta) < 1e-5)
