"""A posed model's image: masks drawn from its geoms, contour points with their 3D generators,
projection Jacobians and the colour posterior sampled along correspondence lines.

Shared by the tool's own silhouette fit (`silhouette.py`) and the arm's (`arm_lines.py`,
`arm_fit.py`).
Frames: points in the base frame (m); the camera is OpenCV optical; pixels of the full image.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable
from functools import lru_cache

import cv2
import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.perception.solve.rigid import twist_jacobian
from tcidm_core.perception.solve.tool_model import ToolModel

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


@lru_cache(maxsize=1024)
def _round_outline(gtype: int, size: tuple[float, float, float], n: int = 48) -> np.ndarray:
    """Points (geom frame, m) whose convex hull is a round geom to within 0.2 % of its radius:
    rims of 48 points for cylinders, latitude rings for capsules, spheres and ellipsoids
    (cached; read-only)."""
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
    radii = np.array(size) if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID else np.full(3, size[0])
    return np.vstack([(ring * np.cos(b) + [0, 0, np.sin(b)]) * radii for b in lat])


_MESHES: weakref.WeakKeyDictionary[
    mujoco.MjModel, dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]
] = weakref.WeakKeyDictionary()


def _mesh(model: mujoco.MjModel, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mesh `k` of `model`: vertices (V, 3, mesh frame, m), faces (M, 3) and face normals (M, 3,
    mesh frame, unnormalised); computed once per model."""
    meshes = _MESHES.setdefault(model, {})
    if k not in meshes:
        a, n = model.mesh_vertadr[k], model.mesh_vertnum[k]
        verts = model.mesh_vert[a : a + n].astype(np.float64)
        a, n = model.mesh_faceadr[k], model.mesh_facenum[k]
        faces = model.mesh_face[a : a + n].copy()
        tri = verts[faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        meshes[k] = (verts, faces, normals)
    return meshes[k]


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
            verts, faces, normals = _mesh(model, int(model.geom_dataid[g]))
            px = sub(verts @ R.T + p)
            if px is not None:
                # A ray into a closed mesh meets a face towards the camera first.
                eye = R.T @ (camera.T_base_camera[:3, 3] - p)  # the camera, mesh frame
                facing = np.einsum("ij,ij->i", normals, verts[faces[:, 0]] - eye) < 0
                _fill_triangles(mask, px[faces[facing]])
            continue
        if gtype in ROUND:
            size = model.geom_size[g]
            outline = _round_outline(gtype, (float(size[0]), float(size[1]), float(size[2])))
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            outline = _BOX_CORNERS * model.geom_size[g]
        else:
            continue
        px = sub(outline @ R.T + p)
        if px is not None:
            cv2.fillConvexPoly(mask, cv2.convexHull(px), 1, shift=2)
    return mask


def _fill_triangles(mask: np.ndarray, tri_px: np.ndarray) -> None:
    """Fill the union of a closed mesh's triangles that face the camera (M, 3, 2 fixed-point
    pixels) into `mask`. `cv2.fillPoly` fills many polygons by crossings, so triangles that
    overlap or share an edge cancel there: only the faces towards the camera are given (they do
    not overlap), and their edges are drawn on top to close the cracks along shared edges."""
    if tri_px.shape[0]:
        polys = list(tri_px)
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
