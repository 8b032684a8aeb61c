"""Cross-embodiment on Meta-World: a ToolPlan of the Sawyer executed by another arm in the task.

The task's environment is built and reset by Meta-World (its objects, the seed's placement, the
goal and its success function). Its scene MJCF is then recompiled without the Sawyer (the
`base` subtree, the `mocap` body, their weld and finger actuators) and with the embodiment's
`robot_spec` attached at `T_world_base`; the scene's state after the reset (object joints,
body, site and geom poses the reset moved) is copied by name. Meta-World's success code reads
the hand through fixed names, so they are put on the new gripper:
- sites `rightEndEffector` / `leftEndEffector` on the pads (their mean is `env.tcp_center`);
- bodies `rightpad` / `leftpad`, `rightclaw` / `leftclaw` on the pads and `hand` on the gripper
  base; the pad collision geoms are renamed `rightpad_geom` / `leftpad_geom`.
The environment then holds the new model and data (`env.model`, `env.data`), so that its own
`_get_obs` and `evaluate_state` read the new robot (`cross_replay.py` runs it); the physics
(timestep, frame skip, contacts) is Meta-World's, except the integrator: implicit-fast, which the
arm's stiff critically damped joint servos need at Meta-World's 2.5 ms step.

Frames: Meta-World's world frame is the Sawyer's base frame; the arm's base sits at
`T_world_base` (m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.metaworld.env import make_env

SAWYER_ROOTS = ("base", "mocap")
"""Top-level bodies of Meta-World's Sawyer (`xyz_base.xml`): the arm on its pedestal, the mocap."""
PREFIX = "robot/"
"""Name prefix of the attached robot."""
BASE_POS_M = np.array([0.0, 0.15, 0.0])
"""The arm's base in Meta-World's world (m): on the table's centre line, 0.45 m in front of the
Sawyer's usual hand start (0, 0.6, 0.2), facing +y (the table)."""
BASE_YAW_RAD = np.pi / 2
QPOS_SIZE = {int(mujoco.mjtJoint.mjJNT_FREE): 7, int(mujoco.mjtJoint.mjJNT_BALL): 4}
DOF_SIZE = {int(mujoco.mjtJoint.mjJNT_FREE): 6, int(mujoco.mjtJoint.mjJNT_BALL): 3}


def T_world_base(pos_m: np.ndarray = BASE_POS_M, yaw_rad: float = BASE_YAW_RAD) -> np.ndarray:
    """The arm's base pose in Meta-World's world frame (4x4, m): `pos_m`, turned `yaw_rad`
    about z (its x axis along world +y for the default pi/2)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = pos_m
    return T


@dataclass(frozen=True)
class Gripper:
    """Where Meta-World's hand names go on the robot (names inside its `robot_spec`): the pad
    bodies (right, left), their collision geoms and the gripper's base body."""

    pad_bodies: tuple[str, str]
    pad_geoms: tuple[str, str]
    pad_sites: tuple[str, str]
    hand_body: str


GRIPPERS = {
    "franka_2f85": Gripper(
        pad_bodies=("gripper/right_finger", "gripper/left_finger"),
        pad_geoms=("gripper/right_pad_collision", "gripper/left_pad_collision"),
        pad_sites=("gripper/right_pad", "gripper/left_pad"),
        hand_body="gripper/base",
    )
}


def gripper_of(embodiment: Embodiment) -> Gripper:
    if embodiment.name not in GRIPPERS:
        raise ConfigError(
            f"cross-embodiment Meta-World: no hand mapping for {embodiment.name!r}; "
            f"valid: {sorted(GRIPPERS)}"
        )
    return GRIPPERS[embodiment.name]


def _subtree(body: Any) -> list[Any]:
    out = [body]
    for child in body.bodies:
        out.extend(_subtree(child))
    return out


def remove_sawyer(spec: mujoco.MjSpec) -> None:
    """Delete the Sawyer from Meta-World's scene spec: its bodies (with their joints, geoms,
    sites and cameras), the actuators on its joints and the equalities on its bodies."""
    bodies = [b for root in SAWYER_ROOTS for b in _subtree(spec.body(root))]
    body_names = {b.name for b in bodies}
    joint_names = {j.name for b in bodies for j in b.joints}
    for act in list(spec.actuators):
        if act.target in joint_names:
            spec.delete(act)
    for eq in list(spec.equalities):
        if eq.name1 in body_names or eq.name2 in body_names:
            spec.delete(eq)
    for ex in list(spec.excludes):
        if ex.bodyname1 in body_names or ex.bodyname2 in body_names:
            spec.delete(ex)
    for root in SAWYER_ROOTS:
        spec.delete(spec.body(root))


def _add_hand_names(spec: mujoco.MjSpec, gripper: Gripper) -> None:
    """Meta-World's hand names on the attached gripper (see the module docstring)."""
    sides = ("right", "left")
    for side, body, geom, site in zip(
        sides, gripper.pad_bodies, gripper.pad_geoms, gripper.pad_sites, strict=True
    ):
        pad = spec.body(PREFIX + body)
        pos = spec.site(PREFIX + site).pos
        pad.add_site(name=f"{side}EndEffector", pos=pos, size=[0.003] * 3, group=4)
        pad.add_body(name=f"{side}pad", pos=pos)
        pad.add_body(name=f"{side}claw", pos=pos)
        spec.geom(PREFIX + geom).name = f"{side}pad_geom"
    spec.body(PREFIX + gripper.hand_body).add_body(name="hand")


def scene_spec(env: Any, embodiment: Embodiment, T_base: np.ndarray) -> mujoco.MjSpec:
    """Meta-World's scene of `env` (its task MJCF, unmodified) with the Sawyer replaced by
    `embodiment`'s robot at `T_base` (world frame, m)."""
    spec = mujoco.MjSpec.from_file(env.fullpath)
    for key in list(spec.keys):
        spec.delete(key)
    remove_sawyer(spec)
    robot = embodiment.robot_spec()
    for key in list(robot.keys):
        robot.delete(key)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, T_base[:3, :3].reshape(-1))
    frame = spec.worldbody.add_frame(pos=T_base[:3, 3], quat=quat)
    spec.attach(robot, frame=frame, prefix=PREFIX)
    _add_hand_names(spec, gripper_of(embodiment))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    return spec


def _copy_scene_state(
    src: tuple[mujoco.MjModel, mujoco.MjData], dst: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    """The scene's state by name (robot names excluded): joint positions and velocities, mocap
    poses, and the body, site and geom poses a reset may have moved in the model."""
    m0, d0 = src
    m1, d1 = dst
    robot = {int(m1.body_rootid[b]) for b in range(m1.nbody) if m1.body(b).name.startswith(PREFIX)}

    def scene(body: int) -> bool:
        return int(m1.body_rootid[body]) not in robot

    for obj, n, body_of, pos, quat in (
        (mujoco.mjtObj.mjOBJ_BODY, m1.nbody, np.arange(m1.nbody), "body_pos", "body_quat"),
        (mujoco.mjtObj.mjOBJ_SITE, m1.nsite, m1.site_bodyid, "site_pos", "site_quat"),
        (mujoco.mjtObj.mjOBJ_GEOM, m1.ngeom, m1.geom_bodyid, "geom_pos", "geom_quat"),
    ):
        for i in range(n):
            name = mujoco.mj_id2name(m1, obj, i)
            j = mujoco.mj_name2id(m0, obj, name) if name and scene(body_of[i]) else -1
            if j >= 0 and (obj != mujoco.mjtObj.mjOBJ_BODY or m0.body_mocapid[j] < 0):
                getattr(m1, pos)[i] = getattr(m0, pos)[j]
                getattr(m1, quat)[i] = getattr(m0, quat)[j]
    # Joints in tree order: the scene's own (some unnamed) in the same order in both models.
    sawyer = {m0.body(r).id for r in SAWYER_ROOTS}
    j0 = [j for j in range(m0.njnt) if m0.body_rootid[m0.jnt_bodyid[j]] not in sawyer]
    j1 = [j for j in range(m1.njnt) if scene(m1.jnt_bodyid[j])]
    if len(j0) != len(j1):
        raise ConfigError(f"scene joints differ: {len(j0)} in Meta-World's model, {len(j1)} here")
    for i, j in zip(j1, j0, strict=True):
        size = QPOS_SIZE.get(int(m1.jnt_type[i]), 1)
        dof = DOF_SIZE.get(int(m1.jnt_type[i]), 1)
        a1, a0 = m1.jnt_qposadr[i], m0.jnt_qposadr[j]
        d1.qpos[a1 : a1 + size] = d0.qpos[a0 : a0 + size]
        v1, v0 = m1.jnt_dofadr[i], m0.jnt_dofadr[j]
        d1.qvel[v1 : v1 + dof] = d0.qvel[v0 : v0 + dof]
    for i in range(m1.nbody):
        k = m1.body_mocapid[i]
        if k >= 0:
            j = m0.body(m1.body(i).name).id
            d1.mocap_pos[k] = d0.mocap_pos[m0.body_mocapid[j]]
            d1.mocap_quat[k] = d0.mocap_quat[m0.body_mocapid[j]]


@dataclass(frozen=True)
class CrossScene:
    """A Meta-World environment whose `model` / `data` hold `embodiment` instead of the Sawyer."""

    env: Any
    embodiment: Embodiment
    T_world_base: np.ndarray

    @property
    def model(self) -> mujoco.MjModel:
        return self.env.model

    @property
    def data(self) -> mujoco.MjData:
        return self.env.data

    def tcp_world(self, tool: str) -> np.ndarray:
        """The robot's TCP site position in the world frame (m)."""
        site = PREFIX + self.embodiment.arm_for(tool).tcp_site
        return np.asarray(self.data.site(site).xpos, dtype=np.float64).copy()


def cross_scene(
    task: str,
    seed: int,
    embodiment: Embodiment,
    q0: np.ndarray,
    T_base: np.ndarray | None = None,
) -> CrossScene:
    """Meta-World's `task` / `seed`, reset by Meta-World, with the Sawyer replaced by
    `embodiment` at `T_base` (default `T_world_base()`), its arm at `q0` (rad) and its
    gripper open; the environment's cached start values (`init_tcp`, pads) are re-read."""
    T_base = T_world_base() if T_base is None else T_base
    env = make_env(task, seed)
    env.reset()
    model = scene_spec(env, embodiment, T_base).compile()
    data = mujoco.MjData(model)
    _copy_scene_state((env.model, env.data), (model, data))
    q0 = embodiment.check_q(q0)
    for name, value in zip(embodiment.joint_names, q0, strict=True):
        data.qpos[model.joint(PREFIX + name).qposadr[0]] = value
        data.ctrl[model.actuator(PREFIX + name).id] = value
    for tool in embodiment.config.tools:
        stroke = embodiment.gripper_stroke_m(tool)
        if stroke is not None:
            for name, ctrl in embodiment.aperture_ctrl(tool, np.array([stroke])).items():
                data.ctrl[model.actuator(PREFIX + name).id] = ctrl[0]
    mujoco.mj_forward(model, data)
    env.model, env.data = model, data
    env.init_tcp = env.tcp_center
    env.init_left_pad = env.get_body_com("leftpad")
    env.init_right_pad = env.get_body_com("rightpad")
    return CrossScene(env, embodiment, T_base)
