"""Region-based silhouette pose refinement, for videos without per-frame depth.

The tool's projected silhouette should separate its own colours from the background's. Colour
histograms of the tool (inside the projected model mask) and of a band around it give a per-pixel
foreground posterior. Along correspondence lines normal to the model contour, that posterior gives
a distribution over where the true contour lies (RBOT / SRT3D style); its mean and variance are a
1D measurement per contour point. Gauss-Newton on SE(3) about the TCP fits the pose to these
measurements together with the point tracks' reprojection. Hundreds of contour points fix the
silhouette's scale, hence the range along the line of sight that PnP on a few tracks leaves loose.

Frames: poses are `T_base_tcp` (4x4, metres); the camera is OpenCV optical. Pixel sizes are given
for 640 px wide frames and scale with the image width.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.perception.solve.colour_model import ColourModel
from tcidm_core.perception.solve.projection import (
    SUPERSAMPLE,
    contour_offsets,
    contour_points,
    projection_jacobian,
    silhouette_mask,
    twist_step,
)
from tcidm_core.perception.solve.rigid import apply
from tcidm_core.perception.solve.tool_model import ToolModel

if TYPE_CHECKING:
    from tcidm_core.perception.tracking.tracker import ToolTracker


@dataclass(frozen=True)
class SilhouetteOptions:
    """Correspondence-line schedule (px per step, one entry per Gauss-Newton iteration, at 640 px
    width), line half-length in steps, contour points used, the track term's pixel sigma, the
    floor of a line's variance (px^2) and the contrast below which a line carries no weight.
    Chosen by measurement on the rendered bench bundles (640x480 and 320x240)."""

    steps_px: tuple[float, ...] = (4.0, 2.0, 1.0, 1.0)
    half: int = 8
    points: int = 300
    track_sigma_px: float = 1.0
    min_var_px2: float = 0.25
    min_contrast: float = 0.4


@dataclass
class ContourLines:
    """The correspondence lines of one pose: contour points (N, 2) px, outward normals (N, 2),
    their 3D generators (N, 3, base frame), the contour offsets (N,) px and weights (N,) px^-2."""

    uv: np.ndarray
    normals: np.ndarray
    X: np.ndarray
    offset: np.ndarray
    weight: np.ndarray


def contour_lines(
    model: ToolModel,
    camera: PinholeCamera,
    T_base_tcp: np.ndarray,
    posterior: np.ndarray,
    step_px: float,
    options: SilhouetteOptions,
) -> ContourLines | None:
    """Correspondence lines (`step_px` apart samples) of the model posed at `T_base_tcp`, read in
    `posterior`; None when fewer than 20 contour points hit the model."""
    o = options
    h, w = posterior.shape
    uv_all, _ = camera.project(apply(T_base_tcp, model.points_tcp))
    margin = (o.half + 2) * step_px
    x0, y0 = np.maximum(np.floor(uv_all.min(0) - margin).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(uv_all.max(0) + margin).astype(int), [w, h])
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    fine = silhouette_mask(model, camera, T_base_tcp, (x0, y0, x1, y1), SUPERSAMPLE)
    uv, n = contour_points(fine, (x0, y0))
    if uv.shape[0] < 20:
        return None
    pick = np.linspace(0, uv.shape[0] - 1, min(o.points, uv.shape[0])).astype(int)
    uv, n = uv[pick], n[pick]
    # 3D points on the silhouette's generators: rays just inside the contour hit the model.
    p_tcp, _, hit, _ = model.raycast(camera, uv - camera.width / 640.0 * n, T_base_tcp)
    if hit.sum() < 20:
        return None
    own = np.zeros((h, w), np.float32)
    own[y0:y1, x0:x1] = cv2.resize(
        fine.astype(np.float32), (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA
    )
    mean, var, contrast = contour_offsets(posterior, own, uv[hit], n[hit], step_px, o.half)
    min_var = o.min_var_px2 * (camera.width / 640.0) ** 2
    wgt = np.clip(contrast - o.min_contrast, 0.0, None) ** 2 / np.maximum(var, min_var)
    return ContourLines(uv[hit], n[hit], apply(T_base_tcp, p_tcp[hit]), mean, wgt)


def _steps(camera: PinholeCamera, options: SilhouetteOptions) -> list[float]:
    return [max(0.5, s * camera.width / 640.0) for s in options.steps_px]


def contour_bias(
    model: ToolModel,
    camera: PinholeCamera,
    T_base_tcp: np.ndarray,
    posterior: np.ndarray,
    options: SilhouetteOptions | None = None,
) -> tuple[float, ...]:
    """Weighted mean contour offset (px, outward) at a known pose, per step of the schedule.

    At the true pose the colour boundary still reads slightly outside the geometric silhouette
    (anti-aliasing, the video codec's chroma blur: about +0.6 px at 640x480 on the rendered
    bundles); a pose fitted to it would come out too close. Measured once at frame 0."""
    o = options or SilhouetteOptions()
    bias = []
    for step in _steps(camera, o):
        lines = contour_lines(model, camera, T_base_tcp, posterior, step, o)
        ok = lines is not None and lines.weight.sum() > 0
        bias.append(
            float(np.sum(lines.weight * lines.offset) / lines.weight.sum()) if ok else 0.0  # type: ignore[union-attr]
        )
    return tuple(bias)


def refine_silhouette(
    model: ToolModel,
    camera: PinholeCamera,
    T_base_tcp: np.ndarray,
    posterior: np.ndarray,
    tracks_uv: np.ndarray,
    anchors_tcp: np.ndarray,
    options: SilhouetteOptions | None = None,
    bias_px: tuple[float, ...] | None = None,
) -> tuple[np.ndarray, float]:
    """Refine `T_base_tcp` so that the model's contour sits where the colour `posterior` (H, W)
    puts the tool's boundary, while the tracks (M, 2 px) stay on their anchors (M, 3, TCP frame).
    `bias_px`: the contour offsets read at the true pose (`contour_bias`), subtracted.

    Returns the pose and the mean contour information (1 / variance, px^-2) of the last step: a
    confidence (near 0 when the colours do not separate tool and background).
    """
    o = options or SilhouetteOptions()
    scale = camera.width / 640.0
    T = T_base_tcp.copy()
    info = 0.0
    for i, step in enumerate(_steps(camera, o)):
        lines = contour_lines(model, camera, T, posterior, step, o)
        if lines is None:
            break
        r = lines.offset - (bias_px[i] if bias_px else 0.0)
        _, J = projection_jacobian(camera, lines.X, T[:3, 3])
        Jn = np.einsum("ni,nij->nj", lines.normals, J)
        A = (Jn * lines.weight[:, None]).T @ Jn
        b = (Jn * lines.weight[:, None]).T @ r
        info = float(np.mean(lines.weight))
        if anchors_tcp.shape[0]:
            proj, Jt = projection_jacobian(camera, apply(T, anchors_tcp), T[:3, 3])
            e = tracks_uv - proj
            sig = o.track_sigma_px * scale
            hub = np.minimum(1.0, 2.0 * sig / np.maximum(np.linalg.norm(e, axis=1), 1e-9))
            Jt2 = Jt.reshape(-1, 6)
            wt = np.repeat(hub, 2) / sig**2
            A += (Jt2 * wt[:, None]).T @ Jt2
            b += (Jt2 * wt[:, None]).T @ e.reshape(-1)
        A += 1e-6 * np.trace(A) * np.eye(6) + 1e-9 * np.eye(6)
        delta = np.linalg.solve(A, b)
        delta[:3] = np.clip(delta[:3], -0.02, 0.02)
        delta[3:] = np.clip(delta[3:], -0.1, 0.1)
        T = twist_step(T, delta)
    return T, info


class SilhouetteRefiner:
    """Per-tool state of the silhouette refinement through a video: the colour model, learnt at
    frame 0 (whose pose is known) and blended with every refined frame."""

    def __init__(
        self,
        tracker: ToolTracker,
        rgb0: np.ndarray,
        options: SilhouetteOptions | None = None,
        band_px: float = 20.0,
        rate: float = 0.1,
    ) -> None:
        self.options = options or SilhouetteOptions()
        self.band_px = band_px * tracker.camera.width / 640.0
        self.rate = rate
        self.colours = ColourModel.from_mask(rgb0, self._mask(tracker, tracker.T), self.band_px)
        self.bias_px = contour_bias(
            tracker.model, tracker.camera, tracker.T, self._posterior(tracker, rgb0), self.options
        )

    def _mask(self, tracker: ToolTracker, T: np.ndarray) -> np.ndarray:
        cam = tracker.camera
        box = (0, 0, cam.width, cam.height)
        return silhouette_mask(tracker.model, cam, T, box) > 0

    def _posterior(
        self, tracker: ToolTracker, rgb: np.ndarray, colours: ColourModel | None = None
    ) -> np.ndarray:
        """The foreground posterior near the tracker's pose (0.5 elsewhere)."""
        x0, y0, x1, y1 = tracker.roi(margin=2.0 * self.band_px)
        posterior = np.full(rgb.shape[:2], 0.5, np.float32)
        posterior[y0:y1, x0:x1] = (colours or self.colours).posterior(rgb[y0:y1, x0:x1])
        return posterior

    def refine(self, tracker: ToolTracker, T_base_tcp: np.ndarray, rgb: np.ndarray) -> np.ndarray:
        """The tracker's pose in this frame (RGB uint8) refined from `T_base_tcp`; the colour
        model then learns this frame's colours at that pose.

        The background histogram used in this frame also counts this frame's surroundings of the
        starting pose (a ring clear of it by `band_px` / 3): the background changes as the tool
        moves, and colours neither histogram knows would read as an even 0.5."""
        colours = self.colours.with_surroundings(rgb, self._mask(tracker, T_base_tcp), self.band_px)
        posterior = self._posterior(tracker, rgb, colours)
        T = T_base_tcp
        for _ in range(2):
            T, _ = refine_silhouette(
                tracker.model,
                tracker.camera,
                T,
                posterior,
                tracker.uv.astype(np.float64),
                tracker.anchor,
                self.options,
                self.bias_px,
            )
            if not self.choose_level(tracker, T, posterior):
                break
        self.colours.update(rgb, self._mask(tracker, T), self.band_px, self.rate)
        return T

    @staticmethod
    def choose_level(tracker: ToolTracker, T_base_tcp: np.ndarray, posterior: np.ndarray) -> bool:
        """Set the tracker's effector level (this one or a neighbour: one level a frame) to the
        model whose silhouette best explains the posterior: the least -sum(M log P + (1 - M)
        log(1 - P)) over pixels, with M the level's anti-aliased mask. True if it changed."""
        if len(tracker.models) < 2:
            return False
        x0, y0, x1, y1 = tracker.roi(margin=12.0 * tracker.scale)
        logp = np.log(posterior[y0:y1, x0:x1].astype(np.float64))
        log1p = np.log1p(-posterior[y0:y1, x0:x1].astype(np.float64))
        levels = [i for i in (tracker.level - 1, tracker.level, tracker.level + 1)]
        levels = [i for i in levels if 0 <= i < len(tracker.models)]
        cost = []
        for i in levels:
            fine = silhouette_mask(
                tracker.models[i], tracker.camera, T_base_tcp, (x0, y0, x1, y1), 2
            )
            M = cv2.resize(
                fine.astype(np.float64), (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA
            )
            cost.append(-float(np.sum(M * logp + (1.0 - M) * log1p)))
        best = levels[int(np.argmin(cost))]
        changed = best != tracker.level
        tracker.level = best
        return changed
