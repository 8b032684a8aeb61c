"""The Sawyer of Meta-World as a stand-alone MjSpec, read from the installed package's assets.

Meta-World's arm (`objects/assets/xyz_base.xml`) is mocap-driven: its `hand` body is welded to a
mocap body that the environment's actions move. For IK, perception and plain MuJoCo replay this
module builds the arm alone (no mocap, no weld, no scene) in Meta-World's world frame, which is
the robot's base frame (`base` sits at the origin), and adds:
- a `tcp` site on `hand` midway between the fingertip sites (`rightEndEffector`,
  `leftEndEffector`, 0.045 m along the fingers), +z the fingers' direction (the hand's +x, out of
  the tool), +y the closing direction (the hand's +y, the fingers slide along it);
- position servos on the arm joints `right_j0`-`right_j6` (gravity compensated);
- the finger position actuators `r_close` / `l_close` as Meta-World declares them (kp 400,
  ctrl -1..1, a target in metres of slide), with finger damping 100 instead of 1000 so that a
  commanded opening settles in 0.25 s (a time constant of damping / kp) in this model.
Geoms Meta-World leaves transparent (alpha 0: coarse collision stand-ins) go to group 3, so that
silhouettes and ray casts see only what the camera sees.
"""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np

from tcidm_core.metaworld import assets_dir

JOINTS = tuple(f"right_j{i}" for i in range(7))
FINGER_JOINTS = ("r_close", "l_close")
HAND_BODY = "hand"
TOOL_BODY = "right_l6"
"""The last arm link: it moves rigidly with the TCP and carries the gripper."""
TCP_IN_HAND_M = np.array([0.045, 0.0, 0.0])
"""TCP in the `hand` frame (m): Meta-World's fingertip sites sit 0.045 m along the fingers."""
R_HAND_TCP = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
"""TCP axes in the `hand` frame: x = -hand z, y = hand y (closing), z = hand x (approach)."""
HOME_Q = np.array([1.8863, -0.5812, -0.9708, 1.6416, 0.9354, 1.0412, 2.2911])
"""Home posture (rad): the arm as Meta-World's reset leaves it with the hand at its usual start
(0, 0.6, 0.2) m (measured in reach-v3, seed 0)."""
ARM_KP = np.array([3000.0, 3000.0, 2000.0, 2000.0, 1000.0, 1000.0, 500.0])
"""Position-servo stiffness per arm joint (N m / rad), critically damped."""
FINGER_KP = 400.0
"""Meta-World's finger actuator gain (N/m)."""
FINGER_DAMPING = 100.0
HIDDEN_GROUP = 3


def _xml() -> str:
    root = assets_dir()
    return f"""<mujoco model="sawyer_metaworld">
  <compiler meshdir="{root / "sawyer_xyz"}" angle="radian"/>
  <include file="{root / "objects" / "assets" / "xyz_base_dependencies.xml"}"/>
  <worldbody><include file="{root / "objects" / "assets" / "xyz_base.xml"}"/></worldbody>
</mujoco>"""


@lru_cache(maxsize=1)
def _base_xml() -> str:
    return _xml()


def sawyer_spec(arm_only: bool = False) -> mujoco.MjSpec:
    """The Sawyer with its `tcp` site and actuators; `arm_only`: the fingers welded in place (no
    finger joints, no actuators), the IK model."""
    spec = mujoco.MjSpec.from_string(_base_xml())
    spec.modelname = "sawyer_metaworld"
    spec.delete(spec.body("mocap"))
    for cam in list(spec.cameras):  # cameras belong to the scene
        spec.delete(cam)
    for geom in spec.geoms:
        if geom.rgba[3] == 0.0:
            geom.group = HIDDEN_GROUP
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R_HAND_TCP.reshape(-1))
    spec.body(HAND_BODY).add_site(
        name="tcp", pos=TCP_IN_HAND_M, quat=quat, size=[0.004] * 3, rgba=[1, 0, 0, 0.6], group=3
    )
    for body in spec.bodies:
        body.gravcomp = 1.0
    if arm_only:
        for name in FINGER_JOINTS:
            spec.delete(spec.joint(name))
    else:
        for name in FINGER_JOINTS:
            joint = spec.joint(name)
            joint.damping = np.full_like(np.atleast_1d(joint.damping), FINGER_DAMPING)
            joint.armature = 1.0
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=FINGER_KP)
            act.ctrlrange = [-1.0, 1.0]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        for i, name in enumerate(JOINTS):
            joint = spec.joint(name)
            act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=ARM_KP[i], dampratio=1.0)
            act.ctrlrange = joint.range
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.armature = 0.1
    model = spec.compile()
    qpos = model.qpos0.copy()
    for i, name in enumerate(JOINTS):
        qpos[model.joint(name).qposadr[0]] = HOME_Q[i]
    if arm_only:
        spec.add_key(name="home", qpos=qpos)
    else:
        ctrl = np.zeros(model.nu)
        for i, name in enumerate(JOINTS):
            ctrl[model.actuator(name).id] = HOME_Q[i]
        spec.add_key(name="home", qpos=qpos, ctrl=ctrl)
    return spec


def T_hand_tcp() -> np.ndarray:
    """The `tcp` site's pose in the `hand` body frame (4x4, m)."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R_HAND_TCP, TCP_IN_HAND_M
    return T
