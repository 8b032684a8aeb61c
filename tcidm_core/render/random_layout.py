"""Draw and check a scene of the randomized family (`randomized`) for a seed.

Streams (`layout.streams`): "task" draws the motion and the distractors' shapes and places,
"camera" the camera (and the face-on direction), "scene" the looks (lights, surfaces, gripper
look, distractor colours), "occluder" the bars, "depth" the depth model. Forcing a look, the
distractor colours or the occluders therefore keeps the seed's camera and motion.

A draw is re-drawn (counted in `scene["redraws"]`) when
- "ik": the expert's joint plan of the whole task is not reachable (Panda joint limits, reach);
- "cube": in a physics run of the whole task the cube is not lifted by `LIFT_CHECK_M` or not
  placed within `SUCCESS_RADIUS_M` of the target;
- "view": the camera fails the checks of `layout.check_camera` (in view, clear of the robot,
  at least `MIN_VISIBLE_FRAME0` of the tool visible in frame 0 and `MIN_VISIBLE` in the other
  check frames; the held cube hides more of a face-on tool); up to `CAMERAS_PER_TASK` cameras
  are tried per task (and, face-on, up to three rolls about the approach axis per camera, at
  most `FACE_IK_TRIES` solves per task).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.demos.pick_place import (
    CUBE_HALF_M,
    LIFT_CHECK_M,
    SUCCESS_RADIUS_M,
    PickPlaceTask,
    pick_place_plan,
)
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.mujoco_errors import compile_spec
from tcidm_core.render import randomized as rnd
from tcidm_core.render.expert import ExpertMotion, clip_frames, gripper_tool, solve_task
from tcidm_core.render.layout import (
    CHECK_FRAMES,
    MIN_VISIBLE_FRAME0,
    PARKED,
    Layout,
    check_camera,
    draw_occluder,
    path_in_view,
    robot_points,
    streams,
)
from tcidm_core.render.options import RenderOptions
from tcidm_core.render.sampling import sample_camera
from tcidm_core.render.scene import OCCLUDER, build_spec
from tcidm_core.render.tool import tool_geom_ids
from tcidm_core.render.variation import Lighting, Occluder, SceneVariation
from tcidm_core.render.visibility import ToolView
from tcidm_core.sim.replay import replay
from tcidm_core.sim.scene import Box, compose_scene

TASKS = 60
CAMERAS_PER_TASK = 6
MIN_VISIBLE = 0.5
OCCLUDER_RADIUS_M = (0.008, 0.025)
OCCLUDER_TRIES = 60
FACE_ROLLS_DEG = (0.0, -90.0, 90.0)
"""Face-on: added to the drawn roll in turn while the expert's plan is not reachable."""
FACE_IK_TRIES = 6
"""Face-on: IK solves per task (over its cameras and rolls) before the task is re-drawn."""


def plan_randomized(embodiment: Embodiment, options: RenderOptions) -> Layout:
    """Draw a randomized scene for `options.seed`, re-drawing what fails a check (module)."""
    rngs = streams(options.seed)
    tool = gripper_tool(embodiment)
    redraws: Counter[str] = Counter()
    for _ in range(TASKS):
        task, face_on = rnd.sample_task(rngs["task"])
        shapes = rnd.sample_distractors(rngs["task"], task, options.distractor_range)
        found = _draw_camera(
            embodiment, tool, task, face_on, shapes, options, rngs["camera"], redraws
        )
        if found is not None:
            break
    else:
        raise TcidmError(
            f"render: no randomized scene out of {TASKS} tasks passes the checks (seed "
            f"{options.seed}; re-draws {dict(redraws)}); try another seed or a shorter clip"
        )
    motion, variation, view, adr, local, fractions = found
    try:
        occluders: list[Occluder] = []
        count = occluder_count(rngs["occluder"], options.occluder)
        for i in range(count):
            name = OCCLUDER if i == 0 else f"{OCCLUDER}{i}"
            try:
                occ, local, fractions = draw_occluder(
                    view,
                    adr,
                    motion,
                    local,
                    variation.camera,
                    rngs["occluder"],
                    OCCLUDER_TRIES,
                    name=name,
                    radius_m=OCCLUDER_RADIUS_M,
                )
            except TcidmError:
                if i == 0:
                    raise  # no bar at all: as the demo's occluder, an error
                break  # a second bar would hide too much of frame 0: one is enough
            occluders.append(occ)
    finally:
        view.close()
    variation = _paint(variation, rngs["scene"], options)
    variation = replace(
        variation,
        occluder=occluders[0] if occluders else None,
        more_occluders=tuple(occluders[1:]),
        draws={
            **variation.draws,
            "occluders_drawn": count,
            "redraws": {k: redraws[k] for k in ("ik", "cube", "view")},
        },
    )
    return Layout(motion, variation, motion.frames[local], fractions, rngs["depth"])


CHECK_LIGHTING = Lighting((0.0, 0.0, -1.0), (0.5, 0.5, 0.5), 0.3, 0.2, 0.3)
"""Lights of the check model (segmentation renders do not depend on them)."""


def _draw_camera(
    embodiment: Embodiment,
    tool: str,
    task: PickPlaceTask,
    face_on: bool,
    shapes: tuple[Box, ...],
    options: RenderOptions,
    rng: np.random.Generator,
    redraws: Counter[str],
) -> tuple[ExpertMotion, SceneVariation, ToolView, np.ndarray, np.ndarray, np.ndarray] | None:
    """A camera (and, face-on, the motion facing it) that passes the checks, or None."""
    path = _tcp_path(embodiment, tool, task, options)  # the face-on turn changes little of it
    centre = 0.5 * (path.min(axis=0) + path.max(axis=0)) + [0.0, 0.0, 0.05]
    solved = None if face_on else _solve(embodiment, tool, task, options, redraws)
    if solved is None and not face_on:
        return None
    view: ToolView | None = None
    robot = np.zeros((0, 3))
    ik_tries = 0
    for _ in range(CAMERAS_PER_TASK):
        camera, params = sample_camera(
            rng, centre, options.width, options.height, rnd.CAMERA_ELEVATION_DEG
        )
        if face_on:  # the roll about the approach axis is free: off a joint limit, try another
            facing = rnd.face_camera(task, camera.T_base_camera[:3, 3], rng)
            solved = None
            if ik_tries >= FACE_IK_TRIES:
                break  # this cube and target seem out of the Panda's reach face-on
            if path_in_view(camera, _tcp_path(embodiment, tool, facing, options)):
                for roll_deg in FACE_ROLLS_DEG:
                    ik_tries += 1
                    roll = facing.face_roll_rad + np.deg2rad(roll_deg)
                    rolled = replace(facing, face_roll_rad=roll)
                    solved = _solve(embodiment, tool, rolled, options, redraws)
                    if solved is not None:
                        break
            else:
                redraws["view"] += 1
            if solved is None:
                continue
        assert solved is not None
        motion, full = solved
        variation = SceneVariation(
            task=motion.task,
            camera=camera,
            camera_params=params,
            lighting=CHECK_LIGHTING,
            distractors=shapes,
            gripper_texture="stock",
            table_texture="plain",
            texture_seed=0,
            family="randomized",
            floor_texture="plain",
        )
        if view is None:  # the check model: cube, target and distractors are the task's
            view, adr = _check_view(embodiment, tool, variation, options)
        local = _check_frames(motion)
        if face_on or robot.size == 0:
            robot = robot_points(view, adr, motion, local)
        fractions = check_camera(
            view, adr, motion, local, camera, robot, MIN_VISIBLE, MIN_VISIBLE_FRAME0
        )
        if fractions is None:
            redraws["view"] += 1
            continue
        if not _cube_placed(embodiment, motion.task, full):  # last: the costliest check
            redraws["cube"] += 1
            if not face_on:
                break  # the same motion with another camera would drop it again
            continue
        draws = {"face_on": face_on, **_facing(motion, camera)}
        return motion, replace(variation, draws=draws), view, adr, local, fractions
    if view is not None:
        view.close()
    return None


def _solve(
    embodiment: Embodiment,
    tool: str,
    task: PickPlaceTask,
    options: RenderOptions,
    redraws: Counter[str],
) -> tuple[ExpertMotion, JointPlan] | None:
    """The expert motion and the whole task's joint plan if all of it is reachable, else None."""
    motion, full = solve_task(embodiment, tool, task, options)
    if not full.reachable.all():
        redraws["ik"] += 1
        return None
    return motion, full


def _tcp_path(
    embodiment: Embodiment, tool: str, task: PickPlaceTask, options: RenderOptions
) -> np.ndarray:
    """The planned TCP positions of the clip (m, base frame), before any IK."""
    plan = pick_place_plan(embodiment, task, tool=tool)
    return plan.tool(tool).T_base_tcp[clip_frames(plan.times, options), :3, 3]


def _cube_placed(embodiment: Embodiment, task: PickPlaceTask, plan: JointPlan) -> bool:
    """Physics of the whole plan (robot and cube only): lifted and placed on the target."""
    cube = Box(
        "cube",
        (CUBE_HALF_M,) * 3,
        (*task.cube_xy, CUBE_HALF_M),
        mass_kg=0.1,
        friction=1.2,
        yaw_rad=task.cube_yaw_rad,
    )
    spec = compose_scene(embodiment.robot_spec(), objects=[cube], cameras=())
    result = replay(embodiment, plan, spec, hold_s=0.0, track_bodies=["cube"])
    lift = float(result.body_pos["cube"][:, 2].max() - CUBE_HALF_M)
    final = result.final_body_pos["cube"]
    error = float(np.linalg.norm(final[:2] - np.array(task.target_xy)))
    return lift >= LIFT_CHECK_M and error <= SUCCESS_RADIUS_M


def _check_view(
    embodiment: Embodiment, tool: str, variation: SceneVariation, options: RenderOptions
) -> tuple[ToolView, np.ndarray]:
    """The kinematic check model (plain looks, parked occluders) and the arm's qpos addresses."""
    n_parked = 0 if options.occluder is False else rnd.OCCLUDERS[1]
    spec = build_spec(embodiment, tool, variation, occluders=[PARKED] * n_parked)
    model = compile_spec(spec, f"{embodiment.name}: the randomized scene")
    width = max(160, options.width // 2)
    height = int(round(width * options.height / options.width))
    view = ToolView(model, tool_geom_ids(model, embodiment, tool), width, height)
    adr = np.array([model.joint(j).qposadr[0] for j in embodiment.arm_for(tool).joint_names])
    return view, adr


def _check_frames(motion: ExpertMotion) -> np.ndarray:
    """About `CHECK_FRAMES` clip frames spread evenly, plus the most face-on one."""
    n = motion.frames.size
    local = np.linspace(0, n - 1, min(n, CHECK_FRAMES)).round().astype(int)
    if motion.task.face_dir is not None:
        z = motion.tool_plan.tool(motion.tool).T_base_tcp[motion.frames, :3, 2]
        local = np.append(local, int(np.argmax(z @ np.asarray(motion.task.face_dir))))
    return np.unique(local)


def _facing(motion: ExpertMotion, camera: PinholeCamera) -> dict[str, float]:
    """The smallest angle (deg) over the clip between the approach axis and the line to the
    camera, and the clip time (s) where it occurs."""
    T = motion.tool_plan.tool(motion.tool).T_base_tcp[motion.frames]
    sight = camera.T_base_camera[:3, 3] - T[:, :3, 3]
    sight /= np.linalg.norm(sight, axis=1, keepdims=True)
    cos = np.einsum("ij,ij->i", T[:, :3, 2], sight)
    k = int(np.argmax(cos))
    return {
        "min_facing_angle_deg": float(np.rad2deg(np.arccos(np.clip(cos[k], -1, 1)))),
        "most_facing_time_s": float(k / motion.fps),
    }


def occluder_count(rng: np.random.Generator, forced: bool | None) -> int:
    """0-2 occluders drawn; `forced` True: 1-2, False: none (both numbers are always drawn)."""
    drawn, at_least_one = int(rng.integers(0, 3)), int(rng.integers(1, 3))
    return drawn if forced is None else (at_least_one if forced else 0)


def _paint(
    variation: SceneVariation, rng: np.random.Generator, options: RenderOptions
) -> SceneVariation:
    """The looks: lights, surfaces, the gripper look and the distractor colours."""
    lighting = rnd.sample_lighting(rng)
    table, floor = rnd.sample_surfaces(rng, options.table_texture)
    drawn = str(rng.choice(rnd.GRIPPER_LOOKS))
    look = options.gripper_texture or drawn
    rgb = rnd.gripper_rgb(rng, look)
    texture_seed = int(rng.integers(2**31))
    distractors, n_gripper = rnd.paint_distractors(
        rng, variation.distractors, rgb, options.distractor_colour == "gripper"
    )
    return replace(
        variation,
        lighting=lighting,
        table_texture=table,
        floor_texture=floor,
        gripper_texture=look,
        gripper_rgb=rgb if look in ("dark", "light") else None,
        texture_seed=texture_seed,
        distractors=distractors,
        draws={**variation.draws, "gripper_coloured_distractors": n_gripper},
    )
