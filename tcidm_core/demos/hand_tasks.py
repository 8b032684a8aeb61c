"""Human-hand demos: a rendered video of a human-like hand -> wrist + keypoints -> robot hand.

Two tasks, each a scripted human motion (palm-centre TCP keyframes, finger closure):
  * `ball`: swipe the open hand through a light ball (10 g, the balloon stand-in) on a stand;
    the robot's ball must move;
  * `cloth`: lower the palm onto a cloth (MuJoCo flex) lying on the table, close the fingers,
    pull back; the robot's cloth must be displaced.
`render_hand_bundle` writes a plan bundle (`tcidm_core.bundle_writer`: video.mp4, frames/*.png,
depth0.npy, meta.json with `"embodiment": "human_hand"`; and ground_truth.npz);
`perception.hand_pipeline.perceive_hand` recovers the wrist TCP trajectory and keypoints
(MediaPipe by default; `keypoints="oracle"`: the bundle's ground truth, labelled); `run_hand_task`
retargets and executes in MuJoCo.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from tcidm_core.bundle_writer import BundleMeta, BundleWriter
from tcidm_core.camera import PinholeCamera
from tcidm_core.demos.collisions import check_hand_plan
from tcidm_core.demos.hand_look import HandLook, apply_look, sample_look
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.hands import human
from tcidm_core.hands.human_mjcf import human_hand_spec, keypoint_sites, set_pose
from tcidm_core.motion import Keyframe, sample_keyframes
from tcidm_core.mujoco_errors import compile_spec
from tcidm_core.perception.hands.pipeline import perceive_hand
from tcidm_core.sim.replay import replay
from tcidm_core.sim.scene import FRONT_CAMERA, compose_scene
from tcidm_core.sim.view import PREFIX
from tcidm_core.tool_plan import ToolPlan

TASKS = ("ball", "cloth")
PLAN_CAMERA = PREFIX + "plan"
FPS = 30.0
HAND_LENGTH_M = 0.19
T_WRIST_TCP = human.T_WRIST_TCP
BALL_RADIUS_M = 0.04
BALL_MASS_KG = 0.01
BALL_POS = np.array([0.5, 0.0, 0.2])
CLOTH_CENTRE = np.array([0.52, 0.0, 0.004])
CLOTH_COUNT = 9
CLOTH_SPACING_M = 0.025


def _pose(R_cols: Any, p: Any) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array(R_cols, dtype=np.float64).T
    T[:3, 3] = p
    return T


@dataclass(frozen=True)
class HandTask:
    name: str
    keyframes: tuple[Keyframe, ...]
    camera_eye: tuple[float, float, float]
    camera_target: tuple[float, float, float]
    instruction: str


def hand_task(name: str) -> HandTask:
    if name == "ball":
        # Palm facing +y (the swipe direction), fingers pointing down.
        R = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
        y = BALL_POS[1]
        z = BALL_POS[2] + 0.02
        keys: tuple[Keyframe, ...] = (
            Keyframe(0.0, _pose(R, [0.5, y - 0.26, z + 0.06]), 0.05),
            Keyframe(0.8, _pose(R, [0.5, y - 0.24, z]), 0.05),
            Keyframe(2.6, _pose(R, [0.5, y + 0.12, z]), 0.1),
            Keyframe(3.2, _pose(R, [0.5, y + 0.14, z + 0.04]), 0.1),
        )
        return HandTask("ball", keys, (0.78, -0.66, 0.46), (0.5, -0.08, 0.2), "hit the ball")
    if name == "cloth":
        # Fingers pointing down onto the cloth, palm facing the robot (-x): closing the fingers
        # scrapes the cloth towards the palm, then the hand pulls it back.
        R = [[0, 1, 0], [0, 0, -1], [-1, 0, 0]]
        x0 = CLOTH_CENTRE[0] + 0.04
        keys = (
            Keyframe(0.0, _pose(R, [x0, 0.0, 0.24]), 0.0),
            Keyframe(1.2, _pose(R, [x0, 0.0, 0.088]), 0.0),
            Keyframe(2.0, _pose(R, [x0 - 0.01, 0.0, 0.085]), 0.9),
            Keyframe(3.4, _pose(R, [x0 - 0.19, 0.0, 0.09]), 0.9),
            Keyframe(3.8, _pose(R, [x0 - 0.2, 0.0, 0.13]), 0.9),
        )
        return HandTask("cloth", keys, (0.95, -0.38, 0.36), (0.45, 0.0, 0.1), "pull the cloth")
    raise ConfigError(f"hand task {name!r}; valid: {list(TASKS)}")


REST_THUMB = np.deg2rad([35.0, 10.0, 10.0, 15.0])
"""Relaxed thumb (rad): opposition, CMC, MCP, IP flexion (resting in front of the index's side
rather than splayed flat in the palm plane). The fingers start flat: a relaxed curl (closure
0.12) cost the cloth grasp (ground-truth keypoints, seed 101: 1.1 cm moved instead of 3.4 cm)."""


def task_poses(task: HandTask) -> human.HandPoses:
    """The scripted hand poses, one per video frame (`FPS`)."""
    c = np.repeat(sample_keyframes(task.keyframes, FPS)[2][:, None], 5, axis=1)
    c[:, 0] *= 0.8  # the thumb closes a little less
    poses = human.poses_from_closure(c, HAND_LENGTH_M, abduction=0.1)
    return human.HandPoses(poses.fingers, np.maximum(poses.thumb, REST_THUMB), poses.hand_length_m)


def scripted_motion(task: HandTask) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """times (N,), T_base_tcp (N, 4, 4) of the palm, keypoints (N, 21, 3) in the wrist frame."""
    times, T, _ = sample_keyframes(task.keyframes, FPS)
    return times, T, human.keypoints(task_poses(task))


# ---------------------------------------------------------------------------- scene objects
def add_task_objects(spec: mujoco.MjSpec, task: str) -> None:
    """The ball on its stand, or the cloth on the table (both simulated); a grey-blue table top
    (the default wood colour is close to skin, which the hand-region tracker segments)."""
    spec.geom("table").rgba = [0.42, 0.46, 0.52, 1.0]  # the render's `apply_look` varies it
    world = spec.worldbody
    if task == "ball":
        stand_h = BALL_POS[2] - BALL_RADIUS_M - 0.012
        world.add_geom(
            name="ball_stand", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.012, stand_h / 2, 0],
            pos=[BALL_POS[0], BALL_POS[1], stand_h / 2], rgba=[0.5, 0.5, 0.55, 1],
        )  # fmt: skip
        for a in np.deg2rad([90.0, 210.0, 330.0]):  # a three-point cup the ball rests in
            world.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.008, 0, 0], rgba=[0.5, 0.5, 0.55, 1],
                pos=[BALL_POS[0] + 0.018 * np.cos(a), BALL_POS[1] + 0.018 * np.sin(a), stand_h],
            )  # fmt: skip
        ball = world.add_body(name="ball", pos=BALL_POS)
        ball.add_freejoint(name="ball_free")
        ball.add_geom(
            name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_RADIUS_M, 0, 0],
            mass=BALL_MASS_KG, rgba=[0.9, 0.15, 0.2, 1], friction=[0.6, 0.005, 0.0001],
        )  # fmt: skip
        # Balloon-like: strong air drag on a light ball.
        spec.option.density = 1.2
        spec.option.viscosity = 0.0
        return
    if task == "cloth":
        n, s = CLOTH_COUNT, CLOTH_SPACING_M
        child = mujoco.MjSpec.from_string(
            f"""<mujoco><worldbody>
            <flexcomp name="cloth" type="grid" count="{n} {n} 1" spacing="{s} {s} {s}"
                      radius="0.004" dim="2" mass="0.06" rgba="0.2 0.4 0.8 1">
              <edge equality="true" damping="0.01"/>
              <contact selfcollide="none" condim="3" friction="1.2 0.01 0.0001"/>
            </flexcomp></worldbody></mujoco>"""
        )
        frame = world.add_frame(pos=CLOTH_CENTRE)
        spec.attach(child, frame=frame, prefix="cloth/")
        return
    raise ConfigError(f"hand task {task!r}; valid: {list(TASKS)}")


def task_object_points(task: str) -> np.ndarray:
    """(K, 3) points of the task's object at rest (base frame, m): the ball's centre, the cloth's
    grid vertices 0.1 m apart. The collision check counts the hand's contacts with what lies
    near them."""
    if task == "ball":
        return BALL_POS[None].copy()
    if task == "cloth":
        g = ((np.arange(CLOTH_COUNT) - (CLOTH_COUNT - 1) / 2) * CLOTH_SPACING_M)[::4]
        x, y = np.meshgrid(g, g)
        return CLOTH_CENTRE + np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    raise ConfigError(f"hand task {task!r}; valid: {list(TASKS)}")


def object_position(model: mujoco.MjModel, data: mujoco.MjData, task: str) -> np.ndarray:
    """Ball centre, or cloth centroid (m, world)."""
    if task == "ball":
        return data.xpos[model.body("ball").id].copy()
    return data.flexvert_xpos.mean(axis=0).copy()


# ---------------------------------------------------------------------------- plan video
def _is_object_joint(name: str) -> bool:
    return name == "ball_free" or name.startswith("cloth/")


def plan_camera(task: HandTask, look: HandLook, width: int, height: int) -> PinholeCamera:
    """The plan video's camera: the task's framing moved by the look's offsets (m, degrees)."""
    eye = np.add(task.camera_eye, look.eye_offset_m)
    target = np.add(task.camera_target, look.target_offset_m)
    return PinholeCamera.look_at(width, height, look.fovy_deg, eye, target)


def render_hand_bundle(
    task_name: str, out: Path, width: int = 320, height: int = 240, seed: int = 0
) -> Path:
    """Render the human hand doing `task_name` into a plan bundle folder `out`; the scene seed
    `seed` draws the skin tone, colours, lights and camera (`hand_look.sample_look`)."""
    task = hand_task(task_name)
    look = sample_look(seed)
    times, T_tcp, kp = scripted_motion(task)
    spec = compose_scene(human_hand_spec(HAND_LENGTH_M, skin_rgb=look.skin_rgb), cameras=())
    add_task_objects(spec, task_name)
    camera = plan_camera(task, look, width, height)
    camera.add_to_spec(spec, PLAN_CAMERA)
    target = np.add(task.camera_target, look.target_offset_m)
    apply_look(spec, look, camera.T_base_camera[:3, 3], target)
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    spec.visual.quality.shadowsize = 2048  # software GL: smaller shadow maps, no multisampling
    spec.visual.quality.offsamples = 0
    model = compile_spec(spec, f"hand task {task_name!r}: the scene")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, height, width)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    writer = BundleWriter(out, FPS, camera, png_frames=True, json_indent=1)
    poses = task_poses(task)
    sites = keypoint_sites(model)
    hand_joints = [j for j in range(model.njnt) if not _is_object_joint(model.joint(j).name)]
    hand_dofs = np.array([model.jnt_dofadr[j] for j in hand_joints], dtype=int)
    T_tcp_wrist = np.linalg.inv(T_WRIST_TCP)
    T_w = T_tcp @ T_tcp_wrist
    n_sub = int(round(1.0 / FPS / model.opt.timestep))
    kp_base = np.empty_like(kp)
    depth0 = np.zeros((height, width), np.float32)  # frame 0's, rendered in the loop
    for k in range(times.shape[0]):
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_w[k, :3, :3]).reshape(-1))
        data.mocap_quat[0] = quat
        # The hand is scripted (mocap wrist, joints set); the objects are simulated.
        for i in range(n_sub if k > 0 else 1):
            a = (i + 1) / n_sub if k > 0 else 1.0
            prev = T_w[max(k - 1, 0), :3, 3]
            data.mocap_pos[0] = (1 - a) * prev + a * T_w[k, :3, 3]
            set_pose(model, data, poses, k)
            data.qvel[hand_dofs] = 0.0
            if k > 0:
                mujoco.mj_step(model, data)
        set_pose(model, data, poses, k)
        mujoco.mj_forward(model, data)
        kp_base[k] = data.site_xpos[sites]
        renderer.update_scene(data, camera=PLAN_CAMERA)
        writer.add_frame(renderer.render())
        if k == 0:
            renderer.enable_depth_rendering()
            renderer.update_scene(data, camera=PLAN_CAMERA)
            depth0 = renderer.render().astype(np.float32)
            renderer.disable_depth_rendering()
            # The contract's 0 = invalid: nothing was hit where the depth is at the far plane.
            far_m = model.vis.map.zfar * model.stat.extent
            depth0[depth0 >= 0.999 * far_m] = 0.0
    renderer.close()
    meta = BundleMeta(
        instruction=task.instruction,
        embodiment="human_hand",
        handedness="right",
        effector0={"hand": {"type": "hand"}},
    )
    writer.finish(depth0, meta)
    np.savez_compressed(
        out / "ground_truth.npz",
        times=times,
        T_base_tcp=T_tcp,
        keypoints=kp,
        keypoints_base=kp_base,
    )
    return out


# ---------------------------------------------------------------------------- execution
def hand_task_scene(embodiment: Embodiment, task_name: str) -> mujoco.MjSpec:
    """The scene a hand task executes in: the robot at the table with the task's objects."""
    spec = compose_scene(embodiment.robot_spec(), timestep_s=embodiment.config.sim.timestep_s)
    add_task_objects(spec, task_name)
    return spec


def start_configuration(embodiment: Embodiment, plan: ToolPlan) -> np.ndarray | None:
    """Arm joints at the plan's first TCP pose: IK on a 3 s hold of that pose from `home` (the
    robot is placed there before the plan starts; reaching it is not part of the plan)."""
    if not embodiment.joint_names:
        return None
    n = 90
    track = plan.tools[0]
    hold = ToolPlan.single(track.name, np.arange(n) / 30.0, np.repeat(track.T_base_tcp[:1], n, 0))
    return embodiment.solve(hold).q[-1]


def run_hand_task(
    embodiment: Embodiment,
    task_name: str,
    out: Path,
    width: int = 320,
    height: int = 240,
    keypoints: str = "mediapipe",
    video: bool = False,
    seed: int = 0,
) -> dict[str, Any]:
    """Render (scene seed `seed`), perceive, retarget, execute; the report says whether the
    object moved."""
    out = Path(out)
    bundle = render_hand_bundle(task_name, out / "bundle", width, height, seed)
    plan, perception = perceive_hand(bundle, keypoints)
    return execute_hand_plan(embodiment, task_name, bundle, plan, perception, out, video, seed)


def execute_hand_plan(
    embodiment: Embodiment,
    task_name: str,
    bundle: Path,
    plan: ToolPlan,
    perception: dict[str, Any],
    out: Path,
    video: bool = False,
    seed: int = 0,
) -> dict[str, Any]:
    """Retarget + IK the perceived `plan` of a rendered `bundle`, check it for collisions and
    execute it in MuJoCo; writes `out/report.json` (did the object move?) and returns it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with np.load(bundle / "ground_truth.npz", allow_pickle=False) as gt:
        T_gt = gt["T_base_tcp"]
    wrist_err = np.linalg.norm(plan.tools[0].T_base_tcp[:, :3, 3] - T_gt[:, :3, 3], axis=1)
    joint_plan = embodiment.solve(plan, q0=start_configuration(embodiment, plan))
    collisions = check_hand_plan(embodiment, bundle, joint_plan, task_object_points(task_name))
    spec = hand_task_scene(embodiment, task_name)
    positions: list[np.ndarray] = []

    def observe(model: mujoco.MjModel, data: mujoco.MjData, k: int) -> None:
        positions.append(object_position(model, data, task_name))

    result = replay(
        embodiment, joint_plan, spec=spec, observers=[observe], camera=FRONT_CAMERA,
        video_path=out / "execution.mp4" if video else None, hold_s=0.8,
    )  # fmt: skip
    pos = np.array(positions)
    moved = float(np.linalg.norm(pos[-1] - pos[0]))
    need = 0.05 if task_name == "ball" else 0.03
    report = {
        "task": task_name,
        "seed": seed,
        "embodiment": embodiment.name,
        "perception": perception,
        "wrist_err_mm": {
            "mean": float(wrist_err.mean() * 1e3),
            "max": float(wrist_err.max() * 1e3),
        },
        "ik_unreachable": int((~joint_plan.reachable).sum()),
        "tracking_err_mm_mean": float(result.pos_err_m.mean() * 1e3),
        "collisions": collisions,
        "object_moved_m": moved,
        "object_needed_m": need,
        "success": moved >= need,
    }
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    return report
