"""The Sawyer of Meta-World as an embodiment: TCP, aperture map, mink IK and limits.

Execution happens in Meta-World's own environment (`tcidm_core.metaworld.execute`): its arm is
driven through a mocap weld, so a plan is followed by its TCP positions, not joint servos. The
joint plan of `solve` still matters there: it enforces the joint ranges and velocity limits and
flags unreachable waypoints, and the executed TCP targets are its forward kinematics.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from tcidm_core.effector import binary_grip
from tcidm_core.embodiment import Arm, Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.ik.base import ArmLimits
from tcidm_core.tool_plan import ToolPlan
from tcidm_plugins.sawyer_metaworld import gripper
from tcidm_plugins.sawyer_metaworld.model import JOINTS, TOOL_BODY, sawyer_spec

VELOCITY_RAD_S = np.array([1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545])
"""Joint velocity limits (rad/s) of the Rethink Sawyer (`sawyer_description` URDF, intera)."""


class SawyerMetaWorld(Embodiment):
    """Meta-World's Sawyer: one arm `arm` carrying the two-finger gripper (tool `gripper`)."""

    @property
    def arms(self) -> tuple[Arm, ...]:
        return (Arm(name="arm", joint_names=JOINTS, tcp_site="tcp", tcp_link="tcp"),)

    def robot_spec(self) -> mujoco.MjSpec:
        return sawyer_spec()

    def ik_spec(self) -> mujoco.MjSpec:
        return sawyer_spec(arm_only=True)

    def urdf_path(self) -> Path:
        raise ConfigError(
            f"{self.name} has no URDF (Meta-World ships MJCF only): placo is not available; "
            "valid [ik].backend: ['mink']"
        )

    def kinematic_limits(self) -> ArmLimits:
        """Joint ranges of Meta-World's MJCF (rad), the Sawyer's published velocity limits."""
        model = self.ik_model
        lower, upper = np.array([model.joint(j).range for j in JOINTS]).T
        return ArmLimits(JOINTS, lower.copy(), upper.copy(), VELOCITY_RAD_S.copy())

    def effector_ctrl(self, plan: ToolPlan) -> dict[str, np.ndarray]:
        """Open or closed from the plan's aperture (binary with hysteresis, `[effector]`)."""
        tool = next((t for t in plan.tools if self.config.tools.get(t.name) == "arm"), None)
        if tool is None or tool.effector.type != "gripper":
            return self.aperture_ctrl("gripper", np.full(plan.n_frames, gripper.STROKE_M))
        closed = self.grip_closed(tool.effector.aperture)
        return self.aperture_ctrl("gripper", np.where(closed, 0.0, gripper.STROKE_M))

    def grip_closed(self, aperture: np.ndarray) -> np.ndarray:
        """Per frame: whether the gripper is commanded closed, from normalised apertures."""
        return binary_grip(
            np.asarray(aperture, dtype=np.float64),
            float(self.config.effector.get("close_below", 0.8)),
            float(self.config.effector.get("open_above", 0.9)),
        )

    def aperture_ctrl(self, tool: str, aperture_m: np.ndarray) -> dict[str, np.ndarray]:
        self.arm_for(tool)
        r_close, l_close = gripper.ctrl_from_aperture(np.atleast_1d(aperture_m))
        return {"r_close": r_close, "l_close": l_close}

    def tool_body(self, tool: str) -> str:
        self.arm_for(tool)
        return TOOL_BODY

    def gripper_stroke_m(self, tool: str) -> float | None:
        return gripper.STROKE_M if self.config.tools.get(tool) == "arm" else None

    def gripper_closed_m(self, tool: str) -> float:
        return gripper.CLOSED_M if self.config.tools.get(tool) == "arm" else 0.0

    def measure_effectors(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        opening = gripper.opening_m(model, data)
        return {t: opening for t, arm in self.config.tools.items() if arm == "arm"}
