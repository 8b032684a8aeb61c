"""The tool's own geometry, posed by its TCP: projected masks and ray casting.

Built from the embodiment's simulated model at its `home` keyframe: every drawn geom (groups 0-2)
of the tool's body subtree, expressed in the TCP frame, copied into a one-body MuJoCo model (a
mocap body at the TCP). Moving that body to `T_base_tcp` gives the tool's silhouette in a camera
(`mask`) and where camera rays hit its surface (`raycast`). Finger joints are frozen at `home`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment

DRAWN_GROUPS = (0, 1, 2)
SETTLE_STEPS = 600
"""Physics steps to let an effector reach a commanded aperture (1.2 s at 500 Hz)."""


def _pose(xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = xmat.reshape(3, 3)
    T[:3, 3] = xpos
    return T


def _hull_points(gtype: int, size: np.ndarray, verts: np.ndarray | None) -> np.ndarray:
    """Points whose convex hull is the geom (geom frame, m)."""
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)])
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        r, h = size[0], size[1]
        return np.vstack([ring * r + [0, 0, h], ring * r - [0, 0, h]])
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = size[0], size[1]
        caps = [
            ring * r * np.cos(a) + [0, 0, z + np.sign(z) * r * np.sin(a)]
            for z in (h, -h)
            for a in (0, 0.7, 1.2)
        ]
        return np.vstack([*caps, [[0, 0, h + r], [0, 0, -h - r]]])
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        r = size[0]
        return np.vstack([ring * r, ring[:, [0, 2, 1]] * r, ring[:, [2, 0, 1]] * r])
    if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return np.vstack([ring * size, ring[:, [0, 2, 1]] * size, ring[:, [2, 0, 1]] * size])
    if gtype == mujoco.mjtGeom.mjGEOM_MESH and verts is not None:
        return verts
    return np.zeros((1, 3))


def _settle_effector(
    embodiment: Embodiment, tool: str, robot: mujoco.MjModel, data: mujoco.MjData, aperture_m: float
) -> None:
    """Drive the tool's effector to `aperture_m` in simulation (the arm holds `home`)."""
    for name, value in embodiment.aperture_ctrl(tool, np.array([aperture_m])).items():
        data.ctrl[robot.actuator(name).id] = value[0]
    for _ in range(SETTLE_STEPS):
        mujoco.mj_step(robot, data)


class ToolModel:
    """Rigid geometry of one tool in its TCP frame (m), with its effector at `aperture_m`
    (None: as in the `home` keyframe)."""

    def __init__(self, embodiment: Embodiment, tool: str, aperture_m: float | None = None) -> None:
        robot = embodiment.robot_spec().compile()
        data = mujoco.MjData(robot)
        key = mujoco.mj_name2id(robot, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key >= 0:
            mujoco.mj_resetDataKeyframe(robot, data, key)
        if aperture_m is not None:
            _settle_effector(embodiment, tool, robot, data, aperture_m)
        self.aperture_m = aperture_m
        self.robot_qpos = data.qpos.copy()
        """The whole robot's joint positions with the effector at this opening (arm at `home`)."""
        mujoco.mj_kinematics(robot, data)
        root = robot.body(embodiment.tool_body(tool)).id
        tcp = robot.site(embodiment.arm_for(tool).tcp_site).id
        T_tcp_base = np.linalg.inv(_pose(data.site_xpos[tcp], data.site_xmat[tcp]))
        in_tool = [in_subtree(robot, b, root) for b in range(robot.nbody)]
        self.tool = tool
        self.hulls_tcp: list[np.ndarray] = []
        spec = mujoco.MjSpec()
        body = spec.worldbody.add_body(name="tool", mocap=True)
        for g in range(robot.ngeom):
            if not in_tool[robot.geom_bodyid[g]] or robot.geom_group[g] not in DRAWN_GROUPS:
                continue
            T = T_tcp_base @ _pose(data.geom_xpos[g], data.geom_xmat[g])
            gtype = int(robot.geom_type[g])
            verts = None
            geom = body.add_geom(type=mujoco.mjtGeom(gtype), size=robot.geom_size[g].copy())
            if gtype == mujoco.mjtGeom.mjGEOM_MESH:
                m = robot.geom_dataid[g]
                start, count = robot.mesh_vertadr[m], robot.mesh_vertnum[m]
                verts = robot.mesh_vert[start : start + count].astype(np.float64)
                face = robot.mesh_face[
                    robot.mesh_faceadr[m] : robot.mesh_faceadr[m] + robot.mesh_facenum[m]
                ]
                spec.add_mesh(
                    name=f"mesh{g}", uservert=verts.reshape(-1), userface=face.reshape(-1)
                )
                geom.meshname = f"mesh{g}"
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).reshape(-1))
            geom.pos, geom.quat = T[:3, 3], quat
            hull = _hull_points(gtype, robot.geom_size[g], verts)
            self.hulls_tcp.append(hull @ T[:3, :3].T + T[:3, 3])
        if not self.hulls_tcp:
            raise ValueError(
                f"tool {tool!r}: body {embodiment.tool_body(tool)!r} has no drawn geoms"
            )
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.points_tcp = np.vstack(self.hulls_tcp)
        self._hull_ends = np.cumsum([h.shape[0] for h in self.hulls_tcp])[:-1]

    def set_pose(self, T_base_tcp: np.ndarray) -> None:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_base_tcp[:3, :3]).reshape(-1))
        self.data.mocap_pos[0] = T_base_tcp[:3, 3]
        self.data.mocap_quat[0] = quat
        mujoco.mj_kinematics(self.model, self.data)

    def mask(self, camera: PinholeCamera, T_base_tcp: np.ndarray) -> np.ndarray:
        """Silhouette of the tool (H, W) bool: the union of each geom's projected convex hull."""
        import cv2

        mask = np.zeros((camera.height, camera.width), dtype=np.uint8)
        R, p = T_base_tcp[:3, :3], T_base_tcp[:3, 3]
        uv, z = camera.project(self.points_tcp @ R.T + p)
        # Hulls behind the camera (skipped below) may project to non-finite pixels.
        px = np.round(np.clip(np.nan_to_num(uv), -2.5e8, 2.5e8) * 4).astype(np.int32)
        for hull_px, hull_z in zip(np.split(px, self._hull_ends), np.split(z, self._hull_ends)):
            if np.any(hull_z <= 1e-3):
                continue
            cv2.fillConvexPoly(mask, cv2.convexHull(hull_px), 1, lineType=cv2.LINE_8, shift=2)
        return mask.view(bool)

    def raycast(
        self, camera: PinholeCamera, uv: np.ndarray, T_base_tcp: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Where pixel rays hit the posed tool: points (N, 3) in the TCP frame, camera z-depth
        (N,), a hit flag (N,) and surface normals (N, 3) in the base frame. Missed rays give NaN
        points, zero depth and zero normals."""
        self.set_pose(T_base_tcp)
        p_base, dist, _, normals = cast_rays(self.model, self.data, camera, uv)
        hit = dist > 0
        R, p = T_base_tcp[:3, :3], T_base_tcp[:3, 3]
        p_tcp = (p_base - p) @ R
        p_tcp[~hit] = np.nan
        normals[~hit] = 0.0
        return p_tcp, np.where(hit, dist, 0.0), hit, normals


def in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    """Whether `body` is `root` or one of its descendants."""
    while body > 0 and body != root:
        body = model.body_parentid[body]
    return body == root


def cast_rays(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: PinholeCamera,
    uv: np.ndarray,
    geomgroup: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cast the camera rays through pixels `uv` (N, 2) into the posed model (`mj_multiRay`, only
    `geomgroup`'s groups when given): the first hit points (N, 3, base frame), distances along
    the unit-depth rays (N,; -1 for a miss, which is the camera z-depth of a hit), geom ids (N,)
    and surface normals (N, 3)."""
    n = uv.shape[0]
    vec = np.ascontiguousarray(camera.backproject(uv, np.ones(n)) @ camera.T_base_camera[:3, :3].T)
    origin = np.ascontiguousarray(camera.T_base_camera[:3, 3], dtype=np.float64)
    geomid = np.zeros(n, dtype=np.int32)
    dist = np.zeros(n)
    normals = np.zeros((n, 3))
    mujoco.mj_multiRay(
        model,
        data,
        origin,
        vec.reshape(-1),
        geomgroup,
        True,
        -1,
        geomid,
        dist,
        normals.reshape(-1),
        n,
        10.0,
    )
    return origin + vec * dist[:, None], dist, geomid, normals


def articulated_models(embodiment: Embodiment, tool: str, levels: int = 9) -> list[ToolModel]:
    """Tool models over the effector's physical range (`gripper_closed_m` -> the stroke); one
    model for a rigid tool. Levels below the closed opening would all look alike (the fingers
    stop there): a fit that slid among them would find no way back."""
    stroke = embodiment.gripper_stroke_m(tool)
    if stroke is None:
        return [ToolModel(embodiment, tool)]
    closed = embodiment.gripper_closed_m(tool)
    return [ToolModel(embodiment, tool, float(a)) for a in np.linspace(closed, stroke, levels)]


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
