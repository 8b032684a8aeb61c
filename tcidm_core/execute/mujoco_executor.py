"""The in-tree dry-run executor: the commands streamed at the controller's rate into MuJoCo.

The plugin's own MJCF (`robot_spec`) with the table of `sim.scene` (top at z = 0, base frame =
world frame) runs one control period per command: the physics step is the period divided into
equal steps no longer than `[sim].timestep_s` (1 ms at 1 kHz). The arm's position actuators get
the streamed joint positions, the effector actuators the plan's commands interpolated between
waypoints. The robot starts at rest at the plan's first waypoint (`[sim].settle_s` holding it).

What a real controller would refuse, in the order a run meets it:
- `check`: the commands' limits as the controller differentiates them (`execute.limits`): joint
  ranges, velocity, acceleration, jerk; and a plan for other joints than the embodiment's;
- `execute`: a TCP tracking error (achieved `tcp` site vs the forward kinematics of the command
  at the same sample, m) over `ExecutorOptions.tracking_tol_m`, and contacts deeper than
  `[collision].tolerance_m` between robot bodies, or the robot and the table or the obstacles of
  `ExecutorOptions.obstacles` (the frame-0 scene of a bundle, `frame0_scene`, without the object
  to be grasped: contacts inside one effector's subtree are its own, as in `collision.check`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from tcidm_core.collision.check import effector_bodies
from tcidm_core.collision.obstacles import Boxes
from tcidm_core.collision.world import SCENE_BODY, TABLE_BODY, add_boxes, body_name, table_box
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import StreamError
from tcidm_core.execute.base import Execution, ExecutorOptions, Refusal
from tcidm_core.execute.commands import Commands, plan_commands
from tcidm_core.execute.limits import command_ratios, limit_refusals, waypoint_refusals
from tcidm_core.ik.stream import stream_limits
from tcidm_core.joint_plan import JointPlan
from tcidm_core.mujoco_errors import compile_spec


@dataclass
class _Contacts:
    """Per body pair: the first time (s), the steps in contact, the deepest penetration (m)."""

    first_s: dict[tuple[str, str], float]
    steps: dict[tuple[str, str], int]
    depth_m: dict[tuple[str, str], float]


class MujocoExecutor:
    """Streams a JointPlan into the embodiment's MJCF at `options.rate_hz` (see the module)."""

    name = "mujoco"
    simulated = True

    def __init__(self, embodiment: Embodiment, options: ExecutorOptions | None = None) -> None:
        self.embodiment = embodiment
        self.options = options or ExecutorOptions()
        self._commands: tuple[JointPlan, Commands] | None = None

    def commands(self, plan: JointPlan) -> Commands:
        """The commands this controller would receive for `plan` (cached for the same plan)."""
        if self._commands is None or self._commands[0] is not plan:
            limits, _ = stream_limits(self.embodiment.limits)
            cmds = plan_commands(plan, limits, self.options.rate_hz, self.options.interpolation)
            self._commands = (plan, cmds)
        return self._commands[1]

    def check(self, plan: JointPlan) -> list[Refusal]:
        if plan.joint_names != self.embodiment.joint_names:
            return [
                Refusal(
                    "joints",
                    f"the plan has joints {list(plan.joint_names)}, {self.embodiment.name} "
                    f"has {list(self.embodiment.joint_names)}",
                )
            ]
        limits, _ = stream_limits(self.embodiment.limits)
        outside = waypoint_refusals(plan.q, plan.times - plan.times[0], limits)
        if outside and self.options.interpolation == "ruckig":
            return outside  # no stream passes through them within the limits
        cmds = self.commands(plan)
        return limit_refusals(cmds.q, cmds.rate_hz, limits)

    def execute(self, plan: JointPlan) -> Execution:
        refusals = self.check(plan)
        if any(r.kind == "joints" for r in refusals):
            return Execution(self.name, refusals)
        try:
            cmds = self.commands(plan)
        except StreamError:  # refused by check: nothing to run
            return Execution(self.name, refusals)
        limits, derived = stream_limits(self.embodiment.limits)
        run = _simulate(self.embodiment, cmds, self.options.obstacles)
        tol = self.options.tracking_tol_m
        over = np.flatnonzero(run["tcp_err_m"] > tol)
        if over.size:
            worst = int(np.argmax(run["tcp_err_m"]))
            refusals.append(
                Refusal(
                    "tracking",
                    f"TCP {run['tcp_err_m'][worst] * 1e3:.1f} mm from the command at "
                    f"t = {cmds.times[worst]:.3f} s, over the {tol * 1e3:g} mm bound first at "
                    f"t = {cmds.times[over[0]]:.3f} s ({over.size} samples)",
                    time_s=float(cmds.times[over[0]]),
                    value=float(run["tcp_err_m"][worst]),
                    limit=tol,
                    count=int(over.size),
                )
            )
        contacts: _Contacts = run["contacts"]
        for pair in sorted(contacts.steps, key=lambda p: contacts.first_s[p]):
            refusals.append(
                Refusal(
                    "collision",
                    f"{pair[0]} / {pair[1]} in contact {contacts.depth_m[pair] * 1e3:.1f} mm deep "
                    f"from t = {contacts.first_s[pair]:.3f} s ({contacts.steps[pair]} steps)",
                    time_s=contacts.first_s[pair],
                    joint=" / ".join(pair),
                    value=contacts.depth_m[pair],
                    limit=self.embodiment.config.collision.tolerance_m,
                    count=contacts.steps[pair],
                )
            )
        metrics: dict[str, Any] = {
            "interpolation": cmds.interpolation,
            "commands": cmds.summary,
            "limit_ratios": command_ratios(cmds.q, cmds.rate_hz, limits),
            "jerk_limit": "derived" if derived else "declared",
            "tcp_tracking_mm": {
                "mean": float(run["tcp_err_m"].mean() * 1e3),
                "max": float(run["tcp_err_m"].max() * 1e3),
            },
            "tcp_tracking_deg_max": float(np.rad2deg(run["tcp_rot_err_rad"].max())),
            "joint_tracking_rad_max": float(run["joint_err_rad"].max()),
            "physics_steps_per_command": run["substeps"],
            "realtime_factor": run["realtime_factor"],
        }
        return Execution(self.name, refusals, metrics)


def _simulate(
    embodiment: Embodiment, cmds: Commands, obstacles: Boxes | None = None
) -> dict[str, Any]:
    """Run `cmds` in the robot's MJCF with the table (and `obstacles`); per-sample tracking
    errors and contacts."""
    sim = embodiment.config.sim
    period = 1.0 / cmds.rate_hz
    substeps = max(1, math.ceil(period / sim.timestep_s - 1e-9))
    spec = embodiment.robot_spec()
    add_boxes(spec, TABLE_BODY, table_box())
    if obstacles is not None and len(obstacles):
        add_boxes(spec, SCENE_BODY, obstacles)
    spec.option.timestep = period / substeps
    model = compile_spec(spec, f"{embodiment.name}: the executor's scene")
    data = mujoco.MjData(model)
    ref = mujoco.MjData(model)
    joints = embodiment.joint_names
    arm_act = np.array([model.actuator(a).id for a in embodiment.arm_actuator_names])
    eff_act = np.array([model.actuator(a).id for a in cmds.effector_names], dtype=int)
    qadr = np.array([model.joint(j).qposadr[0] for j in joints], dtype=int)
    sites = [model.site(embodiment.arm_for(t).tcp_site).id for t in embodiment.config.tools]
    owner = effector_bodies(embodiment, model)
    tolerance = embodiment.config.collision.tolerance_m
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    for d in (data, ref):
        if key >= 0:
            mujoco.mj_resetDataKeyframe(model, d, key)
        d.qpos[qadr] = cmds.q[0]
    data.ctrl[arm_act] = cmds.q[0]
    if eff_act.size:
        data.ctrl[eff_act] = cmds.effector[0]
    mujoco.mj_forward(model, data)
    for _ in range(int(round(sim.settle_s / model.opt.timestep))):
        mujoco.mj_step(model, data)
    m = cmds.q.shape[0]
    achieved = np.zeros((m, len(sites), 12))  # site position (3) and rotation matrix (9)
    commanded = np.zeros((m, len(sites), 12))
    joint_err = np.zeros(m)
    contacts = _Contacts({}, {}, {})
    wall = 0.0
    for i in range(m):
        data.ctrl[arm_act] = cmds.q[i]
        if eff_act.size:
            data.ctrl[eff_act] = cmds.effector[i]
        start = time.perf_counter()
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        wall += time.perf_counter() - start
        mujoco.mj_kinematics(model, data)  # poses of the state after the steps
        ref.qpos[qadr] = cmds.q[i]
        mujoco.mj_kinematics(model, ref)
        achieved[i, :, :3], achieved[i, :, 3:] = data.site_xpos[sites], data.site_xmat[sites]
        commanded[i, :, :3], commanded[i, :, 3:] = ref.site_xpos[sites], ref.site_xmat[sites]
        joint_err[i] = float(np.max(np.abs(data.qpos[qadr] - cmds.q[i]), initial=0.0))
        _record_contacts(model, data, owner, tolerance, float(cmds.times[i]), contacts)
    tcp_err = np.linalg.norm(achieved[..., :3] - commanded[..., :3], axis=-1).max(axis=1)
    R_a = achieved[..., 3:].reshape(m, len(sites), 3, 3)
    R_c = commanded[..., 3:].reshape(m, len(sites), 3, 3)
    cos = (np.einsum("nsij,nsij->ns", R_a, R_c) - 1.0) / 2.0  # trace(R_c^T R_a) = 1 + 2 cos
    rot_err = np.arccos(np.clip(cos, -1.0, 1.0)).max(axis=1)
    return {
        "tcp_err_m": tcp_err,
        "tcp_rot_err_rad": rot_err,
        "joint_err_rad": joint_err,
        "contacts": contacts,
        "substeps": substeps,
        "realtime_factor": float(m * period / max(wall, 1e-9)),
    }


def _record_contacts(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    owner: np.ndarray,
    tolerance_m: float,
    t_s: float,
    out: _Contacts,
) -> None:
    for contact in data.contact[: data.ncon]:
        if contact.dist >= -tolerance_m:
            continue
        b1, b2 = (int(model.geom_bodyid[g]) for g in (contact.geom1, contact.geom2))
        if owner[b1] >= 0 and owner[b1] == owner[b2]:
            continue
        n1, n2 = body_name(model, contact.geom1), body_name(model, contact.geom2)
        pair = (n1, n2) if n1 <= n2 else (n2, n1)
        out.first_s.setdefault(pair, t_s)
        out.steps[pair] = out.steps.get(pair, 0) + 1
        out.depth_m[pair] = max(out.depth_m.get(pair, 0.0), -float(contact.dist))
