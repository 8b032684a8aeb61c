"""The scripted expert motion a bundle shows: a pick-and-place solved on the embodiment itself.

The task (cube and target on the table, base frame, metres) is drawn from a seed; the ToolPlan
is `pick_place_plan`, solved with the embodiment's own IK (`Embodiment.solve`), so the video shows
the robot's real kinematics. The clip is a window of the plan's frames.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tcidm_core.demos.pick_place import PickPlaceTask, pick_place_plan
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError, TcidmError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.render.options import RenderOptions
from tcidm_core.tool_plan import ToolPlan

INSTRUCTION = "pick up the red cube and place it on the green target"
FPS = 30.0


@dataclass(frozen=True)
class ExpertMotion:
    """The expert's plan, its joint solution up to the clip's end, and the rendered frames.

    `frames` index the waypoints of `joint_plan` (= frames of `tool_plan`) shown in the video;
    `joint_plan` stops at the last of them (physics runs from the plan's start).
    """

    tool: str
    task: PickPlaceTask
    tool_plan: ToolPlan
    joint_plan: JointPlan
    frames: np.ndarray
    instruction: str = INSTRUCTION

    @property
    def fps(self) -> float:
        return self.tool_plan.fps

    def tcp_path(self) -> np.ndarray:
        """Planned TCP positions (m, base frame) of the rendered frames, (N, 3)."""
        return self.tool_plan.tool(self.tool).T_base_tcp[self.frames, :3, 3]


def gripper_tool(embodiment: Embodiment) -> str:
    """The one gripper tool of `embodiment`; the pick-and-place expert needs exactly one."""
    grippers = [t for t in embodiment.config.tools if embodiment.gripper_stroke_m(t) is not None]
    if len(embodiment.config.tools) != 1 or len(grippers) != 1:
        raise TcidmError(
            f"render: {embodiment.name} has tools {sorted(embodiment.config.tools)}; the "
            "pick-and-place expert needs exactly one tool, a gripper"
        )
    return grippers[0]


def sample_task(rng: np.random.Generator, vary_aperture: bool = False) -> PickPlaceTask:
    """Cube in x 0.42-0.62 m, |y| <= 0.25 m; target 0.2-0.35 m away, x 0.35-0.65, |y| <= 0.3.

    `vary_aperture` (training renders): also close in the air first, to 0-0.8 of the stroke,
    and keep the opened gripper around the placed cube for 0.3-1.0 s."""
    while True:
        cube = np.array([rng.uniform(0.42, 0.62), rng.uniform(-0.25, 0.25)])
        angle = rng.uniform(0, 2 * np.pi)
        target = cube + rng.uniform(0.2, 0.35) * np.array([np.cos(angle), np.sin(angle)])
        if 0.35 <= target[0] <= 0.65 and abs(target[1]) <= 0.3:
            task = PickPlaceTask(
                cube_xy=(float(cube[0]), float(cube[1])),
                target_xy=(float(target[0]), float(target[1])),
                fps=FPS,
                cube_yaw_rad=float(rng.uniform(-0.8, 0.8)),
                place_yaw_rad=float(rng.uniform(-0.8, 0.8)),
                carry_tilt_rad=float(rng.uniform(-0.3, 0.3)),
            )
            if vary_aperture:
                air, dwell = rng.uniform(0.0, 0.8), rng.uniform(0.3, 1.0)
                task = replace(task, air_grip=float(air), release_dwell_s=float(dwell))
            return task


def clip_frames(times_s: np.ndarray, options: RenderOptions) -> np.ndarray:
    """Indices of the frames in [start_s, start_s + duration_s], at most `max_frames` of them."""
    t = times_s - times_s[0]
    end = np.inf if options.duration_s is None else options.start_s + options.duration_s
    frames = np.flatnonzero((t >= options.start_s - 1e-9) & (t <= end + 1e-9))
    if options.max_frames is not None:
        frames = frames[: options.max_frames]
    if frames.size == 0:
        raise ConfigError(
            f"render clip: start {options.start_s} s is past the end of the expert plan "
            f"({t[-1]:.2f} s)"
        )
    return frames


def expert_motion(
    embodiment: Embodiment, rng: np.random.Generator, options: RenderOptions, tries: int = 10
) -> ExpertMotion:
    """Draw a task whose plan is reachable over the clip and solve it (IK) on `embodiment`."""
    tool = gripper_tool(embodiment)
    for _ in range(tries):
        task = sample_task(rng, options.vary_aperture)
        plan = pick_place_plan(embodiment, task, tool=tool)
        frames = clip_frames(plan.times, options)
        joint_plan = _head(embodiment.solve(plan, retime=False), int(frames[-1]) + 1)
        if joint_plan.reachable.all():
            return ExpertMotion(tool, task, plan, joint_plan, frames)
    raise TcidmError(f"render: no reachable pick-and-place task for {embodiment.name} in {tries}")


def solve_task(
    embodiment: Embodiment, tool: str, task: PickPlaceTask, options: RenderOptions
) -> tuple[ExpertMotion, JointPlan]:
    """The expert motion of `task` over the clip, and the joint plan of the whole task."""
    plan = pick_place_plan(embodiment, task, tool=tool)
    frames = clip_frames(plan.times, options)
    full = embodiment.solve(plan, retime=False)
    return ExpertMotion(tool, task, plan, _head(full, int(frames[-1]) + 1), frames), full


def _head(plan: JointPlan, n: int) -> JointPlan:
    return JointPlan(
        times=plan.times[:n],
        q=plan.q[:n],
        joint_names=plan.joint_names,
        ctrl=plan.ctrl[:n],
        actuator_names=plan.actuator_names,
        ik_pos_err_m=plan.ik_pos_err_m[:n],
        ik_rot_err_rad=plan.ik_rot_err_rad[:n],
        reachable=plan.reachable[:n],
    )
