"""The robot geometry that one arm moves, posed by its joints: the model the arm fits use.

`ArmModel` holds the arm's links, its tool and the static base (other arms' geoms are moved to
`HIDDEN_GROUP`, which rays and drawings skip), poses them by the arm's joint positions (rad) and
the tool's effector level, and gives the Jacobians (MuJoCo's `mj_jacSite` / `mj_jacBody`) of the
TCP, of points on the bodies and of the effector's opening. Frames: base frame, metres.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.solve.projection import draw_geoms
from tcidm_core.perception.solve.tool_model import DRAWN_GROUPS, ToolModel, cast_rays, in_subtree

HIDDEN_GROUP = 5
"""Geom group of the robot's geoms that are not part of the tracked arm (rays skip it)."""


class ArmModel:
    """The robot's geometry that one arm moves (its links, its tool, and the static base), posed
    by that arm's joint positions (rad) and the tool's effector level."""

    def __init__(self, embodiment: Embodiment, tool: str, tool_models: list[ToolModel]) -> None:
        robot = embodiment.robot_spec().compile()
        arm = embodiment.arm_for(tool)
        ids = [robot.joint(name).id for name in arm.joint_names]
        self.joint_index = np.array([embodiment.joint_names.index(j) for j in arm.joint_names])
        """Positions of this arm's joints in the embodiment's joint vector."""
        self.qadr = robot.jnt_qposadr[ids]
        self.dofadr = robot.jnt_dofadr[ids]
        self.lower, self.upper = robot.jnt_range[ids].T.copy()
        tool_root = robot.body(embodiment.tool_body(tool)).id
        self.tool_body = np.array([in_subtree(robot, b, tool_root) for b in range(robot.nbody)])
        """Per body: whether it belongs to the tool (the effector's subtree)."""
        allowed = set(ids)  # the arm's joints and the effector's
        for b in np.flatnonzero(self.tool_body):
            allowed |= set(range(robot.body_jntadr[b], robot.body_jntadr[b] + robot.body_jntnum[b]))
        include = [all(j in allowed for j in _path_joints(robot, b)) for b in range(robot.nbody)]
        self.geoms = [
            g
            for g in range(robot.ngeom)
            if include[robot.geom_bodyid[g]] and robot.geom_group[g] in DRAWN_GROUPS
        ]
        self.tool_geoms = [g for g in self.geoms if self.tool_body[robot.geom_bodyid[g]]]
        self.link_geoms = [g for g in self.geoms if not self.tool_body[robot.geom_bodyid[g]]]
        hidden = np.ones(robot.ngeom, bool)
        hidden[self.geoms] = False
        robot.geom_group[hidden] = HIDDEN_GROUP
        self.model = robot
        self.data = mujoco.MjData(robot)
        self.tcp_site = robot.site(arm.tcp_site).id
        self.level_qpos = [m.robot_qpos for m in tool_models]
        self.level_opening_m = np.array([float(m.aperture_m or 0.0) for m in tool_models])
        """Each level's effector opening (m; 0 for a rigid tool)."""
        self.level_spacing_m = float(np.ptp(self.level_opening_m)) / max(len(tool_models) - 1, 1)
        """The opening between neighbouring levels (m; 0 for a rigid tool)."""
        self._jacp = np.zeros((3, robot.nv))
        self._jacr = np.zeros((3, robot.nv))

    def set(self, q: np.ndarray, level: float) -> None:
        """Pose the model at arm joints `q` (rad) with the effector at `level`: a model level's
        index, or a fraction between two levels (their joint positions interpolated)."""
        i = min(int(level), len(self.level_qpos) - 1)
        f = float(level) - i
        qpos = self.level_qpos[i]
        if f > 1e-9 and i + 1 < len(self.level_qpos):
            qpos = (1.0 - f) * qpos + f * self.level_qpos[i + 1]
        self.data.qpos[:] = qpos
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def T_base_tcp(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self.tcp_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.tcp_site]
        return T

    def box(self, camera: PinholeCamera, margin_px: float) -> tuple[int, int, int, int] | None:
        """Pixel box (x0, y0, x1, y1) that holds the posed model (bounding spheres), grown by
        `margin_px`, clipped to the image; None when the model is behind the camera."""
        centres = self.data.geom_xpos[self.geoms]
        uv, z = camera.project(centres)
        if np.any(z <= 0.05):
            return None
        r = self.model.geom_rbound[self.geoms] * camera.K[0, 0] / z + margin_px
        x0, y0 = np.maximum(np.floor((uv - r[:, None]).min(0)).astype(int), 0)
        x1 = min(camera.width, int(np.ceil((uv[:, 0] + r).max())))
        y1 = min(camera.height, int(np.ceil((uv[:, 1] + r).max())))
        if x1 - x0 < 4 or y1 - y0 < 4:
            return None
        return int(x0), int(y0), x1, y1

    def mask(
        self,
        camera: PinholeCamera,
        box: tuple[int, int, int, int],
        supersample: int = 1,
        geoms: list[int] | None = None,
    ) -> np.ndarray:
        """Silhouette (uint8, 0/1) of the posed model's `geoms` (all by default) in `box`."""
        geoms = self.geoms if geoms is None else geoms
        return draw_geoms(self.model, self.data, geoms, camera, box, supersample)

    def raycast(
        self, camera: PinholeCamera, uv: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where pixel rays (N, 2) first hit the posed model: base-frame points (N, 3), body
        ids (N,; -1 for a miss) and base-frame surface normals (N, 3)."""
        groups = np.array([g in DRAWN_GROUPS for g in range(6)], np.uint8)
        X, dist, geomid, normals = cast_rays(self.model, self.data, camera, uv, groups)
        return X, np.where(dist > 0, self.model.geom_bodyid[np.maximum(geomid, 0)], -1), normals

    def tcp_jacobian(self) -> np.ndarray:
        """(6, n_joints): the TCP's linear (m/rad) over angular (rad/rad) velocity, base frame."""
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.tcp_site)
        return np.vstack([self._jacp[:, self.dofadr], self._jacr[:, self.dofadr]])

    def point_jacobians(self, X: np.ndarray, body: np.ndarray) -> np.ndarray:
        """(N, 3, n_joints) Jacobians of base-frame points X (N, 3) fixed on bodies `body`
        (N,) with respect to the arm's joints."""
        J = np.zeros((X.shape[0], 3, self.dofadr.size))
        for b in np.unique(body):
            rows = np.flatnonzero(body == b)
            mujoco.mj_jacBody(self.model, self.data, self._jacp, self._jacr, int(b))
            jp, jr = self._jacp[:, self.dofadr], self._jacr[:, self.dofadr]
            d = (X[rows] - self.data.xpos[b])[:, :, None]  # lever arms (R, 3, 1)
            w = jr[None]  # angular velocity per joint (1, 3, n): the point moves w x d
            J[rows, 0] = jp[0] + (w[:, 1] * d[:, 2] - w[:, 2] * d[:, 1])
            J[rows, 1] = jp[1] + (w[:, 2] * d[:, 0] - w[:, 0] * d[:, 2])
            J[rows, 2] = jp[2] + (w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0])
        return J

    def opening_jacobians(self, X: np.ndarray, body: np.ndarray, level: float) -> np.ndarray:
        """(N, 3) m per level: how base-frame points X (N, 3) fixed on bodies `body` (N,) move as
        the effector's level (a fractional model level, `set`) grows; zero off its moving parts.
        Leaves the model posed as it was."""
        top = len(self.level_qpos) - 1
        if top == 0:
            return np.zeros_like(X)
        step = 0.05 if level + 0.05 <= top else -0.05
        q = self.data.qpos[self.qadr].copy()
        p, R = self.data.xpos[body].copy(), self.data.xmat[body].reshape(-1, 3, 3).copy()
        self.set(q, level + step)
        p2, R2 = self.data.xpos[body], self.data.xmat[body].reshape(-1, 3, 3)
        local = np.einsum("nji,nj->ni", R, X - p)  # R^T (X - p): in the body's frame
        moved = np.einsum("nij,nj->ni", R2, local) + p2
        self.set(q, level)
        return (moved - X) / step


def huber_weights(residual: np.ndarray, knee: float) -> np.ndarray:
    """Iteratively reweighted least-squares weights (N,) of the Huber loss: 1 within `knee` of
    zero, knee / |residual| beyond (a residual's pull stops growing past the knee)."""
    return np.minimum(1.0, knee / np.maximum(np.abs(residual), 1e-12))


def _path_joints(model: mujoco.MjModel, body: int) -> list[int]:
    joints: list[int] = []
    while body > 0:
        joints += range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
        body = model.body_parentid[body]
    return joints
