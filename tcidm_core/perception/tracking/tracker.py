"""Tracking one tool through a plan video: LK tracks, robust rigid solve, model-based refinement
against depth or image edges, and the articulated effector fit."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import ToolNotVisibleError
from tcidm_core.perception.depth.imaging import dilate, erode, sample_at
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.projection import projection_jacobian
from tcidm_core.perception.solve.rigid import (
    apply,
    ransac_kabsch,
    twist_jacobian,
)
from tcidm_core.perception.solve.tool_model import ToolModel


@dataclass
class ToolTrace:
    """Diagnostics of one tool for the overlay and the report."""

    tracks_uv: list[np.ndarray] = field(default_factory=list)
    n_tracks: list[int] = field(default_factory=list)
    n_inliers: list[int] = field(default_factory=list)
    depth_scale_shift: list[tuple[float, float]] = field(default_factory=list)


class ToolTracker:
    """Tracks one tool through the video."""

    def __init__(
        self,
        tool: str,
        models: list[ToolModel],
        camera: PinholeCamera,
        T0: np.ndarray,
        depth0: np.ndarray,
        settings: PerceptionSettings,
        aperture0_m: float | None = None,
    ) -> None:
        self.tool = tool
        self.models = models
        self.level = len(models) - 1
        if aperture0_m is not None and models[0].aperture_m is not None:
            self.level = int(
                np.argmin([abs(float(m.aperture_m or 0) - aperture0_m) for m in models])
            )
        self.aperture_m: list[float] = []
        self.opening_fit_m: float | None = None
        self.finger_samples = moving_part_samples(models, self.rng_init(settings.seed))
        self.camera = camera
        self.settings = settings
        self.scale = camera.width / 640.0
        self.rng = np.random.default_rng(settings.seed)
        self.T = T0.copy()
        self.trace = ToolTrace()
        mask = self.visible_mask(T0, depth0)
        if mask.sum() < 20:
            uv, z = camera.project(T0[:3, 3][None])
            raise ToolNotVisibleError(
                f"tool {tool!r} is not visible in frame 0: its TCP projects to pixel "
                f"({uv[0, 0]:.0f}, {uv[0, 1]:.0f}) at depth {z[0]:.2f} m in a "
                f"{camera.width}x{camera.height} image, with {int(mask.sum())} visible tool pixels"
            )
        self.uv = np.zeros((0, 2), np.float32)
        self.mask0: np.ndarray | None = None
        self.support = 0.0
        self.support_ref: float | None = None
        """Running level (EMA) of the confirmed poses' support; None before the first."""
        self.unconfirmed = 0
        self.anchor = np.zeros((0, 3))
        self.T_prev: np.ndarray | None = None

    @staticmethod
    def rng_init(seed: int) -> np.random.Generator:
        return np.random.default_rng(seed + 1)

    @property
    def model(self) -> ToolModel:
        return self.models[self.level]

    def roi(self, margin: float) -> tuple[int, int, int, int]:
        """Pixel box (x0, y0, x1, y1) around the tool at its current pose, grown by `margin`."""
        uv, _ = self.camera.project(apply(self.T, self.model.points_tcp))
        x0, y0 = np.floor(uv.min(axis=0) - margin).astype(int)
        x1, y1 = np.ceil(uv.max(axis=0) + margin).astype(int)
        w, h = self.camera.width, self.camera.height
        return max(0, x0), max(0, y0), min(w, max(1, x1)), min(h, max(1, y1))

    def choose_level(self, T: np.ndarray, depth: np.ndarray) -> bool:
        """Pick the effector opening whose model explains the measured depth best.

        Pixels: where any level's moving parts (fingers) project. Each level costs, per pixel,
        min(|z_model - z|, tau) where it covers the pixel, and tau where it does not although
        another level explains the pixel within tau. On a tie (the fingers hidden) the level
        stays. Returns True if the level changed.
        """
        if self.finger_samples.shape[0] == 0:
            return False
        tau = 0.01
        uv, _ = self.camera.project(apply(T, self.finger_samples))
        inside = (
            (uv[:, 0] >= 0)
            & (uv[:, 0] < self.camera.width - 1)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] < self.camera.height - 1)
        )
        px = np.round(uv[inside]).astype(np.int64)
        key = np.unique(px[:, 1] * self.camera.width + px[:, 0])
        uv = np.column_stack([key % self.camera.width, key // self.camera.width]).astype(float)
        if uv.shape[0] < 10:
            return False
        z = sample_at(depth, uv)
        err = np.full((len(self.models), uv.shape[0]), np.inf)
        # Levels beyond +-2 cannot win (one level per frame) nor enter the sub-level parabola.
        for row in range(max(0, self.level - 2), min(len(self.models), self.level + 3)):
            _, z_mod, hit, _ = self.models[row].raycast(self.camera, uv, T)
            err[row, hit] = np.abs(z_mod[hit] - z[hit])
        explained = (err < tau).any(axis=0)
        cost = np.where(np.isfinite(err), np.minimum(err, tau), np.where(explained, tau, 0.0))
        total = cost.sum(axis=1)
        # Fingers move at most ~150 mm/s (2F-85): one level (~11 mm) per frame at 30 fps.
        near = [
            i for i in (self.level, self.level - 1, self.level + 1) if 0 <= i < len(self.models)
        ]
        best = min(near, key=lambda i: total[i])
        changed = best != self.level
        self.level = best
        self.opening_fit_m = self._sub_level(total, best)
        return changed

    def _sub_level(self, total: np.ndarray, best: int) -> float | None:
        """Opening (m) at the vertex of the parabola through the costs of the best level and its
        neighbours (within half a level of the best), or the best level's at the ends."""
        a = [m.aperture_m for m in self.models]
        if a[best] is None:
            return None
        if not 0 < best < len(a) - 1:
            return float(a[best])  # type: ignore[arg-type]
        c_m, c_0, c_p = total[best - 1], total[best], total[best + 1]
        curve = c_m - 2.0 * c_0 + c_p
        delta = float(np.clip(0.5 * (c_m - c_p) / curve, -0.5, 0.5)) if curve > 0 else 0.0
        lo, mid, hi = (float(a[i]) for i in (best - 1, best, best + 1))  # type: ignore[arg-type]
        return mid + delta * ((hi - mid) if delta > 0 else (mid - lo))

    @property
    def opening_m(self) -> float:
        """The effector opening the model fit currently sees (m); NaN for a rigid tool."""
        if self.opening_fit_m is not None:
            return self.opening_fit_m
        return float(self.model.aperture_m) if self.model.aperture_m is not None else np.nan

    # -------------------------------------------------------------------- masks and seeding
    def visible_mask(self, T: np.ndarray, depth: np.ndarray | None) -> np.ndarray:
        """Model silhouette at pose T, minus pixels where measured depth shows an occluder."""
        return self._visibility(T, depth)[0]

    def _visibility(self, T: np.ndarray, depth: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(visible, occluder) pixel masks of the model at pose T. Not visible: the measured depth
        lies more than 15 mm in front of the model's surface (an occluder, a held object or
        another part of the tool); occluder: more than 2 cm in front of the whole tool."""
        mask = self.model.mask(self.camera, T)
        occluded_px = np.zeros_like(mask)
        if depth is None or not mask.any():
            return mask, occluded_px
        x, y, w, h = cv2.boundingRect(mask.view(np.uint8))
        ys, xs = np.nonzero(mask[y : y + h, x : x + w])  # rays only inside the tool's box
        uv = np.column_stack([xs + x, ys + y]).astype(np.float64)
        _, z_model, hit, _ = self.model.raycast(self.camera, uv, T)
        z_obs = depth[ys + y, xs + x]
        occluded = hit & (z_obs > 0) & (z_obs < z_model - 0.015)
        z_near = float(z_model[hit].min()) if hit.any() else 0.0
        before = occluded & (z_obs < z_near - 0.02)
        mask[ys[occluded | ~hit] + y, xs[occluded | ~hit] + x] = False
        occluded_px[ys[before] + y, xs[before] + x] = True
        return mask, occluded_px

    def reseed(self, gray: np.ndarray, T: np.ndarray, depth: np.ndarray | None) -> None:
        """Drop the tracks next to an occluder, then add corners inside the eroded visible mask.

        A Lucas-Kanade window that straddles an occluder's edge follows the edge, not the tool,
        and the forward-backward check does not notice: tracks within one window of occluded
        model pixels go, and no new ones start there.
        """
        visible, occluded = self._visibility(T, depth)
        if occluded.any() and self.uv.shape[0]:
            near = dilate(occluded, _LK_WINDOW // 2 + 1)
            self._drop_outliers(np.flatnonzero(~sample_at(near, self.uv.astype(np.float64))))
        need = self.settings.max_points - self.uv.shape[0]
        if need < self.settings.max_points // 4:
            return
        if self.mask0 is not None:
            visible = self.mask0  # the frame-0 mask (possibly from a segmenter) seeds frame 0 only
            self.mask0 = None
        mask = erode(visible, self.settings.edge_margin_px * self.scale)
        if occluded.any():
            mask &= ~dilate(occluded, _LK_WINDOW // 2 + 1)
        block = np.zeros_like(mask)
        for u, v in self.uv:
            cv2.circle(block.view(np.uint8), (int(u), int(v)), int(5 * self.scale) + 1, 1, -1)
        allowed = (mask & ~block).astype(np.uint8)
        if allowed.sum() < 10:
            return
        x, y, w, h = cv2.boundingRect(allowed)
        pad = 8  # corner scores (Sobel + 5 px block + 3x3 maxima) read the neighbourhood
        x0, y0 = max(0, x - pad), max(0, y - pad)
        x1, y1 = min(gray.shape[1], x + w + pad), min(gray.shape[0], y + h + pad)
        corners = cv2.goodFeaturesToTrack(
            gray[y0:y1, x0:x1],
            maxCorners=need,
            qualityLevel=0.005,
            minDistance=max(2.0, 4 * self.scale),
            mask=allowed[y0:y1, x0:x1],
            blockSize=5,
        )
        if corners is None:
            return
        uv = corners.reshape(-1, 2).astype(np.float64) + [x0, y0]
        p_tcp, _, hit, _ = self.model.raycast(self.camera, uv, T)
        if depth is not None:
            z = sample_at(depth, uv)
            ok = hit & (z > 0)
            p_cam = self.camera.backproject(uv[ok], z[ok])
            p_base = self.camera.to_base(p_cam)
            p_tcp = np.full_like(p_tcp, np.nan)
            Tinv = np.linalg.inv(T)
            p_tcp[ok] = apply(Tinv, p_base)
            hit = ok
        self.uv = np.vstack([self.uv, uv[hit].astype(np.float32)])
        self.anchor = np.vstack([self.anchor, p_tcp[hit]])

    # -------------------------------------------------------------------- per frame
    def track(self, prev: np.ndarray, curr: np.ndarray) -> None:
        if self.uv.shape[0] == 0:
            return
        p0 = self.uv.reshape(-1, 1, 2)
        p1, st1 = _lucas_kanade(prev, curr, p0)
        p0b, st2 = _lucas_kanade(curr, prev, p1)
        fb = np.linalg.norm((p0b - p0).reshape(-1, 2), axis=1)
        ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb < self.settings.fb_threshold_px)
        self.apply_tracks(p1.reshape(-1, 2), ok)

    def apply_tracks(self, uv: np.ndarray, ok: np.ndarray) -> None:
        """Move the tracks to `uv` (M, 2) px in the new frame; drop those not `ok` or off-image."""
        w, h = self.camera.width, self.camera.height
        ok = ok & (uv[:, 0] >= 0) & (uv[:, 0] < w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] < h - 1)
        self.uv = uv[ok].astype(np.float32)
        self.anchor = self.anchor[ok]

    def solve(self, depth: np.ndarray | None) -> tuple[np.ndarray, float, int, bool]:
        """Absolute TCP pose from the tracks: (T, residual m, inliers, valid)."""
        s = self.settings
        n = self.uv.shape[0]
        if n < 6:
            return self.T, np.nan, n, False
        if depth is not None:
            z = sample_at(depth, self.uv.astype(np.float64))
            ok = z > 0
            if ok.sum() < 6:
                return self.T, np.nan, int(ok.sum()), False
            x = self.camera.to_base(self.camera.backproject(self.uv[ok].astype(np.float64), z[ok]))
            T, inl = ransac_kabsch(self.anchor[ok], x, s.ransac_threshold_m, self.rng)
            keep = np.flatnonzero(ok)[inl]
            res = float(np.sqrt(np.mean(np.sum((apply(T, self.anchor[keep]) - x[inl]) ** 2, 1))))
            self._drop_outliers(keep)
            return T, res, int(inl.sum()), bool(inl.sum() >= 6)
        return self._solve_pnp()

    def _solve_pnp(self) -> tuple[np.ndarray, float, int, bool]:
        T_cam_tcp = self.camera.T_camera_base @ self.T
        rvec, _ = cv2.Rodrigues(T_cam_tcp[:3, :3])
        tvec = T_cam_tcp[:3, 3].reshape(3, 1).astype(np.float64)
        obj = self.anchor.astype(np.float64)
        img = self.uv.astype(np.float64)
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(
            obj,
            img,
            self.camera.K,
            None,
            rvec.astype(np.float64).reshape(3, 1),
            tvec,
            useExtrinsicGuess=True,
            iterationsCount=100,
            reprojectionError=self.settings.pnp_reprojection_px * self.scale,
            flags=cv2.SOLVEPNP_ITERATIVE,
        )
        if not ok or inliers is None or len(inliers) < 6:
            return self.T, np.nan, 0 if inliers is None else len(inliers), False
        idx = np.asarray(inliers, dtype=np.intp).ravel()  # typed as float by the cv2 stubs
        rvec, tvec = cv2.solvePnPRefineLM(obj[idx], img[idx], self.camera.K, None, rvec, tvec)
        R, _ = cv2.Rodrigues(rvec)
        T_cam = np.eye(4)
        T_cam[:3, :3] = R
        T_cam[:3, 3] = tvec.ravel()
        T = self.camera.T_base_camera @ T_cam
        proj, _ = cv2.projectPoints(obj[idx], rvec, tvec, self.camera.K, None)
        err_px = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img[idx]) ** 2, 1))))
        res = err_px * float(tvec[2, 0]) / self.camera.K[0, 0]
        self._drop_outliers(idx)
        return T, res, len(idx), True

    def refine_edges(self, T: np.ndarray, gray: np.ndarray) -> tuple[np.ndarray, float]:
        """Model-based refinement without depth: align the model's silhouette with image edges.

        Points just inside the projected silhouette are lifted onto the model (ray casting);
        Gauss-Newton moves the pose so that they project onto Canny edges (distance-transform
        residuals, robustly capped), together with the reprojection of the tracked points.
        Returns the pose and the RMS edge distance (px).
        """
        s = self.settings
        x0, y0, x1, y1 = self.roi(margin=30 * self.scale)
        roi = gray[y0:y1, x0:x1]
        edges = cv2.Canny(cv2.GaussianBlur(roi, (3, 3), 0), 20, 60)
        dist = cv2.distanceTransform((edges == 0).astype(np.uint8), cv2.DIST_L2, 3)
        gy, gx = np.gradient(dist)
        cap = 6.0 * self.scale
        rms = np.nan
        for _ in range(s.edge_iterations):
            mask = self.model.mask(self.camera, T).astype(np.uint8)
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            if not contours:
                return T, rms
            c = np.vstack([cc.reshape(-1, 2) for cc in contours]).astype(np.float64)
            c = c[:: max(1, c.shape[0] // s.edge_points)]
            inner = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
            g = np.stack(np.gradient(inner)[::-1], axis=-1)  # (dx, dy) pointing inwards
            step = sample_at(g, c)
            step /= np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-9)
            p_tcp, _, hit, _ = self.model.raycast(self.camera, c + 1.5 * step, T)
            X = apply(T, p_tcp[hit])
            if X.shape[0] < 10:
                return T, rms
            A = np.zeros((6, 6))
            b = np.zeros(6)
            ctr = T[:3, 3]
            for pts, kind in ((X, "edge"), (apply(T, self.anchor), "track")):
                if pts.shape[0] == 0:
                    continue
                uv, Juv = projection_jacobian(self.camera, pts, ctr)  # Juv: (n, 2, 6)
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
                    e = (self.uv - uv).reshape(-1)
                    J = Juv.reshape(-1, 6)
                    wt = s.track_weight * X.shape[0] / max(1, self.anchor.shape[0])
                    hub = np.minimum(1.0, 2.0 * self.scale / np.maximum(np.abs(e), 1e-9))
                    A += wt * (J * hub[:, None]).T @ J
                    b += wt * (J * hub[:, None]).T @ e
            T, converged = _gauss_newton_step(T, A, b)
            if converged:
                break
        return T, rms

    def predict(self) -> np.ndarray:
        """Constant-velocity prediction of this frame's pose from the last two, damped while
        frames go without a confirmed pose (the motion prior must not run away)."""
        if self.T_prev is None:
            return self.T
        dT = self.T @ np.linalg.inv(self.T_prev)
        damp = 0.7**self.unconfirmed
        rvec, _ = cv2.Rodrigues(dT[:3, :3])
        R, _ = cv2.Rodrigues(rvec * damp)
        T = self.T.copy()
        T[:3, :3] = R @ self.T[:3, :3]
        T[:3, 3] = self.T[:3, 3] + damp * (dT[:3, 3] + (dT[:3, :3] - np.eye(3)) @ self.T[:3, 3])
        return T

    def _drop_outliers(self, keep: np.ndarray) -> None:
        self.uv = self.uv[keep]
        self.anchor = self.anchor[keep]

    def refine(
        self, T: np.ndarray, depth: np.ndarray, prior: np.ndarray | None = None
    ) -> tuple[np.ndarray, float]:
        """Model-based refinement against the depth of this frame (Gauss-Newton on SE(3)).

        Residuals: point-to-plane distances between the measured surface and the tool model along
        camera rays (projective ICP: fixes depth and rotation), plus the 3D tracks against their
        anchors (they pin the sliding directions that a box-like model leaves free), plus a weak
        motion prior pulling towards `prior` (the predicted pose), which holds the directions that
        the visible part leaves free under occlusion. Linearised about the TCP so that rotation
        and translation stay decoupled. Returns the pose and the RMS point-to-plane residual (m).
        """
        s = self.settings
        self.support = 0.0
        ys, xs = _eroded_pixels(self.model.mask(self.camera, T), s.refine_margin_px * self.scale)
        # Sample only pixels not plainly occluded: depth more than 2 cm in front of the model's
        # nearest point is an occluder (or invalid), and would waste the pixel budget.
        _, z_model = self.camera.project(apply(T, self.model.points_tcp))
        front = depth[ys, xs] > float(z_model.min()) - 0.02
        ys, xs = ys[front], xs[front]
        if ys.size < 30:
            return T, np.nan
        pick = self.rng.choice(ys.size, min(s.refine_pixels, ys.size), replace=False)
        uv = np.column_stack([xs[pick], ys[pick]]).astype(np.float64)
        z = depth[ys[pick], xs[pick]].astype(np.float64)
        x_obs = self.camera.to_base(self.camera.backproject(uv, z))
        z_trk = sample_at(depth, self.uv.astype(np.float64)) if self.uv.size else np.zeros(0)
        trk = z_trk > 0
        x_trk = self.camera.to_base(
            self.camera.backproject(self.uv[trk].astype(np.float64), z_trk[trk])
        )
        a_trk = self.anchor[trk]
        rms = np.nan
        for it in range(s.refine_iterations):
            p_tcp, z_mod, hit, normals = self.model.raycast(self.camera, uv, T)
            gate = max(0.006, 0.02 * 0.6**it)  # coarse to fine: shed the table and held objects
            ok = hit & (z > 0) & (np.abs(z - z_mod) < gate)
            # Support: the share of the model's unoccluded pixels that the depth confirms (pixels
            # seen in front of the model are occluders, not evidence against the pose).
            seen = hit & (z > 0) & (z > z_mod - gate)
            self.support = float(ok.sum() / max(1, seen.sum()))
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


def _eroded_pixels(mask: np.ndarray, px: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the pixels of `mask` (H, W) bool eroded by `px` (read in its box)."""
    x, y, w, h = cv2.boundingRect(mask.view(np.uint8))
    if w == 0:
        return np.zeros(0, int), np.zeros(0, int)
    pad = int(np.ceil(px)) + 1  # erosion reads outside the box: keep the zeros around it there
    x0, y0 = max(0, x - pad), max(0, y - pad)
    ys, xs = np.nonzero(erode(mask[y0 : y + h + pad, x0 : x + w + pad], px))
    return ys + y0, xs + x0


_LK_WINDOW = 21
"""Lucas-Kanade window side (px)."""


def _lucas_kanade(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pyramidal LK (21 px window, 4 levels) of points (M, 1, 2) from image a to b: (p', status)."""
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
    q, status, _ = cv2.calcOpticalFlowPyrLK(
        a,
        b,
        p,
        None,
        winSize=(_LK_WINDOW, _LK_WINDOW),
        maxLevel=3,
        criteria=crit,  # type: ignore[call-overload]
    )
    return q, status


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


def moving_part_samples(
    models: list[ToolModel], rng: np.random.Generator, per_geom: int = 12
) -> np.ndarray:
    """Points (TCP frame) inside every geom that moves between effector levels, at every level."""
    if len(models) < 2:
        return np.zeros((0, 3))
    moving = [
        g
        for g in range(len(models[0].hulls_tcp))
        if np.abs(models[0].hulls_tcp[g] - models[-1].hulls_tcp[g]).max() > 1e-4
    ]
    samples = []
    for model in models:
        for g in moving:
            hull = model.hulls_tcp[g]
            w = rng.dirichlet(np.full(hull.shape[0], 0.3), size=per_geom)
            samples.append(w @ hull)
    return np.vstack(samples) if samples else np.zeros((0, 3))
