"""Shared embodiment of the dexterous-hand plugins (`inspire_rh56`, `brainco_revo2`).

`[mount].base` picks where the hand sits: `franka` (on the Panda flange, the arm loaded exactly as
in the `franka_2f85` plugin; IK as usual) or `float` (the wrist held by a mocap body at
`[mount].float_pos_m` / `float_quat_wxyz`; no arm joints; for hand-only tests, the TCP trajectory
is not followed). `[effector]` must be `head = "hand"` with `retargeter = NAME`, a registered
retargeter (`learned` or `optimisation` built in): the hand keypoints of the tool's `HandState`
become the 6 actuator commands.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from tcidm_core.arm_model import attach_effector, set_home
from tcidm_core.config import EmbodimentConfig
from tcidm_core.embodiment import Arm, Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.hands import human
from tcidm_core.hands.retarget import Retargeter
from tcidm_core.hands.robot_hand import RobotHand, RobotHandSpec
from tcidm_core.joint_plan import JointPlan
from tcidm_core.mount import FlangeMount, yaw_field
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.tool_plan import ToolPlan

HAND_PREFIX = "hand/"
EFFECTOR_KEYS = ("head", "retargeter")


@dataclass(frozen=True)
class HandMount(FlangeMount):
    """`[mount]` of a hand: on the Panda flange (`franka`: yaw about its z, deg; plate, m) or
    floating (`float`: the wrist's pose in the world, m and a wxyz quaternion)."""

    yaw_deg: float = yaw_field(-90.0)
    base: Literal["franka", "float"] = "franka"
    float_pos_m: tuple[float, ...] = field(default=(0.5, 0.0, 0.3), metadata={"length": 3})
    float_quat_wxyz: tuple[float, ...] = field(default=(1.0, 0.0, 0.0, 0.0), metadata={"length": 4})


@dataclass(frozen=True)
class HandEffector:
    """A hand plugin's own `[effector]` key: which registered retargeter turns keypoints into
    commands (`tcidm_register_retargeters`; built in: `learned`, `optimisation`)."""

    retargeter: str = "learned"


class DexHandEmbodiment(Embodiment):
    """A dexterous right hand on the Panda or floating; one arm `arm` carries the tool."""

    def __init__(self, config: EmbodimentConfig, hand: RobotHandSpec, weights: Path) -> None:
        self.hand_spec = hand
        self.weights = weights
        self.mount_config: HandMount = HandMount.from_table(config.table("mount"))
        self.mount = self.mount_config.base
        eff = config.effector
        unknown = sorted(set(eff) - set(EFFECTOR_KEYS))
        if unknown:
            raise ConfigError(
                f"[effector]: unknown key(s) {unknown}; valid keys: {list(EFFECTOR_KEYS)}"
            )
        if config.effector_head != "hand":
            raise ConfigError(
                f"[effector].head: {config.effector_head!r}; {config.name} carries a hand, "
                "valid: ['hand']"
            )
        self.retargeter_kind = str(eff.get("retargeter", "learned"))
        if self.mount == "float" and config.ik.backend != "mink":
            raise ConfigError("[ik].backend: a floating hand has no arm; valid: ['mink']")
        super().__init__(config)
        self.retargeter_entry = self.registry.retargeter(self.retargeter_kind)

    # ---------------------------------------------------------------- hand
    @cached_property
    def hand(self) -> RobotHand:
        return RobotHand(self.hand_spec)

    @cached_property
    def retargeter(self) -> Retargeter:
        retargeter: Retargeter = self.retargeter_entry.factory(self.hand, self.weights)
        return retargeter

    @property
    def hand_actuators(self) -> tuple[str, ...]:
        return tuple(HAND_PREFIX + a for a in self.hand_spec.actuators)

    @property
    def floating(self) -> bool:
        return self.mount == "float"

    # ---------------------------------------------------------------- models
    @property
    def arms(self) -> tuple[Arm, ...]:
        if self.floating:
            return (Arm("arm", (), HAND_PREFIX + self.hand_spec.tcp_site, "tcp"),)
        from tcidm_plugins.franka_2f85.robot import JOINTS

        return (Arm(name="arm", joint_names=JOINTS, tcp_site="tcp", tcp_link="tcp"),)

    @cached_property
    def T_flange_mount(self) -> np.ndarray:
        return self.mount_config.T_flange_mount

    @cached_property
    def T_world_wrist_float(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = np.asarray(self.mount_config.float_pos_m, dtype=np.float64)
        quat = np.asarray(self.mount_config.float_quat_wxyz, dtype=np.float64)
        if T[:3, 3].shape != (3,) or quat.shape != (4,) or np.linalg.norm(quat) < 1e-9:
            raise ConfigError("[mount].float_pos_m: 3 numbers (m); float_quat_wxyz: 4 (wxyz)")
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, quat / np.linalg.norm(quat))
        T[:3, :3] = mat.reshape(3, 3)
        return T

    def _panda_urdf(self):  # type: ignore[no-untyped-def]
        from tcidm_plugins.franka_2f85.robot import panda_urdf

        return panda_urdf(self.T_flange_mount, self.hand.T_base_tcp)

    def urdf_path(self) -> Path:
        if self.floating:
            raise ConfigError(f"{self.name}: a floating hand has no URDF ([mount].base = 'float')")
        from tcidm_core.urdf import cached_urdf_file

        return cached_urdf_file(self._panda_urdf(), self.name)

    def ik_spec(self) -> mujoco.MjSpec:
        if self.floating:
            spec = mujoco.MjSpec.from_file(str(self.hand_spec.mjcf_path))
            return spec
        from tcidm_plugins.franka_2f85.robot import panda_arm_spec

        return panda_arm_spec(self._panda_urdf(), self.name)

    def robot_spec(self) -> mujoco.MjSpec:
        hand = mujoco.MjSpec.from_file(str(self.hand_spec.mjcf_path))
        if self.floating:
            spec = mujoco.MjSpec()
            spec.modelname = self.name
            T = self.T_world_wrist_float
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, T[:3, :3].reshape(-1))
            wrist = spec.worldbody.add_body(name="wrist", mocap=True, pos=T[:3, 3], quat=quat)
            attach_effector(spec, hand, wrist.add_site(name="wrist_mount"), HAND_PREFIX)
            arm_q = np.zeros(0)
        else:
            from tcidm_plugins.franka_2f85.robot import HOME_Q, panda_arm_spec

            spec = panda_arm_spec(self._panda_urdf(), self.name)
            attach_effector(spec, hand, spec.site("gripper_mount"), HAND_PREFIX)
            arm_q = HOME_Q
        q_open = self.hand.qpos_from_ctrl(self.hand.ctrl_range[:, 0])
        qpos = dict(zip(self.joint_names, arm_q))
        qpos.update({HAND_PREFIX + n: q_open[j] for j, n in enumerate(self.hand.joint_names)})
        ctrl = dict(zip(self.joint_names, arm_q))
        ctrl.update({n: self.hand.ctrl_range[i, 0] for i, n in enumerate(self.hand_actuators)})
        set_home(spec, qpos, ctrl)
        return spec

    # ---------------------------------------------------------------- hand commands
    def hand_ctrl(self, keypoints: np.ndarray, handedness: str = "right") -> np.ndarray:
        """(N, 21, 3) wrist-frame keypoints -> (N, 6) actuator ctrl (rad) of this right hand."""
        kp = keypoints if handedness == "right" else human.mirror(keypoints)
        return self.retargeter(kp)

    def effector_ctrl(self, plan: ToolPlan) -> dict[str, np.ndarray]:
        """The carried tool's hand keypoints -> retargeted commands; open when it has none."""
        tool = next((t for t in plan.tools if self.config.tools.get(t.name) == "arm"), None)
        if tool is not None and tool.effector.type == "hand":
            ctrl = self.hand_ctrl(tool.effector.keypoints, tool.effector.handedness)
        else:
            ctrl = np.tile(self.hand.ctrl_range[:, 0], (plan.n_frames, 1))
        return {name: ctrl[:, i] for i, name in enumerate(self.hand_actuators)}

    def solve(
        self, plan: ToolPlan, q0: np.ndarray | None = None, *, retime: bool = True
    ) -> JointPlan:
        if not self.floating:
            return super().solve(plan, q0, retime=retime)
        effector = self.effector_ctrl(plan)
        n = plan.n_frames
        return JointPlan(
            times=plan.times,
            q=np.zeros((n, 0)),
            joint_names=(),
            ctrl=np.column_stack(list(effector.values())),
            actuator_names=tuple(effector),
            ik_pos_err_m=np.zeros(n),
            ik_rot_err_rad=np.zeros(n),
            reachable=np.ones(n, dtype=bool),
        )

    def fk(self, q: np.ndarray) -> dict[str, np.ndarray]:
        if not self.floating:
            return super().fk(q)
        T = self.T_world_wrist_float @ self.hand.T_base_tcp
        return {tool: T for tool in self.config.tools}

    def tool_body(self, tool: str) -> str:
        self.arm_for(tool)
        return HAND_PREFIX + self.hand_spec.base_body if self.floating else "panda_link7"

    def measure_effectors(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        """Mean measured closure of the driving joints (0 open .. 1 closed) per tool."""
        q = np.array(
            [data.qpos[model.joint(HAND_PREFIX + j).qposadr[0]] for j in self.hand.driving_joints]
        )
        closure = float(self.hand.closure_from_ctrl(q).mean())
        return {t: closure for t, arm in self.config.tools.items() if arm == "arm"}


def hand_entry(
    hand: RobotHandSpec, weights: Path, config_path: Path, description: str
) -> EmbodimentEntry:
    """The registry entry of a hand plugin: `DexHandEmbodiment` with that hand and weights."""

    def build(config: EmbodimentConfig) -> Embodiment:
        return DexHandEmbodiment(config, hand, weights)

    return EmbodimentEntry(
        name=hand.name,
        factory=build,
        config_path=config_path,
        description=description,
        tables={"mount": HandMount, "effector": HandEffector},
    )
