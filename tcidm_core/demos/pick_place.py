"""Pick a cube from the table and place it on a target: scripted ToolPlan -> IK -> MuJoCo replay.

Success is judged from simulation state only: the cube must have been lifted (its centre rose at
least `LIFT_CHECK_M`) and must rest within `SUCCESS_RADIUS_M` of the target at the end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from mink.lie import SO3

if TYPE_CHECKING:
    pass

from tcidm_core.camera import PinholeCamera
from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.ik.retime import timing_summary
from tcidm_core.joint_plan import JointPlan
from tcidm_core.motion import Keyframe, sample_keyframes
from tcidm_core.sim.replay import ReplayResult, replay
from tcidm_core.sim.scene import FRONT_CAMERA, Box, Marker, compose_scene
from tcidm_core.sim.view import PREFIX
from tcidm_core.tool_plan import ToolPlan

CUBE_HALF_M = 0.025
LIFT_CHECK_M = 0.05
SUCCESS_RADIUS_M = 0.02
FACE_TURN_S = 3.0
FACE_HOLD_S = 0.5
"""Face-on motions: seconds to turn from the lift to face the camera (and back), and to hold."""
R_TOP_DOWN = np.diag([1.0, -1.0, -1.0])
"""TCP orientation for a top-down grasp: approach (+z) points down, fingers close along world y."""


@dataclass(frozen=True)
class PickPlaceTask:
    """Cube start and target positions on the table (m, base frame; z of the cube centre)."""

    cube_xy: tuple[float, float] = (0.5, -0.15)
    target_xy: tuple[float, float] = (0.45, 0.2)
    fps: float = 30.0
    lift_m: float = 0.15
    cube_yaw_rad: float = 0.3
    """Yaw of the cube on the table (rad): the grasp turns with it."""
    place_yaw_rad: float = -0.4
    """Yaw of the gripper when it places the cube (rad)."""
    carry_tilt_rad: float = 0.25
    """Tilt of the gripper about the world x axis half way through the transport (rad)."""
    air_grip: float | None = None
    """If set, the gripper first closes to this normalised aperture at home and reopens (1.5 s
    more at the start): training renders see apertures with no object between the fingers."""
    release_dwell_s: float = 0.0
    """Extra time (s) the opened gripper stays around the placed cube before it rises."""
    carry_tilt_axis_rad: float = 0.0
    """Azimuth (rad, in the table plane from world x) of the axis of `carry_tilt_rad`."""
    face_dir: tuple[float, float, float] | None = None
    """If set, half way through the transport the approach axis (TCP +z) turns to this unit
    vector (base frame, e.g. towards a camera) at height `face_z_m`, rolled by `face_roll_rad`
    about it, in `FACE_TURN_S`, holds for `FACE_HOLD_S` and turns back in `FACE_TURN_S` to above
    the target; `carry_tilt_rad` is then unused."""
    face_roll_rad: float = 0.0
    face_z_m: float = 0.3


def pick_place_plan(embodiment: Embodiment, task: PickPlaceTask, tool: str = "gripper") -> ToolPlan:
    """A scripted top-down pick-and-place TCP trajectory with gripper apertures."""
    stroke = embodiment.gripper_stroke_m(tool)
    if stroke is None:
        raise TcidmError(f"{embodiment.name}: tool {tool!r} is not a gripper; pick-place needs one")
    T_home = embodiment.fk(embodiment.home_q)[tool]

    def pose(x: float, y: float, z: float, yaw: float, tilt: float = 0.0) -> np.ndarray:
        ct, st = np.cos(tilt), np.sin(tilt)
        R_tilt = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]])
        if task.carry_tilt_axis_rad != 0.0:  # tilt about a horizontal axis at that azimuth
            R_axis = _yaw_matrix(task.carry_tilt_axis_rad)
            R_tilt = R_axis @ R_tilt @ R_axis.T
        T = np.eye(4)
        T[:3, :3] = R_tilt @ _yaw_matrix(yaw) @ R_TOP_DOWN
        T[:3, 3] = [x, y, z]
        return T

    cx, cy = task.cube_xy
    tx, ty = task.target_xy
    z_grasp = CUBE_HALF_M
    z_above = CUBE_HALF_M + 0.12
    z_lift = CUBE_HALF_M + task.lift_m
    z_place = CUBE_HALF_M + 0.004
    open_m, closed_m = stroke, 0.0
    a, b = task.cube_yaw_rad, task.place_yaw_rad
    mx, my = (cx + tx) / 2, (cy + ty) / 2
    keys = [Keyframe(0.0, T_home, open_m)]
    t0 = 0.0
    if task.air_grip is not None:
        air_m = float(np.clip(task.air_grip, 0.0, 1.0)) * stroke
        keys += [Keyframe(0.6, T_home, air_m), Keyframe(0.9, T_home, air_m)]
        keys += [Keyframe(1.5, T_home, open_m)]
        t0 = 1.5
    dwell = task.release_dwell_s
    keys += [
        Keyframe(t0 + 2.0, pose(cx, cy, z_above, a), open_m),
        Keyframe(t0 + 3.2, pose(cx, cy, z_grasp, a), open_m),
        Keyframe(t0 + 3.5, pose(cx, cy, z_grasp, a), open_m),
        Keyframe(t0 + 4.2, pose(cx, cy, z_grasp, a), closed_m),
        Keyframe(t0 + 5.4, pose(cx, cy, z_lift, a), closed_m),
    ]
    if task.face_dir is None:
        mid = pose(mx, my, z_lift + 0.03, (a + b) / 2, task.carry_tilt_rad)
        keys += [Keyframe(t0 + 6.3, mid, closed_m)]
    else:
        mid = _face_pose(pose(mx, my, task.face_z_m, (a + b) / 2), task)
        t_face = t0 + 5.4 + FACE_TURN_S
        keys += [Keyframe(t_face, mid, closed_m), Keyframe(t_face + FACE_HOLD_S, mid, closed_m)]
        t0 = t_face + FACE_HOLD_S + FACE_TURN_S - 7.2  # as long to turn back above the target
    keys += [
        Keyframe(t0 + 7.2, pose(tx, ty, z_lift, b), closed_m),
        Keyframe(t0 + 8.4, pose(tx, ty, z_place, b), closed_m),
        Keyframe(t0 + 9.0, pose(tx, ty, z_place, b), open_m),
        *([Keyframe(t0 + 9.0 + dwell, pose(tx, ty, z_place, b), open_m)] if dwell > 0 else []),
        Keyframe(t0 + 10.0 + dwell, pose(tx, ty, z_above, b), open_m),
    ]
    times, poses, aperture_m = sample_keyframes(keys, task.fps)
    return ToolPlan.single(
        tool, times, poses, GripperState.from_metres(aperture_m, stroke), fps=task.fps
    )


def _yaw_matrix(yaw_rad: float) -> np.ndarray:
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _face_pose(T_top_down: np.ndarray, task: PickPlaceTask) -> np.ndarray:
    """`T_top_down` turned by the smallest rotation that takes its approach axis (+z) onto
    `task.face_dir`, then rolled by `task.face_roll_rad` about that axis."""
    assert task.face_dir is not None
    z_from = T_top_down[:3, 2]
    z_to = np.asarray(task.face_dir, dtype=float) / np.linalg.norm(task.face_dir)
    axis = np.cross(z_from, z_to)
    angle = np.arctan2(np.linalg.norm(axis), float(z_from @ z_to))
    turn = SO3.exp(axis / max(np.linalg.norm(axis), 1e-12) * angle)
    roll = SO3.exp(z_to * task.face_roll_rad)
    T = T_top_down.copy()
    T[:3, :3] = (roll @ turn).as_matrix() @ T_top_down[:3, :3]
    return T


@dataclass
class PickPlaceOutcome:
    tool_plan: ToolPlan
    joint_plan: JointPlan
    replay: ReplayResult
    lifted_m: float
    final_error_m: float
    timing: dict[str, Any] = field(default_factory=dict)
    """How retiming within the joint limits moved the plan (`ik/retime.py` `timing_summary`)."""

    @property
    def success(self) -> bool:
        return self.lifted_m >= LIFT_CHECK_M and self.final_error_m <= SUCCESS_RADIUS_M

    def report(self) -> dict[str, Any]:
        jp = self.joint_plan
        return {
            "success": self.success,
            "cube_lift_m": self.lifted_m,
            "cube_final_error_m": self.final_error_m,
            "criteria": {"lift_min_m": LIFT_CHECK_M, "final_error_max_m": SUCCESS_RADIUS_M},
            "ik": {
                "waypoints": jp.n_waypoints,
                "unreachable": jp.unreachable_waypoints.tolist(),
                "pos_err_mm_max": float(jp.ik_pos_err_m.max() * 1e3),
                "rot_err_deg_max": float(np.rad2deg(jp.ik_rot_err_rad.max())),
            },
            "timing": self.timing,
            "sim": self.replay.summary(),
        }


def pick_place_scene(
    embodiment: Embodiment, task: PickPlaceTask, obstacles: Sequence[Box] = ()
) -> mujoco.MjSpec:
    """The scene the demo executes in: the robot at the table, the cube at its start, the
    target marker, `obstacles` (other boxes on the table) and the core's cameras."""
    cube_start = (task.cube_xy[0], task.cube_xy[1], CUBE_HALF_M)
    return compose_scene(
        embodiment.robot_spec(),
        objects=[
            *obstacles,
            Box(
                "cube",
                (CUBE_HALF_M,) * 3,
                cube_start,
                mass_kg=0.1,
                friction=1.2,
                yaw_rad=task.cube_yaw_rad,
            ),
        ],
        markers=[Marker("target", (task.target_xy[0], task.target_xy[1], 0.0005))],
        timestep_s=embodiment.config.sim.timestep_s,
    )


def run_pick_place(
    embodiment: Embodiment,
    task: PickPlaceTask | None = None,
    plan: ToolPlan | None = None,
    video_path: Path | None = None,
    q0: np.ndarray | None = None,
    obstacles: Sequence[Box] = (),
    camera: PinholeCamera | None = None,
) -> PickPlaceOutcome:
    """Solve `plan` (default: the scripted one) on `embodiment` and execute it next to the cube.

    `q0`: the robot's measured state at the first frame; `obstacles`: other boxes on the table;
    `camera`: render the execution video from this camera (e.g. the plan video's) instead of
    the scene's `tcidm/front` camera.
    """
    task = task or PickPlaceTask()
    plan = plan or pick_place_plan(embodiment, task)
    joint_plan = embodiment.solve(plan, q0=q0)
    scene = pick_place_scene(embodiment, task, obstacles)
    view = FRONT_CAMERA
    if camera is not None:
        view = PREFIX + "plan"
        camera.add_to_spec(scene, view)
    result = replay(
        embodiment, joint_plan, scene, video_path=video_path, camera=view, track_bodies=["cube"]
    )
    cube = result.body_pos["cube"]
    final = result.final_body_pos["cube"]
    target = np.array([task.target_xy[0], task.target_xy[1], CUBE_HALF_M])
    return PickPlaceOutcome(
        tool_plan=plan,
        joint_plan=joint_plan,
        replay=result,
        lifted_m=float(cube[:, 2].max() - CUBE_HALF_M),
        final_error_m=float(np.linalg.norm(final - target)),
        timing=timing_summary(
            joint_plan.q, joint_plan.tool_plan_times, joint_plan.times, embodiment.limits
        ),
    )
