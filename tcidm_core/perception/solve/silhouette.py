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

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.perception.solve.colour_model import ColourModel
from tcidm_core.perception.solve.rigid import apply, twist_jacobian
from tcidm_core.perception.solve.tool_model import ToolModel

if TYPE_CHECKING:
    from tcidm_core.perception.tracking.tracker import ToolTracker

SUPERSAMPLE = 4
"""Model masks are drawn at this many sub-pixels per pixel, so contours are sub-pixel."""


ROUND = {
    int(g)
    for g in (
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    )
}


def _round_outline(gtype: int, size: np.ndarray, n: int = 48) -> np.ndarray:
    """Points (geom frame, m) whose convex hull is a round geom to within 0.2 % of its radius:
    rims of 48 points for cylinders, latitude rings for capsules, spheres and ellipsoids."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(a), np.sin(a), np.zeros(n)])
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return np.vstack([ring * size[0] + [0, 0, size[1]], ring * size[0] - [0, 0, size[1]]])
    lat = np.linspace(-np.pi / 2, np.pi / 2, 13)
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        return np.vstack(
            [ring * r * np.cos(b) + [0, 0, np.sign(b) * h + r * np.sin(b)] for b in lat]
        )
    radii = size if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID else np.full(3, size[0])
    return np.vstack([(ring * np.cos(b) + [0, 0, np.sin(b)]) * radii for b in lat])


def draw_geoms(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    geoms: Iterable[int],
    camera: PinholeCamera,
    box: tuple[int, int, int, int],
    supersample: int = 1,
) -> np.ndarray:
    """The exact silhouette (uint8, 0/1) of `geoms` posed as in `data` (after kinematics) in the
    pixel box (x0, y0, x1, y1), drawn with `supersample` sub-pixels per pixel: meshes triangle by
    triangle, boxes as the convex hull of their corners, round geoms as that of dense outlines
    (`_round_outline`); other types are skipped."""
    x0, y0, x1, y1 = box
    s = supersample
    mask = np.zeros(((y1 - y0) * s, (x1 - x0) * s), np.uint8)

    def sub(points_base: np.ndarray) -> np.ndarray | None:
        uv, z = camera.project(points_base)
        if np.any(z <= 1e-3):
            return None
        # Sub-pixel (i + 0.5) / s covers pixel coordinate i / s + (0.5 / s - 0.5); 2 bits shift.
        return np.round(((uv - [x0, y0] + 0.5) * s - 0.5) * 4).astype(np.int32)

    for g in geoms:
        R, p = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        gtype = int(model.geom_type[g])
        if gtype == mujoco.mjtGeom.mjGEOM_MESH:
            k = model.geom_dataid[g]
            verts = model.mesh_vert[
                model.mesh_vertadr[k] : model.mesh_vertadr[k] + model.mesh_vertnum[k]
            ]
            faces = model.mesh_face[
                model.mesh_faceadr[k] : model.mesh_faceadr[k] + model.mesh_facenum[k]
            ]
            world = verts.astype(np.float64) @ R.T + p
            px = sub(world)
            if px is not None:
                _fill_triangles(mask, world[faces], px[faces], camera)
            continue
        if gtype in ROUND:
            outline = _round_outline(gtype, model.geom_size[g])
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            outline = _BOX_CORNERS * model.geom_size[g]
        else:
            continue
        px = sub(outline @ R.T + p)
        if px is not None:
            cv2.fillConvexPoly(mask, cv2.convexHull(px), 1, shift=2)
    return mask


def _fill_triangles(
    mask: np.ndarray, tri_base: np.ndarray, tri_px: np.ndarray, camera: PinholeCamera
) -> None:
    """Fill the union of a closed mesh's triangles (M, 3, 3 base frame; M, 3, 2 fixed-point
    pixels) into `mask`. `cv2.fillPoly` fills many polygons by crossings, so triangles that
    overlap (a front face over a back face) or share an edge cancel there: only the triangles
    that face the camera are drawn (a ray into a closed mesh meets one first), and their edges
    are drawn on top to close the cracks along shared edges."""
    normal = np.cross(tri_base[:, 1] - tri_base[:, 0], tri_base[:, 2] - tri_base[:, 0])
    facing = np.einsum("ij,ij->i", normal, tri_base[:, 0] - camera.T_base_camera[:3, 3]) < 0
    polys = list(tri_px[facing])
    if polys:
        cv2.fillPoly(mask, polys, 1, shift=2)
        cv2.polylines(mask, polys, True, 1, 1, shift=2)


_BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def silhouette_mask(
    model: ToolModel,
    camera: PinholeCamera,
    T_base_tcp: np.ndarray,
    box: tuple[int, int, int, int],
    supersample: int = 1,
) -> np.ndarray:
    """The tool model's exact silhouette at `T_base_tcp` (`draw_geoms`)."""
    model.set_pose(T_base_tcp)
    return draw_geoms(model.model, model.data, range(model.model.ngeom), camera, box, supersample)


def contour_points(
    fine: np.ndarray, origin: tuple[int, int], supersample: int = SUPERSAMPLE
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel points (N, 2) px on the outer contour of a silhouette drawn with `supersample`
    sub-pixels per pixel (`draw_geoms`) from pixel `origin` (x0, y0), with unit outward normals
    (N, 2)."""
    x0, y0 = origin
    s = supersample
    contours, _ = cv2.findContours(fine, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts, nrm = [], []
    for contour in contours:
        c: np.ndarray = contour.reshape(-1, 2).astype(np.float64)
        if c.shape[0] < 8:
            continue
        tangent = np.roll(c, -2, axis=0) - np.roll(c, 2, axis=0)
        n = np.column_stack([tangent[:, 1], -tangent[:, 0]])
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
        # Outer contours run so that (t_y, -t_x) points outwards where the signed area is
        # positive (image axes, y down); inwards where it is negative.
        if cv2.contourArea(contour, oriented=True) < 0:
            n = -n
        pts.append(c)
        nrm.append(n)
    if not pts:
        return np.zeros((0, 2)), np.zeros((0, 2))
    c, n = np.vstack(pts), np.vstack(nrm)
    # OpenCV fills every sub-pixel a polygon touches: the centres of the contour's sub-pixels
    # lie on the polygon's edges on average. Back to image pixels:
    uv = (c + 0.5) / s - 0.5 + [x0, y0]
    return uv, n


def pixel_jacobian(camera: PinholeCamera, X_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) of base points (N, 3) and their Jacobian (N, 2, 3) with respect to the
    points."""
    T_cb = camera.T_camera_base
    pc = X_base @ T_cb[:3, :3].T + T_cb[:3, 3]
    z = pc[:, 2]
    fx, fy = camera.K[0, 0], camera.K[1, 1]
    uv = pc[:, :2] / z[:, None] * [fx, fy] + camera.K[:2, 2]
    Jp = np.zeros((X_base.shape[0], 2, 3))
    Jp[:, 0, 0], Jp[:, 0, 2] = fx / z, -fx * pc[:, 0] / z**2
    Jp[:, 1, 1], Jp[:, 1, 2] = fy / z, -fy * pc[:, 1] / z**2
    return uv, Jp @ T_cb[:3, :3]


def projection_jacobian(
    camera: PinholeCamera, X_base: np.ndarray, centre: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) of base points (N, 3) and their Jacobian (N, 2, 6) with respect to a twist
    (v, w) of the tool about `centre` (the TCP, base frame): X' = X + v + w x (X - centre)."""
    uv, J = pixel_jacobian(camera, X_base)
    return uv, J @ twist_jacobian(X_base - centre)


def line_positions(uv: np.ndarray, normals: np.ndarray, step_px: float, half: int) -> np.ndarray:
    """Sample positions (N, 2 half + 1, 2) px along each correspondence line: uv + k step n."""
    k = np.arange(-half, half + 1) * step_px
    return uv[:, None, :] + k[None, :, None] * normals[:, None, :]


def contour_offsets(
    posterior: np.ndarray,
    model_mask: np.ndarray,
    uv: np.ndarray,
    normals: np.ndarray,
    step_px: float,
    half: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the true contour lies along each correspondence line: mean offset (N,) px along the
    outward normal, its variance (N,) px^2, and the line's contrast (N,): mean posterior inside
    minus outside that contour (near 0 where tool and background colours look alike).

    Line samples at offsets s_k = k step (|k| <= half) read the foreground posterior P(s_k)
    (bilinear in `posterior`, H x W) and the model's own silhouette (`model_mask`, H x W float, 1
    inside); see `sample_offsets`."""
    pos = line_positions(uv, normals, step_px, half).astype(np.float32)
    mx, my = pos[..., 0], pos[..., 1]
    P = cv2.remap(posterior, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    M = cv2.remap(model_mask, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return sample_offsets(P.astype(np.float64), M, step_px, half)


def sample_offsets(
    P: np.ndarray, M: np.ndarray, step_px: float, half: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`contour_offsets` from the foreground posterior P (N, 2 half + 1) and the model's own mask
    M (same shape) read at the line samples.

    Each line is cut where it would cross the model's own silhouette a second time, so that thin
    parts and gaps are not read twice. A contour at offset d predicts foreground where s < d,
    softened by a logistic of half a step; the log-likelihood of d sums
    log(P h + (1 - P)(1 - h)) over the kept samples."""
    k = np.arange(-half, half + 1) * step_px
    expect = k <= 0
    # Within 1.5 px of the contour the model's own (anti-aliased) mask is not trusted to cut.
    agree = ((M > 0.5) == expect[None, :]) | (np.abs(k) <= 1.5)[None, :]
    # Keep the run of agreeing samples through the centre, outwards in both directions.
    keep = np.zeros_like(agree)
    keep[:, half:] = np.cumprod(agree[:, half:], axis=1)
    keep[:, : half + 1] |= np.cumprod(agree[:, half::-1], axis=1)[:, ::-1].astype(bool)
    keep[:, half] = True
    # h[d, s]: probability that a sample at s is the tool when the contour lies at d.
    h = 1.0 / (1.0 + np.exp((k[None, :] - k[:, None]) / (0.5 * step_px)))
    like = np.log(P[:, None, :] * h[None] + (1.0 - P[:, None, :]) * (1.0 - h[None]))
    loglik = (like * keep[:, None, :]).sum(2)
    loglik = np.where(keep, loglik, -np.inf)
    loglik -= loglik.max(axis=1, keepdims=True)
    prob = np.exp(loglik)
    prob /= prob.sum(axis=1, keepdims=True)
    mean = prob @ k
    var = prob @ k**2 - mean**2
    inside = (k[None, :] < mean[:, None]) & keep
    outside = (k[None, :] >= mean[:, None]) & keep
    contrast = (P * inside).sum(1) / np.maximum(inside.sum(1), 1) - (P * outside).sum(
        1
    ) / np.maximum(outside.sum(1), 1)
    return mean, var, contrast


def twist_step(T: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Apply a twist delta = (v m, w rad) about the TCP to T_base_tcp."""
    dR, _ = cv2.Rodrigues(delta[3:].reshape(3, 1))
    T = T.copy()
    T[:3, :3] = dR @ T[:3, :3]
    T[:3, 3] += delta[:3]
    return T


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
