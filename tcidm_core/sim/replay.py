"""Execute a `JointPlan` in MuJoCo and measure what the robot really did.

Position control at the plan's rate (commands interpolated linearly between waypoints), physics at
the config's timestep (>= 500 Hz). At every waypoint it records the achieved TCP pose of each tool
against the commanded one (forward kinematics of the planned `q`), the measured effector state,
and the positions of tracked bodies. Optionally writes `execution.mp4` from a scene camera, by
default the core's `tcidm/view`, framed on the robot and the plan's TCP path (`sim.view`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import JointMismatchError
from tcidm_core.ik.base import pose_errors
from tcidm_core.joint_plan import JointPlan
from tcidm_core.mujoco_errors import mujoco_errors
from tcidm_core.sim.video import VideoWriter
from tcidm_core.sim.view import VIEW_CAMERA, add_view_camera, check_reserved_cameras, frame_view

Observer = Callable[[mujoco.MjModel, mujoco.MjData, int], None]
"""Called as `observer(model, data, k)` at waypoint k, after the replay's own records."""
StepObserver = Callable[[mujoco.MjModel, mujoco.MjData, float], None]
"""Called as `observer(model, data, t_s)` after every physics step; `t_s` on the plan's clock."""


@dataclass
class ReplayResult:
    """Per-waypoint records of a replay; times (s) from the plan's first waypoint."""

    times: np.ndarray
    tcp_achieved: dict[str, np.ndarray]
    tcp_commanded: dict[str, np.ndarray]
    pos_err_m: np.ndarray
    rot_err_rad: np.ndarray
    effector_measured: dict[str, np.ndarray]
    body_pos: dict[str, np.ndarray]
    final_body_pos: dict[str, np.ndarray]
    realtime_factor: float
    video_path: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {
            "waypoints": int(self.times.shape[0]),
            "duration_s": float(self.times[-1] - self.times[0]) if self.times.size else 0.0,
            "tracking_pos_err_mm": {
                "mean": float(self.pos_err_m.mean() * 1e3),
                "max": float(self.pos_err_m.max() * 1e3),
            },
            "tracking_rot_err_deg": {
                "mean": float(np.rad2deg(self.rot_err_rad.mean())),
                "max": float(np.rad2deg(self.rot_err_rad.max())),
            },
            "realtime_factor": self.realtime_factor,
            "video": str(self.video_path) if self.video_path else None,
        }


def _site_pose(data: mujoco.MjData, site_id: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = data.site_xmat[site_id].reshape(3, 3)
    T[:3, 3] = data.site_xpos[site_id]
    return T


def replay(
    embodiment: Embodiment,
    plan: JointPlan,
    spec: mujoco.MjSpec | None = None,
    video_path: Path | None = None,
    camera: str | None = None,
    track_bodies: Sequence[str] = (),
    hold_s: float | None = None,
    observers: Sequence[Observer] = (),
    step_observers: Sequence[StepObserver] = (),
) -> ReplayResult:
    """Run `plan` on `embodiment` inside `spec` (default: the bare robot) and record the result.

    The robot starts at `plan.q[0]` and holds `plan.ctrl[0]` for `[sim].settle_s` before the
    plan's clock starts; after the last waypoint it holds the last command for `hold_s`.
    `observers` see the simulation at every waypoint (e.g. to render it). After `mj_step` the
    derived quantities (`xpos`, `site_xpos`) lag `qpos` by one step; an observer may call
    `mj_kinematics` to refresh them: the next step recomputes everything, so physics is unchanged.
    `step_observers` see every physics step of the plan and the hold (e.g. to time note onsets).
    The video is filmed from `camera` of the scene, or, when None, from the core's camera
    `tcidm/view`, added to `spec` and aimed at the robot and the commanded TCP path.
    """
    plan.require_joints(embodiment.joint_names)
    sim = embodiment.config.sim
    view = camera if camera is not None else VIEW_CAMERA
    with mujoco_errors(f"replay on {embodiment.name}: the simulated scene"):
        if spec is None:
            spec = embodiment.robot_spec()
            check_reserved_cameras(spec, f"embodiment {embodiment.name!r}")
        spec.option.timestep = sim.timestep_s
        if video_path is not None and camera is None:
            add_view_camera(spec)
        model = spec.compile()
    data = mujoco.MjData(model)
    try:
        act_ids = np.array([model.actuator(name).id for name in plan.actuator_names])
        qadr = np.array([model.joint(name).qposadr[0] for name in plan.joint_names], dtype=int)
        body_ids = {name: model.body(name).id for name in track_bodies}
    except KeyError as exc:
        raise JointMismatchError(f"replay: the simulated model has no element {exc}") from None
    tools = list(embodiment.config.tools)
    sites = {t: model.site(embodiment.arm_for(t).tcp_site).id for t in tools}
    data.qpos[qadr] = plan.q[0]
    data.ctrl[act_ids] = plan.ctrl[0]
    mujoco.mj_forward(model, data)
    for _ in range(int(round(sim.settle_s / sim.timestep_s))):
        mujoco.mj_step(model, data)

    n = plan.n_waypoints
    t_plan = plan.times - plan.times[0]
    commanded = {t: np.empty((n, 4, 4)) for t in tools}
    for k in range(n):
        for tool, T in embodiment.fk(plan.q[k]).items():
            commanded[tool][k] = T
    achieved = {t: np.empty((n, 4, 4)) for t in tools}
    effector = {t: np.zeros(n) for t in tools}
    body_pos = {b: np.empty((n, 3)) for b in track_bodies}
    writer = None
    if video_path is not None:
        if camera is None:
            path = np.concatenate([T[:, :3, 3] for T in commanded.values()])
            frame_view(model, data, path, aspect=sim.video_width / sim.video_height)
        writer = VideoWriter(video_path, model, sim, view, fps=plan_fps(plan))

    t0 = data.time
    wall = 0.0
    k = 0
    hold = sim.hold_s if hold_s is None else hold_s
    n_steps = int(np.ceil((t_plan[-1] + hold) / sim.timestep_s))
    for step in range(n_steps + 1):
        t = data.time - t0
        while k < n and t >= t_plan[k] - 1e-9:
            for tool in tools:
                achieved[tool][k] = _site_pose(data, sites[tool])
            for tool, value in embodiment.measure_effectors(model, data).items():
                if tool in effector:
                    effector[tool][k] = value
            for name, bid in body_ids.items():
                body_pos[name][k] = data.xpos[bid]
            if writer is not None:
                writer.add(data)
            for observer in observers:
                observer(model, data, k)
            k += 1
        if step == n_steps:
            break
        data.ctrl[act_ids] = _interp(t_plan, plan.ctrl, t)
        start = time.perf_counter()
        mujoco.mj_step(model, data)
        wall += time.perf_counter() - start
        for step_observer in step_observers:
            step_observer(model, data, data.time - t0)
    if writer is not None:
        writer.close()

    pos = np.zeros(n)
    rot = np.zeros(n)
    for tool in tools:
        for k in range(n):
            dp, dr = pose_errors(commanded[tool][k], achieved[tool][k])
            pos[k] = max(pos[k], dp)
            rot[k] = max(rot[k], dr)
    return ReplayResult(
        times=plan.times.copy(),
        tcp_achieved=achieved,
        tcp_commanded=commanded,
        pos_err_m=pos,
        rot_err_rad=rot,
        effector_measured=effector,
        body_pos=body_pos,
        final_body_pos={name: data.xpos[bid].copy() for name, bid in body_ids.items()},
        realtime_factor=float((data.time - t0) / max(wall, 1e-9)),
        video_path=video_path,
    )


def plan_fps(plan: JointPlan) -> float:
    return float(1.0 / np.median(np.diff(plan.times))) if plan.n_waypoints > 1 else 30.0


def _interp(t_plan: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    if t <= t_plan[0]:
        return values[0]
    if t >= t_plan[-1]:
        return values[-1]
    j = int(np.searchsorted(t_plan, t, side="right") - 1)
    a = (t - t_plan[j]) / (t_plan[j + 1] - t_plan[j])
    return (1.0 - a) * values[j] + a * values[j + 1]
