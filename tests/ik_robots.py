"""Small robots for IK tests and benchmarks, built from example-robot-data.

`build_bare_panda` gives one Panda arm without its stock hand and with a fixed TCP frame, in the two
forms the IK backends need: a compiled MjModel with a site `tcp` (mink) and a URDF file with a link
`tcp` (placo, pinocchio). Both come from the same parsed URDF, so the frames have the same pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mink.lie import SE3, SO3

from tcidm_core.errors import IKError
from tcidm_core.ik.base import ArmLimits
from tcidm_core.urdf import (
    example_robot_data_dir,
    load_urdf,
    mjspec_from_urdf,
    remove_links,
    urdf_xml,
    with_frame,
)

PANDA_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_HAND_LINKS = {"panda_hand", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"}
PANDA_Q_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
"""The usual Franka "ready" posture (rad)."""

TCP_OFFSET_M = 0.15
"""Stand-in for the 2F-85 TCP: 0.15 m along the flange z axis, yawed -45 deg like the Franka hand."""


@dataclass(frozen=True)
class ArmIKRobot:
    """One arm in both IK forms: `model` (MJCF site `tcp_frame`) and `urdf_path` (link of that name)."""

    model: mujoco.MjModel
    urdf_path: Path
    joint_names: tuple[str, ...]
    tcp_frame: str
    limits: ArmLimits
    q_home: np.ndarray


def T_flange_tcp() -> np.ndarray:
    """Flange (`panda_link8`) to TCP: rotation -45 deg about z, then 0.15 m along z."""
    rotation = SO3.from_z_radians(-np.pi / 4)
    return SE3.from_rotation_and_translation(
        rotation, np.array([0.0, 0.0, TCP_OFFSET_M])
    ).as_matrix()


def limits_from_urdf_joints(urdf_joints: dict[str, object], names: tuple[str, ...]) -> ArmLimits:
    """ArmLimits for `names`, read from the `<limit>` of each yourdfpy joint."""
    lower, upper, velocity = [], [], []
    for name in names:
        joint = urdf_joints.get(name)
        limit = getattr(joint, "limit", None)
        if limit is None or limit.lower is None or limit.upper is None or limit.velocity is None:
            raise IKError(f"URDF joint {name!r} has no complete <limit> (lower, upper, velocity)")
        lower.append(float(limit.lower))
        upper.append(float(limit.upper))
        velocity.append(float(limit.velocity))
    return ArmLimits(
        joint_names=names,
        lower=np.array(lower),
        upper=np.array(upper),
        velocity=np.array(velocity),
    )


def build_bare_panda(tmp_dir: Path, tcp_frame: str = "tcp") -> ArmIKRobot:
    """The Panda of example-robot-data without its hand, with a fixed TCP `tcp_frame`.

    Writes the URDF (absolute STL mesh paths) to `tmp_dir/panda_tcp.urdf`.
    """
    urdf = load_urdf(example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf")
    remove_links(urdf, PANDA_HAND_LINKS)
    with_frame(urdf, tcp_frame, "panda_link8", T_flange_tcp())

    urdf_path = Path(tmp_dir) / "panda_tcp.urdf"
    urdf_path.write_text(urdf_xml(urdf))

    spec = mjspec_from_urdf(urdf)
    body = spec.body(tcp_frame)
    if body is None:
        raise IKError(f"the MjSpec has no body {tcp_frame!r}: fixed links were fused")
    body.add_site(name=tcp_frame)
    model = spec.compile()

    joints = {j.name: j for j in urdf.robot.joints}
    return ArmIKRobot(
        model=model,
        urdf_path=urdf_path,
        joint_names=PANDA_JOINTS,
        tcp_frame=tcp_frame,
        limits=limits_from_urdf_joints(joints, PANDA_JOINTS),
        q_home=PANDA_Q_HOME.copy(),
    )
