"""A Franka Emika Panda with the same mallet rigidly on its flange: the plan-video robot of the
cross-embodiment demo (a Franka plays, the dual UR5 repeats it).

The stock Franka hand is removed from example-robot-data's `panda.urdf`; the mallet (`mallet.py`)
is mounted on `panda_link8` along its z axis, with its TCP `tcp` (site and URDF link) at the head
centre. The base sits at the world origin, the workcell frame of `ur5_dual_mallets`, so a
`ToolPlan` perceived in its video is directly a plan in the UR5 pair's world frame. Joint limits
come from the URDF (the Franka datasheet values); servo gains and torque ratings
are those of the `franka_2f85` plugin.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import yourdfpy

from tcidm_core.arm_model import add_position_servos
from tcidm_core.embodiment import Arm, Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.sim.xylophone import Xylophone, load_xylophone
from tcidm_core.urdf import (
    cached_urdf_file,
    example_robot_data_dir,
    load_urdf,
    mjspec_from_urdf,
    remove_links,
    with_frame,
)
from tcidm_plugins.franka_2f85.robot import ARMATURE, EFFORT_NM, JOINTS, KP, STOCK_HAND
from tcidm_plugins.ur5_dual_mallets import mallet

FLANGE = "panda_link8"
HOME_Q = np.array([-0.0435, -0.5704, -0.1137, -2.6325, -0.0697, 2.064, 0.6787])
"""The mallet pointing down, its head 0.2 m above the table at (0.36, -0.06) m, the flange turned
like the Franka's `ready` pose (an IK solution from it): low enough for the plan camera."""


class FrankaMallet(Embodiment):
    """One arm `arm` carrying a mallet (tool name from `[tools]`, default `right_mallet`)."""

    @property
    def arms(self) -> tuple[Arm, ...]:
        return (Arm(name="arm", joint_names=JOINTS, tcp_site="tcp", tcp_link="tcp"),)

    @cached_property
    def xylophone(self) -> Xylophone:
        model: dict[str, Any] = self.config.table("model")
        unknown = sorted(set(model) - {"xylophone_pos_m"})
        if unknown:
            raise ConfigError(f"[model]: unknown key(s) {unknown}; valid keys: ['xylophone_pos_m']")
        return load_xylophone(model.get("xylophone_pos_m", [0.42, 0.0, 0.0]))

    @property
    def mallet_head_radius_m(self) -> float:
        return mallet.HEAD_RADIUS_M

    def _urdf(self) -> yourdfpy.URDF:
        urdf = load_urdf(example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf")
        remove_links(urdf, STOCK_HAND)
        with_frame(urdf, "tcp", FLANGE, mallet.T_flange_tcp())
        return urdf

    def urdf_path(self) -> Path:
        return cached_urdf_file(self._urdf(), "franka_mallet")

    def robot_spec(self) -> mujoco.MjSpec:
        spec = mjspec_from_urdf(self._urdf())
        spec.modelname = "franka_mallet"
        spec.body("tcp").add_site(name="tcp", size=[0.004] * 3, rgba=[1, 0, 0, 0.6], group=4)
        mallet.add_mallet(spec, spec.body(FLANGE), "")
        add_position_servos(spec, JOINTS, HOME_Q, KP, EFFORT_NM, armature=ARMATURE)
        return spec

    def ik_spec(self) -> mujoco.MjSpec:
        return self.robot_spec()

    def tool_body(self, tool: str) -> str:
        self.arm_for(tool)
        return "panda_link7"
