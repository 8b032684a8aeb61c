"""Franka Emika Panda (example-robot-data URDF, STL meshes) carrying a Robotiq 2F-85.

The stock Franka hand is removed from the URDF; the 2F-85 MJCF (`robotiq_2f85.xml`) is attached
at a `gripper_mount` frame on the flange (`panda_link8`), turned by `[mount].yaw_deg` about the flange
z axis. The TCP (`tcp` site in MJCF, `tcp` link in the URDF) sits between the fingertip pads.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np
import yourdfpy

from tcidm_core.arm_model import add_position_servos, attach_effector, set_home
from tcidm_core.effector import binary_grip
from tcidm_core.embodiment import Arm, Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.resources import package_path
from tcidm_core.tool_plan import ToolPlan
from tcidm_core.urdf import (
    cached_urdf_file,
    example_robot_data_dir,
    load_urdf,
    mjspec_from_urdf,
    remove_links,
    with_frame,
)
from tcidm_plugins.franka_2f85 import gripper
from tcidm_plugins.franka_2f85.mount import FrankaMount

JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
STOCK_HAND = {"panda_hand", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"}
HOME_Q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
"""The Franka 'ready' pose (rad)."""
# Position-servo stiffness per joint (N m / rad), critically damped (MuJoCo `dampratio`) so that the
# servo does not lag: a fixed kv would add a velocity-proportional tracking error of kv/kp seconds.
KP = np.array([20000.0, 20000.0, 15000.0, 15000.0, 5000.0, 5000.0, 3000.0])
DAMP_RATIO = 1.0
EFFORT_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Joint torque limits (N m), Franka datasheet (also the URDF `effort`)."""
ARMATURE = 0.1
GRIPPER_PREFIX = "gripper/"
HEAD_WEIGHTS = package_path("tcidm_plugins.franka_2f85", "gripper_head_2f85.safetensors")
"""The learned aperture head for the 2F-85 (`tcidm train gripper-head`, see docs/perception.md)."""


def panda_urdf(T_flange_mount: np.ndarray, T_mount_tcp: np.ndarray) -> yourdfpy.URDF:
    """The Panda without its stock hand, with frames `gripper_mount` (on `panda_link8`) and `tcp`
    (on `gripper_mount`); also used by the dexterous-hand plugins to mount a hand."""
    urdf = load_urdf(example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf")
    remove_links(urdf, STOCK_HAND)
    with_frame(urdf, "gripper_mount", "panda_link8", T_flange_mount)
    with_frame(urdf, "tcp", "gripper_mount", T_mount_tcp)
    return urdf


def panda_arm_spec(urdf: yourdfpy.URDF, modelname: str) -> mujoco.MjSpec:
    """MjSpec of `panda_urdf` with sites `tcp` and `gripper_mount`, servos and keyframe `home`."""
    spec = mjspec_from_urdf(urdf)
    spec.modelname = modelname
    spec.body("tcp").add_site(name="tcp", size=[0.004, 0.004, 0.004], rgba=[1, 0, 0, 0.6])
    spec.body("gripper_mount").add_site(name="gripper_mount")
    # The FCI compensates gravity; so do these position servos.
    add_position_servos(
        spec, JOINTS, HOME_Q, KP, EFFORT_NM, dampratio=DAMP_RATIO, armature=ARMATURE
    )
    return spec


class FrankaRobotiq(Embodiment):
    """Panda + 2F-85: one arm `arm` carrying the tool (default tool name `gripper`)."""

    @property
    def arms(self) -> tuple[Arm, ...]:
        return (Arm(name="arm", joint_names=JOINTS, tcp_site="tcp", tcp_link="tcp"),)

    # ---------------------------------------------------------------- kinematic description
    @cached_property
    def T_flange_mount(self) -> np.ndarray:
        """Gripper mounting frame in the flange (`panda_link8`) frame, from `[mount]`."""
        mount: FrankaMount = FrankaMount.from_table(self.config.table("mount"))
        return mount.T_flange_mount

    def _urdf(self) -> yourdfpy.URDF:
        return panda_urdf(self.T_flange_mount, gripper.T_base_tcp())

    def urdf_path(self) -> Path:
        return cached_urdf_file(self._urdf(), "franka_2f85")

    def _arm_spec(self) -> mujoco.MjSpec:
        return panda_arm_spec(self._urdf(), "franka_2f85")

    # ---------------------------------------------------------------- Embodiment interface
    def ik_spec(self) -> mujoco.MjSpec:
        return self._arm_spec()

    def robot_spec(self) -> mujoco.MjSpec:
        spec = self._arm_spec()
        hand = mujoco.MjSpec.from_file(str(gripper.MJCF_PATH))
        attach_effector(spec, hand, spec.site("gripper_mount"), GRIPPER_PREFIX)
        home = dict(zip(JOINTS, HOME_Q, strict=True))
        opening = {GRIPPER_PREFIX + gripper.ACTUATOR: gripper.ctrl_from_aperture(gripper.STROKE_M)}
        set_home(spec, home, {**home, **opening})
        return spec

    def effector_ctrl(self, plan: ToolPlan) -> dict[str, np.ndarray]:
        """Aperture (m) of the tool on the arm -> 2F-85 actuator command; open when absent."""
        tool = next((t for t in plan.tools if self.config.tools.get(t.name) == "arm"), None)
        if tool is not None and tool.effector.type == "gripper":
            aperture_m = tool.effector.aperture_m
            mode = self.config.effector.get("command", "continuous")
            if mode == "binary":
                # The video shows the opening at contact (>= object width): close fully to grip.
                close = binary_grip(
                    tool.effector.aperture,
                    float(self.config.effector.get("close_below", 0.7)),
                    float(self.config.effector.get("open_above", 0.85)),
                )
                aperture_m = np.where(close, 0.0, gripper.STROKE_M)
            elif mode != "continuous":
                raise ConfigError(f"[effector].command: {mode!r}; valid: ['binary', 'continuous']")
        else:
            aperture_m = np.full(plan.n_frames, gripper.STROKE_M)
        return self.aperture_ctrl("gripper", aperture_m)

    def aperture_ctrl(self, tool: str, aperture_m: np.ndarray) -> dict[str, np.ndarray]:
        self.arm_for(tool)
        ctrl = np.atleast_1d(gripper.ctrl_from_aperture(aperture_m))
        return {GRIPPER_PREFIX + gripper.ACTUATOR: ctrl}

    def tool_body(self, tool: str) -> str:
        self.arm_for(tool)
        # The last arm link moves rigidly with the TCP: more texture and silhouette to track.
        return "panda_link7"

    def gripper_head_weights(self, tool: str) -> Path | None:
        self.arm_for(tool)
        return HEAD_WEIGHTS if HEAD_WEIGHTS.is_file() else None

    def gripper_stroke_m(self, tool: str) -> float | None:
        return gripper.STROKE_M if self.config.tools.get(tool) == "arm" else None

    def measure_effectors(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        tools = [t for t, arm in self.config.tools.items() if arm == "arm"]
        opening = gripper.finger_opening_m(model, data, prefix=GRIPPER_PREFIX)
        return {t: opening for t in tools}
