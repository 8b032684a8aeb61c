"""The core's cameras: reserved names, and `tcidm/view`, which frames a robot and its plan.

Every camera the core adds to a scene is named `tcidm/<role>` (`docs/design.md §7`), so it cannot
collide with a camera of the plugin's own model; a replay films from the core's camera, never from
one the plugin is expected to provide. Frame: world = the robot's base frame, +z up.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tcidm_core.errors import ConfigError

PREFIX = "tcidm/"
"""Camera names starting with this are reserved for the core."""
VIEW_CAMERA = PREFIX + "view"
VIEW_LIGHT = PREFIX + "view_light"
VIEW_AZIMUTH_DEG = 20.0
"""Azimuth of the view direction about +z, from +x (in front of the robot) towards +y."""
VIEW_ELEVATION_DEG = 28.0
VIEW_FOVY_DEG = 45.0
MARGIN = 1.08
"""The camera distance is the tightest fit times this, plus `MARGIN_M` (m)."""
MARGIN_M = 0.05
MAX_GEOM_HALF_M = 1.0
"""Geom boxes are clipped to this half size (m): a plane's box is unbounded."""


def check_reserved_cameras(spec: mujoco.MjSpec, owner: str) -> None:
    """Raise `ConfigError` if `spec` (the plugin's model) names a camera with the core's prefix."""
    clash = [c.name for c in spec.cameras if c.name.startswith(PREFIX)]
    if clash:
        raise ConfigError(
            f"{owner}: camera name(s) {clash} use the prefix {PREFIX!r}, reserved for the core's "
            "cameras; rename them"
        )


def add_view_camera(spec: mujoco.MjSpec) -> str:
    """Add the world camera `tcidm/view` and a light from above to `spec` (kept if already there);
    returns the camera's name.

    Its pose is set after compilation by `frame_view`, which knows where the robot is.
    """
    if spec.camera(VIEW_CAMERA) is None:
        spec.worldbody.add_camera(name=VIEW_CAMERA, pos=[2.0, 0.0, 1.0], fovy=VIEW_FOVY_DEG)
    if spec.light(VIEW_LIGHT) is None:
        spec.worldbody.add_light(
            name=VIEW_LIGHT, pos=[0.5, 0.0, 3.0], dir=[-0.1, 0.0, -1.0], diffuse=[0.6] * 3
        )
    return VIEW_CAMERA


def look_at_quat(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """MuJoCo camera quaternion (wxyz) at `pos` looking at `target` with world +z up.

    A MuJoCo camera looks along its -z axis with +y up (OpenCV axes = MuJoCo axes x diag(1,-1,-1)).
    """
    back = pos - target
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 0.0, 1.0], back)
    if np.linalg.norm(right) < 1e-9:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([right, up, back]).reshape(-1))
    return quat


def workspace(model: mujoco.MjModel, data: mujoco.MjData, points_m: np.ndarray) -> np.ndarray:
    """Points to keep in view (M x 3, m, world): the corners of the bounding box of every geom of
    a body other than the world (at its pose in `data`), the base origin and `points_m`."""
    ids = [g for g in range(model.ngeom) if model.geom_bodyid[g] > 0]
    aabb = model.geom_aabb[ids].reshape(-1, 2, 3)  # per geom: centre, half sizes (geom frame)
    half = np.minimum(aabb[:, 1], MAX_GEOM_HALF_M)
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    local = aabb[:, None, 0] + signs[None] * half[:, None]  # (G, 8, 3)
    rot = data.geom_xmat[ids].reshape(-1, 3, 3)
    corners = np.einsum("gij,gkj->gki", rot, local) + data.geom_xpos[ids][:, None]
    extra = np.asarray(points_m, dtype=float).reshape(-1, 3)
    return np.vstack([np.zeros((1, 3)), corners.reshape(-1, 3), extra])


def frame_view(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    points_m: np.ndarray,
    aspect: float,
    camera: str = VIEW_CAMERA,
) -> None:
    """Aim `camera` (a world camera of `model`) so that the robot and `points_m` (N x 3, m, world;
    e.g. the plan's TCP path) fill an image of width / height `aspect`, and refresh `data`'s
    camera poses. The camera looks at the middle of their bounding box from
    `VIEW_AZIMUTH_DEG` / `VIEW_ELEVATION_DEG`, as close as keeps every point in the frustum."""
    cam = model.camera(camera)
    points = workspace(model, data, points_m)
    target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    az, el = np.deg2rad(VIEW_AZIMUTH_DEG), np.deg2rad(VIEW_ELEVATION_DEG)
    back = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    rel = points - target
    x, y, z = np.abs(rel @ right), np.abs(rel @ up), rel @ back
    tan_v = np.tan(np.deg2rad(VIEW_FOVY_DEG) / 2.0)
    tan_h = tan_v * aspect
    # A point at lateral offset x and depth d - z (along -back) is in view if x <= tan * (d - z).
    distance = MARGIN * float(np.max(np.maximum(z + x / tan_h, z + y / tan_v))) + MARGIN_M
    pos = target + distance * back
    model.cam_pos[cam.id] = pos
    model.cam_quat[cam.id] = look_at_quat(pos, target)
    model.cam_fovy[cam.id] = VIEW_FOVY_DEG
    mujoco.mj_camlight(model, data)
