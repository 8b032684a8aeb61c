"""Meta-World environments, their scripted experts and their cameras.

`make_env(task, seed)` builds the goal-observable environment of `task` (e.g. ``"reach-v3"``) whose
object and goal placement is drawn from `seed` (the same seed gives the same scene), with the
MuJoCo 4 shim installed. Meta-World's world frame is the robot's base frame (its `base` body
sits at the origin). A control step is `frame_skip` (5) physics steps of 2.5 ms: 80 Hz.

Cameras: Meta-World's corner cameras are mounted with their image "up" pointing at the floor, so
their renders come out upside down. `EnvCamera` turns such a camera half a turn about its
optical axis and its frames with it (rows and columns reversed): a proper rigid camera, K as
MuJoCo renders (principal point W/2 - 0.5, H/2 - 0.5), OpenCV axes = MuJoCo axes x diag(1,-1,-1).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from tcidm_core.camera import CV_FROM_MUJOCO, PinholeCamera
from tcidm_core.errors import ConfigError
from tcidm_core.metaworld import require
from tcidm_core.metaworld.tasks import difficulty

CONTROL_HZ = 80.0
CAMERAS = ("corner", "corner2", "corner3", "corner4", "topview", "behindGripper", "gripperPOV")
FAR_M = 4.0
"""Depth beyond this (m) is invalid (0): the floor's far side and the sky."""
HALF_TURN = np.diag([-1.0, -1.0, 1.0])
NO_SITES = mujoco.MjvOption()
NO_SITES.sitegroup[:] = 0
"""Depth renders draw the geoms only."""


def make_env(task: str, seed: int) -> Any:
    """Meta-World's goal-observable environment of `task`, its scene drawn from `seed`."""
    difficulty(task)
    metaworld = require()
    cls = metaworld.ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{task}-goal-observable"]
    env = cls(seed=seed)
    env.reset()
    return env


def expert_policy(task: str) -> Any:
    """Meta-World's scripted policy of `task` (`get_action(obs) -> action`)."""
    require()
    from metaworld.policies import ENV_POLICY_MAP

    policy: Any = ENV_POLICY_MAP[task]
    return policy()


class EnvCamera:
    """One of the environment's cameras as a `PinholeCamera` and a renderer of RGB and z-depth
    (m) frames in that camera's convention (upright)."""

    def __init__(self, env: Any, name: str, width: int, height: int) -> None:
        model, data = env.model, env.data
        if name not in CAMERAS:
            raise ConfigError(f"unknown Meta-World camera {name!r}; valid: {list(CAMERAS)}")
        cam = model.camera(name).id
        mujoco.mj_forward(model, data)
        R_mj = data.cam_xmat[cam].reshape(3, 3)
        self.flip = bool(R_mj[2, 1] < 0.0)  # image up points down: turn half about the axis
        R_cv = R_mj @ CV_FROM_MUJOCO @ (HALF_TURN if self.flip else np.eye(3))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R_cv, data.cam_xpos[cam]
        self.name = name
        self.camera = PinholeCamera.from_fovy(width, height, float(model.cam_fovy[cam]), T)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        # No multisampling: 2-4x faster on a CPU renderer; the physics is untouched.
        model.vis.quality.offsamples = 0
        self.renderer = mujoco.Renderer(model, height, width)
        self._cam = cam

    def _oriented(self, image: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(image[::-1, ::-1]) if self.flip else image

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        self.renderer.update_scene(data, camera=self._cam)
        return self._oriented(self.renderer.render())

    def depth_m(self, data: mujoco.MjData) -> np.ndarray:
        """z-depth (m, float32) of the geoms, 0 where invalid (beyond `FAR_M`); sites (the goal
        marker, the fingertip dots) are markers, not surfaces a depth camera sees."""
        self.renderer.update_scene(data, camera=self._cam, scene_option=NO_SITES)
        self.renderer.enable_depth_rendering()
        depth = self.renderer.render().astype(np.float32)
        self.renderer.disable_depth_rendering()
        depth[depth >= FAR_M] = 0.0
        return self._oriented(depth)

    def close(self) -> None:
        self.renderer.close()


def tcp_pose(env: Any, T_hand_tcp: np.ndarray) -> np.ndarray:
    """The TCP's pose (4x4, base frame, m) in the environment: `hand` body pose x `T_hand_tcp`."""
    T = np.eye(4)
    body = env.data.body("hand")
    T[:3, :3], T[:3, 3] = body.xmat.reshape(3, 3), body.xpos
    return T @ T_hand_tcp


def arm_q(env: Any, joint_names: tuple[str, ...]) -> np.ndarray:
    return np.array([env.data.joint(j).qpos[0] for j in joint_names])
