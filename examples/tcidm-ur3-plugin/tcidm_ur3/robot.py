"""Universal Robots UR3 (example-robot-data `ur3_robot.urdf`) carrying a rigid tool.

Frames: the base of every `T_base_tcp` is the URDF root (`world`, the workcell frame), where
`base_link` stands at its `[mount]` placement (`tcidm_core.mount.BaseMount`: position in m, yaw
about world z in deg; default the identity, `base_link` = `world`). The UR controller's `base`
frame is turned 180 deg about z from `base_link`. The flange is `tool0` (z out of the
flange). The TCP (`tcp` site in MJCF, `tcp` link in the URDF) is `TOOL_LENGTH_M` along tool0 z with
tool0's axes: +z is the approach axis, +y is the flange's y axis (docs/design.md §7).

Limits: `Embodiment.limits` reads them from the URDF. ur3_robot.urdf carries the UR10's `<limit>`s
(identical to ur10_robot.urdf): velocity 2.16, 2.16, 3.15, 3.2, 3.2, 3.2 rad/s (124, 124, 180,
183, 183, 183 deg/s), position +-2 pi (elbow +-pi) and effort 330, 330, 150, 54, 54, 54 N m. The
velocities are at or below the UR3 datasheet (180 deg/s base, shoulder, elbow; 360 deg/s wrists),
so plans are conservative, never too fast. The efforts are 4.5-6x the UR3 ratings, which the servos
below use instead.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import yourdfpy

from tcidm_core.arm_model import add_position_servos
from tcidm_core.embodiment import Arm, Embodiment
from tcidm_core.mount import BaseMount, T_world_base, place_body
from tcidm_core.urdf import (
    cached_urdf_file,
    example_robot_data_dir,
    load_urdf,
    mjspec_from_urdf,
    with_frame,
)

URDF = Path("ur_description") / "urdf" / "ur3_robot.urdf"
"""Relative to example-robot-data's `robots` folder."""
JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
FLANGE = "tool0"
TOOL_LENGTH_M = 0.1
"""Flange (`tool0`) to TCP along the flange z axis (m)."""
HOME_Q = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
"""Elbow up, tool pointing down, TCP about 0.32 m from the base axis at 0.21 m height (rad)."""
KP = np.array([20000.0, 20000.0, 10000.0, 3000.0, 3000.0, 3000.0])
"""Position-servo stiffness per joint (N m / rad); the servos are critically damped."""
EFFORT_NM = np.array([56.0, 56.0, 28.0, 12.0, 12.0, 12.0])
"""UR3 joint torque ratings (N m): UR3/CB3 user manual, as in Universal_Robots_ROS2_Description."""
ARMATURE = 0.1
"""Reflected rotor inertia per joint (kg m^2)."""


def T_flange_tcp() -> np.ndarray:
    """The TCP in the flange (`tool0`) frame: a pure translation along z (4x4, m)."""
    T = np.eye(4)
    T[2, 3] = TOOL_LENGTH_M
    return T


class UR3(Embodiment):
    """UR3 + rigid tool: one arm `arm` carrying the tool (default tool name `tool`)."""

    @property
    def arms(self) -> tuple[Arm, ...]:
        return (Arm(name="arm", joint_names=JOINTS, tcp_site="tcp", tcp_link="tcp"),)

    @property
    def mount(self) -> BaseMount:
        """`[mount]`: where `base_link` stands in the world frame (the identity when absent)."""
        return BaseMount.from_table(self.config.table("mount"))

    def _urdf(self, T_world_base: np.ndarray) -> yourdfpy.URDF:
        """The UR3 with its `tcp` link, `base_link` fixed to `world` at `T_world_base` (4x4, m)."""
        urdf = load_urdf(example_robot_data_dir() / URDF)
        with_frame(urdf, "tcp", FLANGE, T_flange_tcp())
        root = next(j for j in urdf.robot.joints if j.parent == "world")  # world_joint
        root.origin = T_world_base
        return urdf

    def urdf_path(self) -> Path:
        return cached_urdf_file(self._urdf(T_world_base(self.mount)), "ur3")

    def robot_spec(self) -> mujoco.MjSpec:
        spec = mjspec_from_urdf(self._urdf(np.eye(4)))
        spec.modelname = "ur3"
        place_body(spec, "base_link", self.mount)  # the same [mount] as the URDF's world_joint
        spec.body("tcp").add_site(name="tcp", size=[0.004, 0.004, 0.004], rgba=[1, 0, 0, 0.6])
        # base_link is welded to the world, so MuJoCo does not filter it as shoulder_link's parent:
        # their meshes touch and would brake the shoulder pan joint.
        spec.add_exclude(bodyname1="base_link", bodyname2="shoulder_link")
        # The UR controller compensates gravity; so do these position servos.
        add_position_servos(spec, JOINTS, HOME_Q, KP, EFFORT_NM, armature=ARMATURE)
        return spec

    def ik_spec(self) -> mujoco.MjSpec:
        return self.robot_spec()  # a rigid tool: the arm is the whole robot
