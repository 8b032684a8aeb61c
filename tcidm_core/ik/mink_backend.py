"""mink backend: differential QP IK on the MuJoCo model that is simulated.

One QP per iteration holds a `FrameTask` for every tool site (a dual-arm robot solves both TCPs
together), a `PostureTask` towards the home posture, the joint position limits and the joint velocity
limits, and optionally a `CollisionAvoidanceLimit` between given geom groups. Waypoint k gets `IKSettings.iterations` QP iterations, each integrated over
`dt_s[k] / iterations`, so the summed step stays within `v_max * dt_s[k]`.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import mink
import mujoco
import numpy as np
from mink.exceptions import NoSolutionFound
from mink.lie import SE3

from tcidm_core.errors import IKError
from tcidm_core.ik.base import ArmLimits, IKSettings, active_frames

VELOCITY_MARGIN = 1e-6
"""Relative margin below the velocity limit given to the QP, so that a step at the limit never
reads as a violation once round-off is added (`enforce_limits` would then flag it as clamped)."""

_ARM_JOINT_TYPES = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


def poses_to_wxyz_xyz(T: np.ndarray) -> np.ndarray:
    """(N, 4, 4) homogeneous poses -> (N, 7) `wxyz_xyz` rows (mink's SE3 layout)."""
    out = np.empty((T.shape[0], 7))
    for k in range(T.shape[0]):
        mujoco.mju_mat2Quat(out[k, :4], np.ascontiguousarray(T[k, :3, :3]).reshape(9))
    out[:, 4:] = T[:, :3, 3]
    return out


class MinkIK:
    """`IKBackend` on an MjModel whose joints are exactly the arm joints; `frames` are site names.

    `solve_raw` may get targets for a subset of `frames`; the other sites are then left free.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        joint_names: Sequence[str],
        frames: Sequence[str],
        settings: IKSettings,
        limits: ArmLimits,
        q_home: np.ndarray,
        collision_pairs: Sequence[tuple[Sequence[int | str], Sequence[int | str]]] = (),
        collision_min_distance_m: float = 0.01,
        collision_detection_distance_m: float = 0.05,
    ) -> None:
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self.frames: tuple[str, ...] = tuple(frames)
        self.settings = settings
        self.limits = limits
        model_joints = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        unknown = [name for name in self.joint_names if name not in model_joints]
        if unknown:
            raise IKError(f"MinkIK: unknown joint(s) {unknown}; the model has {model_joints}")
        extra = [name for name in model_joints if name not in self.joint_names]
        if extra:
            raise IKError(
                f"MinkIK: the model has joints {extra} that are not in joint_names "
                f"{list(self.joint_names)}; pass a model of the arm joints only"
            )
        if tuple(limits.joint_names) != self.joint_names:
            raise IKError(
                f"MinkIK: limits are for joints {list(limits.joint_names)}, "
                f"expected {list(self.joint_names)}"
            )
        model_sites = _names(model, mujoco.mjtObj.mjOBJ_SITE, model.nsite)
        unknown = [name for name in self.frames if name not in model_sites]
        if unknown or not self.frames:
            raise IKError(f"MinkIK: unknown site(s) {unknown or []}; the model has {model_sites}")
        joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joint_names]
        for name, jid in zip(self.joint_names, joint_ids):
            if int(model.jnt_type[jid]) not in _ARM_JOINT_TYPES:
                raise IKError(f"MinkIK: joint {name!r} is not a hinge or slide joint")

        # A private copy whose joint ranges are the arm limits, so that mink's ConfigurationLimit
        # enforces exactly the limits the trajectory is checked against.
        self.model: mujoco.MjModel = copy.deepcopy(model)
        self._qpos_adr = np.array([model.jnt_qposadr[j] for j in joint_ids], dtype=np.intp)
        for i, jid in enumerate(joint_ids):
            self.model.jnt_range[jid] = (limits.lower[i], limits.upper[i])
            self.model.jnt_limited[jid] = 1
        self._site_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in frames]

        self._q_home = self._to_qpos(np.asarray(q_home, dtype=np.float64))
        self.configuration = mink.Configuration(self.model, self._q_home)
        self.frame_tasks = {
            site: mink.FrameTask(
                frame_name=site,
                frame_type="site",
                position_cost=settings.position_cost,
                orientation_cost=settings.orientation_cost,
                lm_damping=settings.lm_damping,
            )
            for site in self.frames
        }
        self.posture_task = mink.PostureTask(self.model, cost=settings.posture_cost)
        self.posture_task.set_target(self._q_home)
        velocity_rad_s = limits.velocity * (1.0 - VELOCITY_MARGIN)
        self._position_limit = mink.ConfigurationLimit(self.model)
        self._velocity_limit = mink.VelocityLimit(
            self.model, {name: float(v) for name, v in zip(self.joint_names, velocity_rad_s)}
        )
        self._tracking_limits: list[mink.Limit] = [self._position_limit, self._velocity_limit]
        self._free_limits: list[mink.Limit] = [self._position_limit]
        if collision_pairs:
            # Geom groups kept at least `collision_min_distance_m` apart (e.g. two arms' tools).
            collision = mink.CollisionAvoidanceLimit(
                self.model,
                [(list(a), list(b)) for a, b in collision_pairs],
                minimum_distance_from_collisions=collision_min_distance_m,
                collision_detection_distance=collision_detection_distance_m,
            )
            self._tracking_limits.append(collision)
            self._free_limits.append(collision)
        self._fk_data = mujoco.MjData(self.model)

    # -- joint vector <-> qpos -------------------------------------------------------------

    def _to_qpos(self, q: np.ndarray) -> np.ndarray:
        if q.shape != (len(self.joint_names),):
            raise IKError(f"MinkIK: expected {len(self.joint_names)} joint values, got {q.shape}")
        qpos = self.model.qpos0.copy()
        qpos[self._qpos_adr] = q
        return qpos

    # -- IKBackend -------------------------------------------------------------------------

    def fk(self, q: np.ndarray) -> dict[str, np.ndarray]:
        data = self._fk_data
        data.qpos[self._qpos_adr] = q
        mujoco.mj_kinematics(self.model, data)
        poses: dict[str, np.ndarray] = {}
        for site, sid in zip(self.frames, self._site_ids):
            T = np.eye(4)
            T[:3, :3] = data.site_xmat[sid].reshape(3, 3)
            T[:3, 3] = data.site_xpos[sid]
            poses[site] = T
        return poses

    def solve_raw(
        self,
        targets: dict[str, np.ndarray],
        dt_s: np.ndarray,
        q_start: np.ndarray,
    ) -> np.ndarray:
        active = active_frames("MinkIK", "site", self.frames, targets)
        tasks: list[mink.Task] = [self.frame_tasks[site] for site in active]
        tasks.append(self.posture_task)
        T_goal = [np.asarray(targets[site], dtype=np.float64) for site in active]
        goals = [poses_to_wxyz_xyz(T) for T in T_goal]
        goal_pos = [T[:, :3, 3] for T in T_goal]
        goal_rot = [T[:, :3, :3] for T in T_goal]
        site_ids = [self._site_ids[self.frames.index(site)] for site in active]

        n = int(dt_s.shape[0])
        q_out = np.empty((n, len(self.joint_names)))
        q0 = np.clip(np.asarray(q_start, dtype=np.float64), self.limits.lower, self.limits.upper)
        cfg = self.configuration
        cfg.update(self._to_qpos(q0))
        data = cfg.data
        settings = self.settings
        cos_tol = np.cos(settings.rot_tol_rad)

        def within_tolerance(k: int) -> bool:
            for sid, p, R in zip(site_ids, goal_pos, goal_rot):
                if np.linalg.norm(p[k] - data.site_xpos[sid]) > settings.pos_tol_m:
                    return False
                # trace(R_target^T R) = sum of the elementwise product.
                cos = 0.5 * (float(np.vdot(R[k], data.site_xmat[sid].reshape(3, 3))) - 1.0)
                if cos < cos_tol:
                    return False
            return True

        for k in range(n):
            for site, goal in zip(active, goals):
                self.frame_tasks[site].transform_target_to_world = SE3(wxyz_xyz=goal[k])
            dt = float(dt_s[k])
            if k == 0 and dt == 0.0:
                # Free start: no velocity limit, converge (or give up) before tracking begins.
                for _ in range(settings.start_iterations):
                    if within_tolerance(0) or not self._step(tasks, 1.0, self._free_limits):
                        break
            elif dt > 0.0:
                step_dt = dt / settings.iterations
                for _ in range(settings.iterations):
                    if not self._step(tasks, step_dt, self._tracking_limits):
                        break
            q_out[k] = data.qpos[self._qpos_adr]
        return q_out

    def _step(self, tasks: list[mink.Task], dt: float, limits: list[mink.Limit]) -> bool:
        """One QP iteration integrated over `dt` seconds; False when the QP had no solution."""
        try:
            velocity = mink.solve_ik(
                self.configuration,
                tasks,
                dt,
                solver=self.settings.solver,
                damping=self.settings.damping,
                limits=limits,
            )
        except NoSolutionFound:
            return False
        self.configuration.integrate_inplace(velocity, dt)
        return True
