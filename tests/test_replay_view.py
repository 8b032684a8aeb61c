"""Filming a replay from the core's camera: `run --sim` and `replay --video` for every built-in
embodiment, the robot whole and large in frame, and plugin cameras that cannot collide with the
core's (`docs/design.md §7`)."""

from __future__ import annotations

from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest

from tcidm_core import ToolPlan
from tcidm_core.cli import main
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.metaworld import available as metaworld_available
from tcidm_core.registry import load_registry
from tcidm_core.sim.replay import replay
from tcidm_core.sim.scene import FRONT_CAMERA, compose_scene
from tcidm_core.sim.view import VIEW_CAMERA, add_view_camera, frame_view
from tcidm_core.tool_plan import ToolTrack

FRAMES = 8
BUILT_IN = (
    "franka_2f85",
    "franka_mallet",
    "ur5_dual_mallets",
    "inspire_rh56",
    "brainco_revo2",
    pytest.param(
        "sawyer_metaworld",
        marks=pytest.mark.skipif(not metaworld_available(), reason="metaworld not installed"),
    ),
)


def lift_plan(embodiment: Embodiment, frames: int = FRAMES) -> ToolPlan:
    """Every tool rises 3 cm from its home pose over `frames` frames at 30 fps, no effector."""
    times = np.arange(frames) / 30.0
    tracks = []
    for tool, T_home in embodiment.fk(embodiment.home_q).items():
        T = np.repeat(T_home[None], frames, axis=0)
        T[:, 2, 3] += np.linspace(0.0, 0.03, frames)
        tracks.append(ToolTrack(tool, T, np.ones(frames, dtype=bool), np.zeros(frames)))
    return ToolPlan(fps=30.0, times=times, tools=tuple(tracks))


def read_frames(path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(frame)


def robot_box(frame: np.ndarray) -> tuple[int, int, int, int]:
    """Bounding box (x0, y0, x1, y1) of the lit pixels: the bare model on a black background."""
    ys, xs = np.nonzero(frame.max(axis=2) > 40)
    assert xs.size > 0, "nothing visible in the frame"
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


@pytest.mark.parametrize("name", BUILT_IN)
def test_run_sim_films_the_whole_robot_from_the_core_camera(name: str, tmp_path: Path) -> None:
    embodiment = load_registry().create(name)
    plan = lift_plan(embodiment).save(tmp_path / "tool_plan.json")
    out = tmp_path / "out"
    assert main(["run", str(plan), "--embodiment", name, "--out", str(out), "--sim"]) == 0
    frames = read_frames(out / "execution.mp4")
    assert len(frames) == FRAMES
    h, w = frames[0].shape[:2]
    x0, y0, x1, y1 = robot_box(frames[-1])
    assert x0 > 0 and y0 > 0 and x1 < w - 1 and y1 < h - 1, "the robot is cut by the border"
    assert max((x1 - x0) / w, (y1 - y0) / h) > 0.6, "the robot is small in the frame"


def test_replay_video_of_a_saved_joint_plan(tmp_path: Path) -> None:
    embodiment = load_registry().create("ur5_dual_mallets")
    plan = embodiment.solve(lift_plan(embodiment))
    path = plan.save(tmp_path / "joint_plan.npz")
    video = tmp_path / "replay.mp4"
    argv = ["replay", str(path), "--embodiment", "ur5_dual_mallets", "--video", str(video)]
    assert main(argv) == 0
    assert len(read_frames(video)) == plan.n_waypoints == FRAMES


def test_the_view_keeps_the_tcp_path_in_the_image() -> None:
    embodiment = load_registry().create("franka_2f85")
    spec = embodiment.robot_spec()
    add_view_camera(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    far = np.array([[0.9, -0.6, 0.1], [0.9, 0.6, 0.1]])  # beyond the arm at rest
    frame_view(model, data, far, aspect=4 / 3)
    cam = data.cam(VIEW_CAMERA)
    R = cam.xmat.reshape(3, 3)
    for p in far:
        x, y, z = R.T @ (p - cam.xpos)  # MuJoCo camera: looks along -z, +y up
        f = 1.0 / np.tan(np.deg2rad(model.cam_fovy[cam.id]) / 2)
        assert z < 0 and abs(y * f / z) < 1.0 and abs(x * f / z) < 4 / 3


class FrankaWithCameras:
    """The Franka embodiment with extra cameras in its own model, as a plugin may ship."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.embodiment = load_registry().create("franka_2f85")
        self.names = names
        robot_spec = self.embodiment.robot_spec

        def with_cameras() -> mujoco.MjSpec:
            spec = robot_spec()
            for n in self.names:
                spec.worldbody.add_camera(name=n, pos=[1.0, 0.0, 1.0])
            return spec

        self.embodiment.robot_spec = with_cameras  # type: ignore[method-assign]


def test_a_plugin_camera_named_front_does_not_collide(tmp_path: Path) -> None:
    franka = FrankaWithCameras(("front", "side", "render", "plan")).embodiment
    plan = franka.solve(lift_plan(franka))
    scene = compose_scene(franka.robot_spec(), timestep_s=franka.config.sim.timestep_s)
    video = tmp_path / "scene.mp4"
    result = replay(franka, plan, scene, video_path=video, camera=FRONT_CAMERA)
    assert len(read_frames(video)) == plan.n_waypoints and result.video_path == video
    bare = replay(franka, plan, video_path=tmp_path / "bare.mp4")
    assert bare.video_path is not None and len(read_frames(bare.video_path)) == FRAMES


@pytest.mark.parametrize("name", [FRONT_CAMERA, VIEW_CAMERA])
def test_a_plugin_camera_with_the_core_prefix_is_a_config_error(name: str, tmp_path: Path) -> None:
    franka = FrankaWithCameras((name,)).embodiment
    with pytest.raises(ConfigError, match="reserved for the core"):
        compose_scene(franka.robot_spec())
    plan = franka.solve(lift_plan(franka))
    with pytest.raises(ConfigError, match="reserved for the core"):
        replay(franka, plan, video_path=tmp_path / "bare.mp4")
