"""A Sawyer's ToolPlan executed by another arm in Meta-World's task scene (`cross.py`).

Frames: the plan's `T_base_tcp` is in Meta-World's world frame (the Sawyer's base frame); the
arm's base sits at `T_world_base`, so its IK targets are `inv(T_world_base) @ T_base_tcp`. Both
plugins follow the TCP convention (+z out of the tool, +y the closing direction), so the pose
transfers unchanged. The arm starts at the first waypoint's IK solution (as the Sawyer's reset
puts its hand at the start), its joint servos follow the embodiment's joint plan at 80 Hz, the
gripper its own command from the plan's aperture (`binary_grip` with the plugin's `[effector]`
thresholds). Gripper commands are blocking, as on a real robot: after a change the plan's clock
stops until the gripper has settled (at most 1 s), since the 2F-85 closes in about 0.6 s where
Meta-World's expert lifts right after closing. The arm servos the pads' midpoint (where the
Sawyer's TCP is, `env.tcp_center`) onto the plan, not the fixed `tcp` site (`pad_shift`).
Meta-World's `evaluate_state` decides each step.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.ik.base import solve_trajectory
from tcidm_core.joint_plan import JointPlan
from tcidm_core.metaworld.cross import PREFIX, CrossScene, T_world_base, cross_scene
from tcidm_core.metaworld.env import CONTROL_HZ
from tcidm_core.tool_plan import ToolPlan

PAD_TCP = True
"""Servo the pads' midpoint, not the fixed `tcp` site, onto the plan (`pad_shift`)."""
SETTLE_MIN_STEPS = 4
SETTLE_MAX_STEPS = 80
SETTLE_VEL = 0.05
"""Blocking gripper commands: after the command changes the plan's clock stops until the
effector actuators move slower than `SETTLE_VEL` (their unit / s: rad/s for the 2F-85's
driver), after at least `SETTLE_MIN_STEPS` and at most `SETTLE_MAX_STEPS` control steps (1 s)."""


def pad_shift(scene: CrossScene, tool: str) -> np.ndarray:
    """Joint offset (rad) that puts the pads' midpoint (`env.tcp_center`, where the Sawyer's TCP
    is) where the fixed `tcp` site would be: the 2F-85's pads travel 18 mm along the approach axis
    over the stroke, so a closing grip would drag a part into the table. One least-squares step
    of the site's 6-D Jacobian over the arm joints (position along the TCP z only)."""
    model, data = scene.model, scene.data
    site = model.site(PREFIX + scene.embodiment.arm_for(tool).tcp_site).id
    z = data.site_xmat[site].reshape(3, 3)[:, 2]
    offset = float(np.dot(scene.env.tcp_center - data.site_xpos[site], z))
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, site)
    dofs = [model.jnt_dofadr[model.joint(PREFIX + j).id] for j in scene.embodiment.joint_names]
    J = np.vstack([jacp[:, dofs], jacr[:, dofs]])
    twist = np.concatenate([-offset * z, np.zeros(3)])
    return np.asarray(np.linalg.lstsq(J, twist, rcond=None)[0])


def _frame(times: np.ndarray, t: float) -> int:
    """The plan frame in force at time `t` (s): the last one at or before it."""
    return max(min(int(np.searchsorted(times, t, side="right")) - 1, len(times) - 1), 0)


def plan_in_base(plan: ToolPlan, T_base: np.ndarray) -> ToolPlan:
    """`plan` with its poses in the robot's base frame: `inv(T_base) @ T_base_tcp`."""
    T_inv = np.linalg.inv(T_base)
    tools = tuple(replace(t, T_base_tcp=T_inv @ t.T_base_tcp) for t in plan.tools)
    return replace(plan, tools=tools)


def start_q(embodiment: Embodiment, plan: ToolPlan) -> np.ndarray:
    """The arm's start (rad): IK of the first waypoint (`plan` in the base frame) from the home
    posture and from home with the last joint a quarter turn either way (the tool turned about
    its approach axis, within limits); the solution with the smallest residual, then the one
    nearest home."""
    home, lim = embodiment.home_q, embodiment.limits
    targets = {embodiment.tcp_frame(t.name): t.T_base_tcp[:1] for t in plan.tools}
    best: tuple[float, float, np.ndarray] | None = None
    for turn in (0.0, np.pi / 2, -np.pi / 2):
        seed = home.copy()
        seed[-1] = np.clip(seed[-1] + turn, lim.lower[-1], lim.upper[-1])
        sol = solve_trajectory(
            embodiment.ik_backend, targets, plan.times[:1], lim, embodiment.config.ik, None, seed
        )
        tol = embodiment.config.ik.pos_tol_m
        key = (max(float(sol.pos_err_m[0]), tol), float(np.linalg.norm(sol.q[0] - home)))
        if best is None or key < best[:2]:
            best = (*key, sol.q[0])
    assert best is not None
    return best[2]


@dataclass(frozen=True)
class CrossExecution:
    """Meta-World's verdict for the robot, IK residuals and TCP tracking (m)."""

    success: bool
    success_step: int | None
    steps: int
    tcp_err_m: np.ndarray
    """Per control step while the plan runs: |planned - achieved TCP position| (m); the achieved
    TCP is the pads' midpoint with `PAD_TCP`, else the `tcp` site."""
    unreachable: int
    """Waypoints whose IK residual exceeded the embodiment's `[ik]` tolerances."""
    joint_plan: JointPlan | None = None
    """The executed joint plan (base frame of the arm at `T_world_base`)."""


def execute_cross(
    embodiment: Embodiment,
    task: str,
    seed: int,
    plan: ToolPlan,
    T_base: np.ndarray | None = None,
    max_steps: int = 500,
) -> CrossExecution:
    """Solve `plan` (poses in Meta-World's world frame, times from the reset, s) on
    `embodiment` at `T_base`, start its arm at the first waypoint's solution (as the Sawyer's
    reset puts its hand at the start) and servo the joints along the solution at 80 Hz, the
    gripper on the embodiment's command, until Meta-World reports success or `max_steps`."""
    T_base = T_world_base() if T_base is None else T_base
    if len(plan.tools) != 1 or plan.tools[0].effector.type not in ("gripper", "none"):
        raise ConfigError(
            f"cross-embodiment Meta-World: need a plan of one gripper tool, got tools "
            f"{[(t.name, t.effector.type) for t in plan.tools]}"
        )
    plan_b = plan_in_base(plan, T_base)
    joint_plan = embodiment.solve(plan_b, q0=start_q(embodiment, plan_b))
    scene = cross_scene(task, seed, embodiment, joint_plan.q[0], T_base)
    try:
        return _run(scene, plan, joint_plan, max_steps)
    finally:
        scene.env.close()


def _run(
    scene: CrossScene, plan: ToolPlan, joint_plan: JointPlan, max_steps: int
) -> CrossExecution:
    embodiment, tool = scene.embodiment, plan.tools[0]
    model, data, env = scene.model, scene.data, scene.env
    arm = [model.actuator(PREFIX + n).id for n in embodiment.joint_names]
    n_arm = len(arm)
    extra = [model.actuator(PREFIX + n).id for n in joint_plan.actuator_names[n_arm:]]
    eff = joint_plan.ctrl[:, n_arm:]
    stroke = embodiment.gripper_stroke_m(tool.name)
    if stroke is not None and eff.shape[1]:
        opened = np.array(
            [v[0] for v in embodiment.aperture_ctrl(tool.name, np.array([stroke])).values()]
        )
        closed = np.any(np.abs(eff - opened) > 1e-6, axis=1)
    else:
        closed = np.zeros(plan.n_frames, dtype=bool)
    times = plan.times
    p_plan = tool.T_base_tcp[:, :3, 3]
    dt = 1.0 / CONTROL_HZ
    errors: list[float] = []
    first: int | None = None
    tau, k_prev, held = 0.0, 0, -1  # plan clock (s), its frame, steps held (-1: not holding)
    step = 0
    while step < max_steps:
        k = _frame(times, tau)
        if closed[k] != closed[k_prev]:
            held = 0
        k_prev = k
        if held >= 0:
            settled = held >= SETTLE_MIN_STEPS and bool(
                np.all(np.abs(data.actuator_velocity[extra]) < SETTLE_VEL)
            )
            held = -1 if settled or held >= SETTLE_MAX_STEPS else held + 1
        t_ref = tau if held >= 0 else tau + dt
        q_ref = np.array([np.interp(t_ref, times, joint_plan.q[:, j]) for j in range(n_arm)])
        data.ctrl[arm] = q_ref + (pad_shift(scene, tool.name) if PAD_TCP else 0.0)
        if extra:
            data.ctrl[extra] = eff[k]
        if tau <= times[-1]:
            p_ref = np.array([np.interp(tau, times, p_plan[:, i]) for i in range(3)])
            p_now = env.tcp_center if PAD_TCP else scene.tcp_world(tool.name)
            errors.append(float(np.linalg.norm(p_ref - p_now)))
        mujoco.mj_step(model, data, nstep=env.frame_skip)
        mujoco.mj_rnePostConstraint(model, data)
        step += 1
        tau = t_ref
        for site in env._target_site_config:
            env._set_pos_site(*site)
        mujoco.mj_forward(model, data)
        space = env.sawyer_observation_space
        obs = np.clip(env._get_obs(), space.low, space.high)
        action = np.array([0.0, 0.0, 0.0, 1.0 if closed[k] else -1.0])
        _, info = env.evaluate_state(obs, action)
        if info["success"]:
            first = step
            break
    return CrossExecution(
        first is not None,
        first,
        step,
        np.array(errors),
        int((~joint_plan.reachable).sum()),
        joint_plan,
    )


def cross_row(method: str, ex: CrossExecution) -> dict[str, Any]:
    """The benchmark's columns of one cross-embodiment execution (as for the Sawyer's replay)."""
    return {
        method: ex.success,
        f"{method}_step": ex.success_step,
        f"{method}_track_mm": float(ex.tcp_err_m.mean() * 1e3) if ex.tcp_err_m.size else None,
        f"{method}_unreachable": ex.unreachable,
    }
