"""Plan bundles from Meta-World: its scripted expert solves a task while a camera films it.

The video runs at 80 / `every` fps (a frame every `every` control steps, 26.7 fps for 3), from
the reset to `tail_steps` control steps after the first success (or the episode's end). The
bundle (`tcidm_core.bundle_writer`) follows the README's contract: `video.mp4`, `depth0.npy` (z-depth, m), with
`depth="rel"` also `depth/*.npy` (relative depth from the video-depth stand-in of the perception
bench, `render.relative_depth`, the preset `depth_model` of `DEPTH_CONDITIONS`: affine depth with
1 % drifting correlated error by default), and `meta.json` (camera K and
`T_base_camera`, `q0`, `joint_names`, `T_base_tcp0`, `effector0`); what really happened goes to
`ground_truth.npz` (`GroundTruth`, never read by perception) with the Meta-World facts in its
`scene`: task, seed, camera, the expert's success and the control step of each frame.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from tcidm_core.bundle_writer import BundleMeta, write_bundle
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.metaworld.env import (
    CONTROL_HZ,
    EnvCamera,
    arm_q,
    expert_policy,
    make_env,
    tcp_pose,
)
from tcidm_core.outdir import staged_output
from tcidm_core.render.depth_conditions import DEPTH_CONDITIONS, depth_condition
from tcidm_core.render.ground_truth import FILENAME as GT_FILENAME
from tcidm_core.render.ground_truth import GroundTruth
from tcidm_core.render.relative_depth import RelativeDepth

DEPTH_MODES = ("f0", "rel")
DEFAULT_DEPTH_MODEL = "affine_depth_1pct"
"""The relative depth of `--depth rel`: the perception bench's affine-depth condition."""
ROBOT_ROOTS = ("base", "mocap")
"""Meta-World's Sawyer: its arm on the pedestal and its mocap body."""
MOVED_M = 0.005
"""A scene body the expert's episode leaves this far (m) from where it started was moved."""
GRID_M = 0.05
"""Spacing (m) of the points over a moved body's geoms: below `[collision].object_radius_m`."""
HAND_BODY = "hand"
"""Meta-World's hand body, which its mocap weld moves; the TCP is fixed on it."""


@dataclass(frozen=True)
class FilmOptions:
    """What to film: `camera` (one of `env.CAMERAS`), frame size (px), a frame every `every`
    control steps, `tail_steps` after the first success, at most `max_steps` control steps,
    `depth` f0 (frame-0 metric depth only) or rel (also per-frame relative depth from the stand-in
    `depth_model`, a name of `DEPTH_CONDITIONS`)."""

    camera: str = "corner"
    width: int = 480
    height: int = 480
    every: int = 3
    tail_steps: int = 15
    max_steps: int = 500
    depth: str = "f0"
    video: bool = True
    """False: run and record the expert without rendering (ground truth only, no bundle)."""
    depth_model: str = DEFAULT_DEPTH_MODEL

    def __post_init__(self) -> None:
        if self.depth not in DEPTH_MODES:
            raise ConfigError(f"--depth {self.depth!r}; valid: {list(DEPTH_MODES)}")
        if self.depth_model not in DEPTH_CONDITIONS:
            raise ConfigError(
                f"--depth-model {self.depth_model!r}; valid: {list(DEPTH_CONDITIONS)}"
            )
        if self.every < 1 or self.max_steps < 1:
            raise ConfigError(f"every = {self.every}, max_steps = {self.max_steps}: need >= 1")


@dataclass(frozen=True)
class ExpertRun:
    """The filmed expert episode: Meta-World's success, the step of the first one (or None) and
    the control steps filmed."""

    success: bool
    success_step: int | None
    steps: int
    frame_steps: np.ndarray


def T_hand_tcp(embodiment: Embodiment, tool: str = "gripper") -> np.ndarray:
    """The embodiment's TCP site in Meta-World's `hand` body frame (4x4, m)."""
    model = embodiment.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    site = model.site(embodiment.arm_for(tool).tcp_site).id
    body = model.body(HAND_BODY).id
    T_body, T_site = np.eye(4), np.eye(4)
    T_body[:3, :3], T_body[:3, 3] = data.xmat[body].reshape(3, 3), data.xpos[body]
    T_site[:3, :3], T_site[:3, 3] = data.site_xmat[site].reshape(3, 3), data.site_xpos[site]
    return np.linalg.inv(T_body) @ T_site


def film_expert(
    embodiment: Embodiment, task: str, seed: int, out_dir: Path, options: FilmOptions
) -> ExpertRun:
    """Run Meta-World's scripted expert on `task` / `seed`, film it into the bundle `out_dir`
    (with `options.video` False: only `ground_truth.npz` there)."""
    env = make_env(task, seed)
    policy = expert_policy(task)
    tool = next(iter(embodiment.config.tools))
    stroke = embodiment.gripper_stroke_m(tool) or 1.0
    T_ht = T_hand_tcp(embodiment, tool)
    obs, _ = env.reset()
    render = options.video
    cam = EnvCamera(env, options.camera, options.width, options.height) if render else None
    frames: list[np.ndarray] = []
    poses, apertures, qs, steps, depths = [], [], [], [], []

    start: dict[str, np.ndarray] = {}

    def record(step: int) -> None:
        mujoco.mj_forward(env.model, env.data)
        if step == 0:
            start.update(
                xpos=env.data.xpos.copy(),
                geom_xpos=env.data.geom_xpos.copy(),
                geom_xmat=env.data.geom_xmat.copy(),
            )
        if cam is not None:
            frames.append(cam.rgb(env.data))
            if step == 0 or options.depth == "rel":
                depths.append(cam.depth_m(env.data))
        poses.append(tcp_pose(env, T_ht))
        apertures.append(embodiment.measure_effectors(env.model, env.data)[tool])
        qs.append(arm_q(env, embodiment.joint_names))
        steps.append(step)

    first: int | None = None
    step = 0
    try:
        record(0)
        while step < options.max_steps:
            obs, _, _, truncated, info = env.step(policy.get_action(obs))
            step += 1
            if info["success"] and first is None:
                first = step
            if step % options.every == 0:
                record(step)
            if truncated or (first is not None and step >= first + options.tail_steps):
                break
        moved = moved_object_points(env.model, start, env.data.xpos)
    finally:
        if cam is not None:
            cam.close()
        env.close()
    run = ExpertRun(first is not None, first, step, np.array(steps))
    aperture_m = np.array(apertures)
    times = run.frame_steps / CONTROL_HZ
    rel = _relative(options, len(steps), seed) if cam is not None else None
    truth = GroundTruth(
        times=times,
        plan_times=times,
        tool=tool,
        T_base_tcp=np.stack(poses),
        aperture_m=aperture_m,
        aperture=np.clip(aperture_m / stroke, 0.0, 1.0),
        q=np.stack(qs),
        joint_names=embodiment.joint_names,
        seed=seed,
        options=dataclasses.asdict(options),
        scene={
            "task": task,
            "seed": seed,
            "camera": options.camera,
            "expert_success": run.success,
            "expert_success_step": run.success_step,
            "expert_steps": run.steps,
            "frame_steps": run.frame_steps.tolist(),
            "moved_objects_m": moved.tolist(),
        },
        rel_scale=rel.scale if rel else None,
        rel_shift=rel.shift if rel else None,
    )
    with staged_output(Path(out_dir)) as stage:
        if cam is None:
            truth.save(stage / GT_FILENAME)
            return run
        meta = BundleMeta(
            instruction=f"Meta-World {task} (seed {seed})",
            embodiment=embodiment.name,
            joint_names=embodiment.joint_names,
            q0=truth.q[0],
            T_base_tcp0=truth.T_base_tcp[0],
            effector0={"aperture": float(truth.aperture[0])},
            relative_kind=rel.kind if rel else None,
        )
        relative = None if rel is None else (rel.frame(k, d) for k, d in enumerate(depths))
        write_bundle(
            stage, CONTROL_HZ / options.every, cam.camera, frames, depths[0], meta, relative
        )
        truth.save(stage / GT_FILENAME)
    return run


def moved_object_points(
    model: mujoco.MjModel, start: dict[str, np.ndarray], xpos_end: np.ndarray
) -> np.ndarray:
    """Frame-0 points (K, 3; world = base frame, m) of the scene bodies (not the Sawyer's) that
    end `MOVED_M` or more from where they started (`start`: frame 0's `xpos`, `geom_xpos`,
    `geom_xmat`): a grid at most `GRID_M` apart over each of their geoms' bounding box, corners
    included. They are what the task grasps or pushes (the block, the button, the door), for the
    collision check."""
    sawyer = {model.body(r).id for r in ROBOT_ROOTS}
    roots = model.body_rootid
    moved = [
        b
        for b in range(1, model.nbody)
        if int(roots[b]) not in sawyer and np.linalg.norm(xpos_end[b] - start["xpos"][b]) >= MOVED_M
    ]
    points = []
    for g in np.flatnonzero(np.isin(model.geom_bodyid, moved)):
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        axes = [np.linspace(-h, h, int(np.ceil(2 * h / GRID_M)) + 1) for h in half]
        local = centre + np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        R = start["geom_xmat"][g].reshape(3, 3)
        points.append(start["geom_xpos"][g] + local @ R.T)
    return np.concatenate(points) if points else np.zeros((0, 3))


def _relative(options: FilmOptions, n: int, seed: int) -> RelativeDepth | None:
    """The relative-depth stand-in of the bundle (drawn from the seed), or None for f0."""
    if options.depth != "rel":
        return None
    rng = np.random.default_rng([seed, 19])
    return RelativeDepth.draw(rng, n, depth_condition(options.depth_model))
