"""The embodiment interface: how a plugin maps a `ToolPlan` onto one robot.

A plugin subclasses `Embodiment` and provides its MuJoCo model (`robot_spec`, with one position
actuator per arm joint named like the joint), an arm-only IK model with the same TCP sites, a URDF
with the same TCP links (for placo and pinocchio), and its effector mapping. `solve` is shared:
tool -> arm assignment from the config, QP IK with limits, effector commands, one `JointPlan`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from tcidm_core.config import EmbodimentConfig
from tcidm_core.errors import ConfigError, JointMismatchError, UnknownToolError
from tcidm_core.ik.base import ArmLimits, IKBackend, solve_trajectory
from tcidm_core.ik.rate_limits import RateLimits, rate_limits
from tcidm_core.ik.retime import retime as retime_waypoints
from tcidm_core.joint_plan import JointPlan
from tcidm_core.mujoco_errors import compile_spec, model_builder
from tcidm_core.tool_plan import ToolPlan
from tcidm_core.urdf import load_urdf

if TYPE_CHECKING:
    from tcidm_core.registry import IKBackendEntry, Registry


@dataclass(frozen=True)
class Arm:
    """One arm: its joints, the MJCF site and the URDF link of its TCP."""

    name: str
    joint_names: tuple[str, ...]
    tcp_site: str
    tcp_link: str


class Embodiment(ABC):
    """A robot that executes `ToolPlan`s. Subclasses build the models; `solve` is generic."""

    def __init_subclass__(cls, **kwargs: object) -> None:
        """A plugin's model builders report MuJoCo's errors (a bad MJCF, a spec that does not
        compile) as one-line `ModelError`s naming the embodiment (`tcidm_core.mujoco_errors`)."""
        super().__init_subclass__(**kwargs)
        for name in ("robot_spec", "ik_spec"):
            if name in cls.__dict__:
                setattr(cls, name, model_builder(cls.__dict__[name], f"{name}()"))

    def __init__(self, config: EmbodimentConfig) -> None:
        self.config = config
        arm_names = [a.name for a in self.arms]
        for tool, arm in config.tools.items():
            if arm not in arm_names:
                raise ConfigError(
                    f"[tools].{tool} = {arm!r}: no such arm on {config.name}; arms: {arm_names}"
                )
        if len(set(config.tools.values())) != len(config.tools):
            raise ConfigError(f"[tools]: each arm takes at most one tool, got {config.tools}")
        self.rate_limits: RateLimits = rate_limits(
            config.table("limits"), [(a.name, a.joint_names) for a in self.arms], config.name
        )

    # ------------------------------------------------------------------ what a plugin provides
    @property
    @abstractmethod
    def arms(self) -> tuple[Arm, ...]: ...

    @abstractmethod
    def robot_spec(self) -> mujoco.MjSpec:
        """The simulated robot (arms, effectors, actuators, keyframe `home`), without a scene."""

    @abstractmethod
    def ik_spec(self) -> mujoco.MjSpec:
        """Arm joints only, with the same TCP sites as `robot_spec`."""

    @abstractmethod
    def urdf_path(self) -> Path:
        """A URDF of the arms whose TCP links match the TCP sites."""

    def effector_ctrl(self, plan: ToolPlan) -> dict[str, np.ndarray]:
        """Effector actuator commands per frame, by actuator name. Rigid tools have none."""
        return {}

    def aperture_ctrl(self, tool: str, aperture_m: np.ndarray) -> dict[str, np.ndarray]:
        """Actuator commands that open the effector of `tool` to `aperture_m` (m), calibrated;
        empty for a rigid tool. `effector_ctrl` may post-process (e.g. close fully to grip)."""
        return {}

    def tool_body(self, tool: str) -> str:
        """Root body (in `robot_spec`) of the tool carried for `tool`; perception tracks its subtree."""
        raise ConfigError(f"{self.name} does not name the body of tool {tool!r} (tool_body)")

    def gripper_stroke_m(self, tool: str) -> float | None:
        """Full opening (m) of the gripper that carries `tool`; None when it is not a gripper."""
        return None

    def gripper_closed_m(self, tool: str) -> float:
        """Smallest opening (m) the gripper that carries `tool` reaches with nothing between its
        fingers (0 where the pads meet); perception's tool models span it to the stroke."""
        return 0.0

    def gripper_head_weights(self, tool: str) -> Path | None:
        """The learned aperture head this plugin ships for `tool` (safetensors), if any."""
        return None

    def measure_effectors(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        """Measured effector state per tool (e.g. finger opening, m) in a simulation."""
        return {}

    # ------------------------------------------------------------------ shared behaviour
    @property
    def name(self) -> str:
        return self.config.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j for arm in self.arms for j in arm.joint_names)

    @property
    def arm_actuator_names(self) -> tuple[str, ...]:
        """Position actuators of the arm joints, one per joint with the joint's name."""
        return self.joint_names

    @cached_property
    def ik_model(self) -> mujoco.MjModel:
        return compile_spec(self.ik_spec(), f"{self.name}: the IK model (ik_spec)")

    @cached_property
    def limits(self) -> ArmLimits:
        """Every joint limit: `kinematic_limits` with the `[limits]` accelerations and jerks."""
        if not self.joint_names:  # e.g. a floating hand: no arm joints, nothing to read
            none = np.zeros(0)
            return ArmLimits((), none, none, none, none)
        return replace(
            self.kinematic_limits(),
            acceleration=self.rate_limits.acceleration,
            jerk=self.rate_limits.jerk,
        )

    def kinematic_limits(self) -> ArmLimits:
        """Joint ranges (rad or m) and velocity limits read from the URDF (the maker's model)."""
        urdf = load_urdf(self.urdf_path())
        joints = {j.name: j for j in urdf.robot.joints}
        lower, upper, vel = [], [], []
        for name in self.joint_names:
            if name not in joints or joints[name].limit is None:
                raise JointMismatchError(f"URDF {self.urdf_path()} has no limited joint {name!r}")
            lim = joints[name].limit
            lower.append(lim.lower)
            upper.append(lim.upper)
            vel.append(lim.velocity)
        return ArmLimits(self.joint_names, np.array(lower), np.array(upper), np.array(vel))

    @cached_property
    def home_q(self) -> np.ndarray:
        model = self.ik_model
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key < 0:
            raise JointMismatchError(f"{self.name}: the IK model has no keyframe named 'home'")
        return np.array([model.key_qpos[key, model.joint(j).qposadr[0]] for j in self.joint_names])

    @property
    def registry(self) -> Registry:
        """Where this robot looks up its components by name: the registry that created it, else
        the installed plugins'."""
        from tcidm_core.registry import installed_registry

        return self.config.registry or installed_registry()

    @cached_property
    def ik_backend_entry(self) -> IKBackendEntry:
        """The registered IK backend `[ik] backend` names (`tcidm_register_ik_backends`)."""
        return self.registry.ik_backend(self.config.ik.backend)

    @cached_property
    def ik_backend(self) -> IKBackend:
        return self.ik_backend_entry.factory(self)

    def arm_for(self, tool: str) -> Arm:
        """The arm that carries `tool` (config `[tools]`)."""
        arm_name = self.config.tools.get(tool)
        if arm_name is None:
            raise UnknownToolError(
                f"{self.name} has no arm for tool {tool!r}; configured tools: "
                f"{sorted(self.config.tools)} (set them in the [tools] table)"
            )
        return next(a for a in self.arms if a.name == arm_name)

    def tcp_frame(self, tool: str) -> str:
        """The IK backend's frame name for `tool`: the arm's URDF link (a backend on the URDF,
        such as placo) or its MJCF site (mink)."""
        arm = self.arm_for(tool)
        return arm.tcp_link if self.ik_backend_entry.frames == "link" else arm.tcp_site

    def fk(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """TCP poses (4x4, base frame) by tool name at arm joint positions `q`."""
        poses = self.ik_backend.fk(np.asarray(q, dtype=np.float64))
        return {tool: poses[self.tcp_frame(tool)] for tool in self.config.tools}

    def check_q(self, q: np.ndarray, what: str = "q0") -> np.ndarray:
        """`q` (rad or m) as a vector of this robot's joints within their ranges (1 mrad of
        slack: a simulated state sits on its limits), else a `JointMismatchError`."""
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.shape[0] != len(self.joint_names):
            raise JointMismatchError(
                f"{what}: {q.shape[0]} joint values, {self.name} has {len(self.joint_names)} "
                f"joints {list(self.joint_names)}"
            )
        lim = self.limits
        bad = np.flatnonzero(~(np.isfinite(q) & (q >= lim.lower - 1e-3) & (q <= lim.upper + 1e-3)))
        if bad.size:
            cells = [
                f"{self.joint_names[j]} = {q[j]:.4g} (range [{lim.lower[j]:.4g}, {lim.upper[j]:.4g}])"
                for j in bad[:3]
            ]
            more = f" and {bad.size - 3} more" if bad.size > 3 else ""
            raise JointMismatchError(
                f"{what}: outside {self.name}'s joint ranges: {', '.join(cells)}{more}"
            )
        return q

    def check_joint_plan(self, plan: JointPlan) -> None:
        """A loaded `JointPlan` fits this robot: its joints, and every waypoint's `q` within the
        joint ranges (as `check_q`), else a `JointMismatchError` naming the first bad waypoint."""
        plan.require_joints(self.joint_names)
        if not len(self.joint_names):
            return
        lim = self.limits
        inside = (plan.q >= lim.lower - 1e-3) & (plan.q <= lim.upper + 1e-3)
        bad = np.flatnonzero(~inside.all(axis=1))
        if bad.size:
            k = int(bad[0])
            self.check_q(plan.q[k], f"joint plan q at waypoint {k} (t = {plan.times[k]:.3f} s)")

    def solve(
        self, plan: ToolPlan, q0: np.ndarray | None = None, *, retime: bool = True
    ) -> JointPlan:
        """Map `plan` onto this robot: IK per waypoint within limits, then effector commands.

        `q0` is the measured arm state at the first frame (the plan then starts there). Waypoints
        whose residual exceeds the `[ik]` tolerances are returned with `reachable = False`. With
        `retime`, the waypoints' times are stretched where the joint path needs it to stay within
        the velocity and acceleration limits (`ik/retime.py`); without, they are the plan's.
        """
        targets = {self.tcp_frame(t.name): t.T_base_tcp for t in plan.tools}
        if q0 is not None:
            q0 = self.check_q(q0)
        sol = solve_trajectory(
            self.ik_backend, targets, plan.times, self.limits, self.config.ik, q0, self.home_q
        )
        effector = self.effector_ctrl(plan)
        names = self.arm_actuator_names + tuple(effector)
        ctrl = np.column_stack([sol.q, *[effector[a] for a in effector]]) if effector else sol.q
        times = retime_waypoints(sol.q, plan.times, self.limits) if retime else plan.times
        return JointPlan(
            times=times,
            q=sol.q,
            joint_names=self.joint_names,
            ctrl=ctrl,
            actuator_names=names,
            ik_pos_err_m=sol.pos_err_m,
            ik_rot_err_rad=sol.rot_err_rad,
            reachable=sol.reachable,
            tool_plan_times=plan.times,
        )
