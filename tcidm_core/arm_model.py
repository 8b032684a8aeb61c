"""Simulation parts shared by arm plugins whose MjSpec comes from a URDF (`mjspec_from_urdf`).

`add_position_servos` makes such a spec a position-controlled arm the way robot controllers run
one: gravity compensated, one position servo per joint (actuator named like the joint), and the
keyframe `home` (docs/design.md §7). `attach_effector` mounts a gripper or hand MJCF on such an
arm and `set_home` rebuilds `home` for the whole robot: the recipe every plugin with an effector
otherwise writes (the arm's keyframe knows nothing of the effector's joints, nor the effector's of
the arm's).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from tcidm_core.errors import JointMismatchError


def add_position_servos(
    spec: mujoco.MjSpec,
    joint_names: Sequence[str],
    home_q: np.ndarray,
    kp: np.ndarray,
    effort_nm: np.ndarray,
    *,
    dampratio: float = 1.0,
    armature: float = 0.0,
) -> None:
    """Gravity-compensate every body, add one position servo per joint and keyframe `home`.

    Each actuator `name` targets joint `name` with stiffness `kp[i]` (N m / rad), damping at
    `dampratio` (1: critically damped, so the servo does not lag), its control range the joint
    range (rad) and its force limited to `effort_nm[i]` (N m); `armature` (kg m^2) is the rotor
    inertia added to each joint. `home` holds `home_q` (rad) in qpos and ctrl, so the spec must be
    the arm alone: exactly `joint_names`, in order, and no other actuator.
    """
    names = tuple(joint_names)
    spec_joints = tuple(j.name for j in spec.joints)
    if spec_joints != names or len(spec.actuators) != 0:
        raise JointMismatchError(
            f"add_position_servos: expected an arm-only spec with joints {list(names)} and no "
            f"actuators, got joints {list(spec_joints)} and {len(spec.actuators)} actuator(s)"
        )
    home_q, kp, effort_nm = (np.asarray(a, dtype=np.float64) for a in (home_q, kp, effort_nm))
    for what, values in (("home_q", home_q), ("kp", kp), ("effort_nm", effort_nm)):
        if values.shape != (len(names),):
            raise JointMismatchError(
                f"add_position_servos: {what} has shape {values.shape}, expected ({len(names)},)"
            )
    for body in spec.bodies:
        body.gravcomp = 1.0
    for i, name in enumerate(names):
        joint = spec.joint(name)
        joint.armature = armature
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp[i], dampratio=dampratio)
        act.ctrlrange = joint.range
        act.forcerange = [-effort_nm[i], effort_nm[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    spec.add_key(name="home", qpos=home_q, ctrl=home_q)


def attach_effector(
    spec: mujoco.MjSpec, effector: mujoco.MjSpec, site: mujoco.MjsSite, prefix: str
) -> None:
    """Attach `effector` (a gripper or hand MjSpec) at `site` of `spec`, its names prefixed
    with `prefix` (e.g. ``"gripper/"``). Every keyframe is dropped (add `home` again with
    `set_home`) and every body, the effector's too, is gravity compensated."""
    for key in list(spec.keys):
        spec.delete(key)
    spec.attach(effector, site=site, prefix=prefix)
    for key in list(spec.keys):  # the effector's own keyframes know nothing of the arm
        spec.delete(key)
    for body in spec.bodies:
        body.gravcomp = 1.0


def set_home(
    spec: mujoco.MjSpec, qpos: Mapping[str, float], ctrl: Mapping[str, float]
) -> mujoco.MjModel:
    """Add the keyframe `home` to `spec`: each named joint's position (rad or m), the others at
    the model's `qpos0`; each named actuator's control, the others 0. Returns the model compiled
    before the keyframe was added."""
    model = spec.compile()
    joints = [model.joint(j).name for j in range(model.njnt)]
    actuators = [model.actuator(a).name for a in range(model.nu)]
    for what, names, valid in (("joint", qpos, joints), ("actuator", ctrl, actuators)):
        unknown = sorted(set(names) - set(valid))
        if unknown:
            raise JointMismatchError(f"set_home: unknown {what}(s) {unknown}; valid: {valid}")
    q = model.qpos0.copy()
    u = np.zeros(model.nu)
    for name, value in qpos.items():
        q[model.joint(name).qposadr[0]] = value
    for name, value in ctrl.items():
        u[model.actuator(name).id] = value
    spec.add_key(name="home", qpos=q, ctrl=u)
    return model
