"""Effector joints at each waypoint's commands: a gripper at the plan's aperture, a hand's fingers
at their retargeted commands (`[collision].effector_at_plan`).

The JointPlan's effector actuators (those not among the arm's) get `ctrl[k]`; the effector's
joints settle where its servos and couplings hold them, with gravity and contacts off and the arm
held at `home`. The check then sees the fingers where the commands put them, not where an object
would stop them: a gripper closing on an obstacle goes into it. Commands equal to within
`CTRL_STEP` of each actuator's range settle once, in plan order, each from the previous state.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tcidm_core.collision.world import robot_data_at
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import JointMismatchError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.mujoco_errors import compile_spec

CTRL_STEP = 0.005
"""Commands closer than this fraction of an actuator's range share one settled pose."""
SETTLE_S = 1.0
"""At most this long (s, simulated) for the effector to settle at one command."""
SETTLED_RAD_S = 1e-3
"""The effector has settled when no joint of it moves faster than this (rad/s or m/s)."""


@dataclass(frozen=True)
class EffectorPoses:
    """Effector joints' qpos addresses (M,) and their values (N, M) at each waypoint."""

    joint_names: tuple[str, ...]
    qpos: np.ndarray

    def qposadr(self, model: mujoco.MjModel) -> np.ndarray:
        """The addresses of `joint_names` in `model` (which may hold more than the robot)."""
        return np.array([model.joint(j).qposadr[0] for j in self.joint_names], dtype=int)


def effector_poses(embodiment: Embodiment, plan: JointPlan) -> EffectorPoses | None:
    """The effector joints at each waypoint of `plan` (see the module); None when the plan has
    no effector command."""
    arm = set(embodiment.arm_actuator_names)
    columns = [i for i, a in enumerate(plan.actuator_names) if a not in arm]
    if not columns:
        return None
    model = compile_spec(embodiment.robot_spec(), f"{embodiment.name}: the effector poses")
    model.opt.gravity[:] = 0.0
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data, arm_qadr = robot_data_at(model, plan.joint_names)
    home_qpos, home_qvel = data.qpos.copy(), data.qvel.copy()
    arm_dofs = np.array([model.joint(j).dofadr[0] for j in plan.joint_names], dtype=int).reshape(-1)
    known = {model.actuator(a).name for a in range(model.nu)}
    unknown = [plan.actuator_names[i] for i in columns if plan.actuator_names[i] not in known]
    if unknown:
        raise JointMismatchError(
            f"joint plan: effector actuator(s) {unknown} are not {embodiment.name}'s; expected "
            f"some of {sorted(known - arm)}"
        )
    actuators = np.array([model.actuator(plan.actuator_names[i]).id for i in columns])
    moving = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    names = [
        model.joint(j).name
        for j in range(model.njnt)
        if int(model.jnt_type[j]) in moving and model.joint(j).name not in plan.joint_names
    ]
    qadr = np.array([model.joint(n).qposadr[0] for n in names], dtype=int)
    dofs = np.array([model.joint(n).dofadr[0] for n in names], dtype=int)
    span = np.ptp(model.actuator_ctrlrange[actuators], axis=1)
    step = CTRL_STEP * np.where(span > 0, span, 1.0)
    ctrl = plan.ctrl[:, columns]
    out = np.zeros((plan.n_waypoints, len(names)))
    settled: dict[tuple[int, ...], np.ndarray] = {}
    n_steps = max(1, int(SETTLE_S / model.opt.timestep))
    for k in range(plan.n_waypoints):
        key = tuple(np.round(ctrl[k] / step).astype(int).tolist())
        if key not in settled:
            data.ctrl[actuators] = ctrl[k]
            for i in range(n_steps):
                mujoco.mj_step(model, data)
                data.qpos[arm_qadr], data.qvel[arm_dofs] = home_qpos[arm_qadr], home_qvel[arm_dofs]
                if i % 10 == 9 and np.abs(data.qvel[dofs]).max(initial=0.0) < SETTLED_RAD_S:
                    break
            settled[key] = data.qpos[qadr].copy()
        out[k] = settled[key]
    return EffectorPoses(tuple(names), out)
