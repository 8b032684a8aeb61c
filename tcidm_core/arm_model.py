"""Simulation parts shared by arm plugins whose MjSpec comes from a URDF (`mjspec_from_urdf`).

`add_position_servos` makes such a spec a position-controlled arm the way robot controllers run
one: gravity compensated, one position servo per joint (actuator named like the joint), and the
keyframe `home` (docs/design.md §7).
"""

from __future__ import annotations

from collections.abc import Sequence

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
