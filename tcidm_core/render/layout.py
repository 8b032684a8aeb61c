"""Draw a scene for a seed and check it: the tool stays in view, the occluder hides only part of it.

Random streams (numpy `SeedSequence(seed).spawn`): task, scene (lights, distractors, textures),
camera, occluder and depth each have their own, so switching the occluder or the textures on or
off leaves the camera and the motion of the same seed unchanged.

Checks run on a kinematic copy of the scene posed at the planned joint positions of about ten
frames of the clip, with segmentation renders at half resolution (`visibility.ToolView`):
- camera: it keeps `CAMERA_CLEARANCE_M` from the robot's body origins; the whole tool silhouette
  lies inside the image, covers at least `MIN_TOOL_AREA` of it, and at least `MIN_VISIBLE` of it
  is unoccluded (by the arm, the cube or a distractor);
- occluder: in frame 0 at least `MIN_VISIBLE_FRAME0` of the tool stays visible (after half the
  tries, `RELAXED_VISIBLE_FRAME0`: short clips barely move), and in some frame at most
  `MAX_VISIBLE_OCCLUDED` is; it keeps `CLEARANCE_M` from the robot's bodies and TCP path.

This module draws the demo's scenes; `random_layout` the randomized family's, with these checks.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.mujoco_errors import compile_spec
from tcidm_core.render.expert import ExpertMotion, expert_motion
from tcidm_core.render.options import RenderOptions
from tcidm_core.render.sampling import (
    sample_camera,
    sample_distractors,
    sample_lighting,
    sample_occluder,
)
from tcidm_core.render.scene import OCCLUDER, build_spec
from tcidm_core.render.tool import tool_geom_ids
from tcidm_core.render.variation import Occluder, SceneVariation
from tcidm_core.render.visibility import ToolView

STREAMS = ("task", "scene", "camera", "occluder", "depth")
CHECK_FRAMES = 10
MIN_TOOL_AREA = 0.002
MIN_VISIBLE = 0.7
MIN_VISIBLE_FRAME0 = 0.85
RELAXED_VISIBLE_FRAME0 = 0.5
MAX_VISIBLE_OCCLUDED = 0.85
CLEARANCE_M = 0.1
CAMERA_CLEARANCE_M = 0.4
MARGIN = 0.02
"""Image border (fraction of the width) the tool silhouette keeps clear of."""


def streams(seed: int) -> dict[str, np.random.Generator]:
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(s) for name, s in zip(STREAMS, children)}


@dataclass(frozen=True)
class Layout:
    """A checked scene: the expert motion, the scene variation and what the checks measured."""

    motion: ExpertMotion
    variation: SceneVariation
    check_frames: np.ndarray
    visible_fraction: np.ndarray
    depth_rng: np.random.Generator = field(repr=False, compare=False)


def plan_demo_scene(
    embodiment: Embodiment,
    options: RenderOptions,
    camera_tries: int = 200,
    occluder_tries: int = 60,
) -> Layout:
    """Draw the demo family's task, scene, camera and occluder for `options.seed` and check them
    (see module; `render.plan.plan_scene` picks the family)."""
    rngs = streams(options.seed)
    motion = expert_motion(embodiment, rngs["task"], options)
    scene_rng = rngs["scene"]
    table: str = options.table_texture
    if table == "auto":
        table = str(scene_rng.choice(["wood", "random"]))
    lighting = sample_lighting(scene_rng)
    distractors = sample_distractors(scene_rng, motion.task, options.distractor_range)
    texture_seed = int(scene_rng.integers(2**31))
    path = motion.tcp_path()
    centre = 0.5 * (path.min(axis=0) + path.max(axis=0)) + [0.0, 0.0, 0.05]
    placeholder, _ = sample_camera(np.random.default_rng(0), centre, options.width, options.height)
    variation = SceneVariation(
        task=motion.task,
        camera=placeholder,
        camera_params={},
        lighting=lighting,
        distractors=distractors,
        gripper_texture=options.gripper_texture or "dark",
        table_texture=table,
        texture_seed=texture_seed,
    )
    # The kinematic check model: same geometry, plain materials, an occluder parked far away.
    check_spec = build_spec(
        embodiment,
        motion.tool,
        replace(variation, gripper_texture="dark", table_texture="plain"),
        occluders=[PARKED] if options.occluder else [],
    )
    model = compile_spec(check_spec, f"{embodiment.name}: the demo scene")
    geoms = tool_geom_ids(model, embodiment, motion.tool)
    width = max(160, options.width // 2)
    height = int(round(width * options.height / options.width))
    view = ToolView(model, geoms, width, height)
    adr = np.array([model.joint(j).qposadr[0] for j in motion.joint_plan.joint_names])
    try:
        n = motion.frames.size
        local = np.unique(np.linspace(0, n - 1, min(n, CHECK_FRAMES)).round().astype(int))
        camera, params, fractions = _draw_camera(
            view, adr, motion, local, centre, options, rngs["camera"], camera_tries
        )
        variation = replace(variation, camera=camera, camera_params=params)
        if options.occluder:
            occluder, local, fractions = draw_occluder(
                view, adr, motion, local, camera, rngs["occluder"], occluder_tries
            )
            variation = replace(variation, occluder=occluder)
    finally:
        view.close()
    return Layout(motion, variation, motion.frames[local], fractions, rngs["depth"])


PARKED = Occluder((0, 0, -10), (0, 0, -9.5), 0.01, (0, 0, 0, 1))
"""An occluder out of sight, the place holder of check models (`ToolView.set_capsule` moves it)."""


def _fractions(
    view: ToolView, adr: np.ndarray, motion: ExpertMotion, local: np.ndarray, margin_px: int
) -> tuple[np.ndarray, bool, int]:
    """Visible fraction per check frame, whether every silhouette is inside, the smallest area."""
    out = np.zeros(local.size)
    inside = True
    area = view.width * view.height
    for i, k in enumerate(local):
        view.set_qpos(adr, motion.joint_plan.q[motion.frames[k]])
        vis = view.measure()
        out[i] = vis.fraction
        inside &= vis.inside(view.width, view.height, margin_px)
        area = min(area, vis.silhouette_px)
    return out, inside, area


def _draw_camera(
    view: ToolView,
    adr: np.ndarray,
    motion: ExpertMotion,
    local: np.ndarray,
    centre: np.ndarray,
    options: RenderOptions,
    rng: np.random.Generator,
    tries: int,
) -> tuple[PinholeCamera, dict[str, float], np.ndarray]:
    robot = robot_points(view, adr, motion, local)
    for _ in range(tries):
        camera, params = sample_camera(rng, centre, options.width, options.height)
        fractions = check_camera(view, adr, motion, local, camera, robot, MIN_VISIBLE)
        if fractions is not None:
            return camera, params, fractions
    raise TcidmError(
        f"render: no camera out of {tries} keeps the tool in view over the clip (seed "
        f"{options.seed}); try a shorter clip or another seed"
    )


def check_camera(
    view: ToolView,
    adr: np.ndarray,
    motion: ExpertMotion,
    local: np.ndarray,
    camera: PinholeCamera,
    robot: np.ndarray,
    min_visible: float,
    min_visible_frame0: float = 0.0,
) -> np.ndarray | None:
    """The visible fractions of the tool at the check frames `local` if `camera` passes the
    camera checks (module) with at least `min_visible` visible in each and `min_visible_frame0`
    in frame 0, else None. `robot`: `robot_points` (m, base frame)."""
    eye = camera.T_base_camera[:3, 3]
    if np.linalg.norm(robot - eye, axis=1).min() < CAMERA_CLEARANCE_M:
        return None
    if not path_in_view(camera, motion.tcp_path()):
        return None  # the TCP path leaves the image: no need to render
    view.set_camera(*camera.mujoco_pose(), camera.fovy_deg)
    margin_px = max(2, int(MARGIN * view.width))
    fractions, inside, area = _fractions(view, adr, motion, local, margin_px)
    if not inside or area < MIN_TOOL_AREA * view.width * view.height:
        return None
    if fractions.min() < min_visible or fractions[0] < min_visible_frame0:
        return None
    return fractions


def path_in_view(camera: PinholeCamera, path_m: np.ndarray) -> bool:
    """Whether the TCP path (N x 3, m, base frame) stays 0.2 m in front of the camera and in
    the middle 84 % of the image in both directions."""
    uv, z = camera.project(path_m)
    lo = np.array([0.08 * camera.width, 0.08 * camera.height])
    hi = np.array([0.92 * camera.width, 0.92 * camera.height])
    return not (np.any(z < 0.2) or np.any(uv < lo) or np.any(uv > hi))


def draw_occluder(
    view: ToolView,
    adr: np.ndarray,
    motion: ExpertMotion,
    local: np.ndarray,
    camera: PinholeCamera,
    rng: np.random.Generator,
    tries: int,
    name: str = OCCLUDER,
    radius_m: tuple[float, float] = (0.006, 0.015),
) -> tuple[Occluder, np.ndarray, np.ndarray]:
    """Aim at the tool (TCP to 8 cm above it) in the frames whose TCP is drawn farthest from
    its frame-0 pixel; in the second half of the tries, frame 0 may lose up to half of the tool.
    Moves capsule `name` of the view's model; the other capsules stay where they are."""
    T = motion.tool_plan.tool(motion.tool).T_base_tcp[motion.frames]
    uv, _ = camera.project(T[:, :3, 3])
    shift_px = np.linalg.norm(uv - uv[0], axis=1)
    far = np.flatnonzero(shift_px >= np.median(shift_px))
    robot = robot_points(view, adr, motion, local)
    margin_px = max(2, int(MARGIN * view.width))
    for attempt in range(tries):
        aim = int(far[rng.integers(far.size)])
        point = T[aim, :3, 3] - rng.uniform(0.0, 0.08) * T[aim, :3, 2]
        occ = sample_occluder(rng, camera, point, radius_m)
        p0, p1 = np.array(occ.p0_m), np.array(occ.p1_m)
        if min(p0[2], p1[2]) < 0.01:
            continue  # would pierce the table
        if _segment_distance(p0, p1, robot).min() < CLEARANCE_M + occ.radius_m:
            continue
        view.set_capsule(name, p0, p1, occ.radius_m)
        frames = np.union1d(local, [aim])
        frame0_min = MIN_VISIBLE_FRAME0 if attempt < tries // 2 else RELAXED_VISIBLE_FRAME0
        # Frame 0 first: most tries fail there, and need not render the other frames.
        first, _, _ = _fractions(view, adr, motion, frames[:1], margin_px)
        if first[0] < frame0_min:
            continue
        rest, _, _ = _fractions(view, adr, motion, frames[1:], margin_px)
        fractions = np.concatenate([first, rest])
        if fractions.min() <= MAX_VISIBLE_OCCLUDED:
            return occ, frames, fractions
    raise TcidmError(
        f"render: no occluder out of {tries} hides part of the tool without hiding it in frame 0"
    )


def robot_points(
    view: ToolView, adr: np.ndarray, motion: ExpertMotion, local: np.ndarray
) -> np.ndarray:
    """Body origins of the robot at the check frames plus the whole TCP path (m, base frame)."""
    model = view.model
    tcp = motion.tcp_path()
    arm_root = int(model.body_rootid[model.joint(motion.joint_plan.joint_names[0]).bodyid[0]])
    bodies = np.flatnonzero(model.body_rootid == arm_root)
    points = [tcp]
    for k in local:
        view.set_qpos(adr, motion.joint_plan.q[motion.frames[k]])
        points.append(view.data.xpos[bodies].copy())
    return np.concatenate(points)


def _segment_distance(p0: np.ndarray, p1: np.ndarray, points: np.ndarray) -> np.ndarray:
    d = p1 - p0
    s = np.clip((points - p0) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(points - (p0 + s[:, None] * d), axis=1)
