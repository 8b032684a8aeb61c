"""Tracking one tool through a plan video: LK tracks (re-seeded inside the model's visible
mask), the robust rigid solve of the TCP pose (4x4, base frame) against the tracks' TCP-frame
anchors, and the articulated effector's level. The model-based refinement of that pose is
`refinement.py`'s."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import ToolNotVisibleError
from tcidm_core.perception.depth.imaging import dilate, erode, sample_at
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.rigid import (
    apply,
    ransac_kabsch,
)
from tcidm_core.perception.solve.tool_model import ToolModel, moving_part_samples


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

    def reseed(
        self,
        gray: np.ndarray,
        T: np.ndarray,
        depth: np.ndarray | None,
        static_depth_m: np.ndarray | None = None,
    ) -> None:
        """Drop the tracks next to an occluder, then add corners inside the eroded visible mask;
        new tracks are anchored on `depth` (H, W; m) when given, else on the model at T.

        A Lucas-Kanade window that straddles an occluder's edge follows the edge, not the tool,
        and the forward-backward check does not notice: tracks within one window of occluded
        model pixels go, and no new ones start there. Occluders are read in `depth`, or without
        it in `static_depth_m` (frame 0's scene without the robot, 0 where unknown).
        """
        visible, occluded = self._visibility(T, depth if depth is not None else static_depth_m)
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
