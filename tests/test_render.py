"""Rendered plan bundles: the files of docs/design.md §2, exact camera and depth, relative depth,
determinism, occluder and texture variation, the `tcidm render` command.

Rendering needs an offscreen GL context (`MUJOCO_GL=egl`, set by `./run test`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tcidm_core.camera import PinholeCamera
from tcidm_core.cli import main
from tcidm_core.embodiment import Embodiment
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, plan_scene, render_bundle
from tcidm_core.sim.replay import replay
from tcidm_core.sim.scene import TABLE_CENTER_XY, TABLE_SIZE_XY

FLICKER = 0.01
# 1.5 s of the pick: the gripper descends onto the cube and starts to close (320 x 240).
CLIP: dict[str, Any] = {"seed": 3, "width": 320, "height": 240, "start_s": 2.5, "duration_s": 1.5}
N_FRAMES = 46
META_KEYS = {
    "instruction",
    "fps",
    "camera",
    "embodiment",
    "joint_names",
    "q0",
    "T_base_tcp0",
    "effector0",
}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def occluded(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Dark gripper, occluder, relative depth with 1 % flicker, ground-truth depth and masks."""
    options = RenderOptions(
        **CLIP, occluder=True, relative_depth=True, flicker=FLICKER, gt_depth=True
    )
    return render_bundle(franka, tmp_path_factory.mktemp("render") / "occluded", options)


@pytest.fixture(scope="module")
def textured(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same seed and clip with a textured gripper and no occluder."""
    options = RenderOptions(**CLIP, gripper_texture="textured")
    return render_bundle(franka, tmp_path_factory.mktemp("render") / "textured", options)


def _meta(bundle: Path) -> dict[str, Any]:
    return json.loads((bundle / "meta.json").read_text())


def _camera(meta: dict[str, Any]) -> PinholeCamera:
    c = meta["camera"]
    return PinholeCamera(c["width"], c["height"], np.array(c["K"]), np.array(c["T_base_camera"]))


def _frames(bundle: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(bundle / "video.mp4"))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


def test_bundle_has_every_file_with_the_contract_shapes(occluded: Path, franka: Embodiment) -> None:
    meta = _meta(occluded)
    assert set(meta) == META_KEYS | {"relative_kind"} and meta["relative_kind"] == "depth"
    assert set(meta["camera"]) == {"width", "height", "K", "T_base_camera"}
    assert (meta["camera"]["width"], meta["camera"]["height"]) == (320, 240)
    assert np.array(meta["camera"]["K"]).shape == (3, 3)
    assert np.array(meta["camera"]["T_base_camera"]).shape == (4, 4)
    assert meta["embodiment"] == "franka_2f85" and meta["fps"] == 30.0
    assert meta["joint_names"] == list(franka.joint_names) and len(meta["q0"]) == 7
    assert np.array(meta["T_base_tcp0"]).shape == (4, 4)  # one tool: a plain 4x4
    assert set(meta["effector0"]) == {"aperture"} and 0.0 <= meta["effector0"]["aperture"] <= 1.0

    depth0 = np.load(occluded / "depth0.npy", allow_pickle=False)
    assert depth0.dtype == np.float32 and depth0.shape == (240, 320)
    assert (depth0 == 0).any() and 0.2 < depth0[depth0 > 0].min() < depth0.max() < 4.0
    rel = sorted((occluded / "depth").glob("*.npy"))
    assert [p.name for p in rel] == [f"{k:06d}.npy" for k in range(N_FRAMES)]
    assert np.load(rel[0], allow_pickle=False).dtype == np.float32 and np.load(
        rel[0], allow_pickle=False
    ).shape == (240, 320)

    gt = GroundTruth.load(occluded)
    assert gt.n_frames == N_FRAMES and gt.tool == "gripper"
    np.testing.assert_allclose(gt.times, np.arange(N_FRAMES) / 30.0, atol=1e-9)
    assert gt.T_base_tcp.shape == (N_FRAMES, 4, 4) and gt.aperture_m.shape == (N_FRAMES,)
    assert gt.tool_mask is not None and gt.tool_mask.shape == (N_FRAMES, 240, 320)
    assert gt.depth is not None and gt.depth.dtype == np.float32
    np.testing.assert_array_equal(gt.depth[0], depth0)
    # meta.json's frame-0 state is the ground truth's frame 0, and FK of q0 gives T_base_tcp0.
    np.testing.assert_allclose(np.array(meta["T_base_tcp0"]), gt.T_base_tcp[0], atol=1e-12)
    np.testing.assert_allclose(meta["q0"], gt.q[0], atol=1e-12)
    fk = franka.fk(np.array(meta["q0"]))["gripper"]
    np.testing.assert_allclose(fk, gt.T_base_tcp[0], atol=1e-6)
    assert abs(meta["effector0"]["aperture"] - gt.aperture[0]) < 1e-12


def test_meta_camera_projects_the_true_tcp_onto_the_drawn_gripper(occluded: Path) -> None:
    meta = _meta(occluded)
    camera = _camera(meta)
    gt = GroundTruth.load(occluded)
    assert gt.tool_mask is not None
    T0 = gt.T_base_tcp[0]
    mask = gt.tool_mask[0]
    vs, us = np.nonzero(mask)
    assert us.size > 100
    # The TCP sits between the fingertips: inside the drawn gripper's outline, near its pixels.
    uv = camera.project(T0[None, :3, 3])[0][0]
    hull = cv2.convexHull(np.column_stack([us, vs]).astype(np.float32))
    assert cv2.pointPolygonTest(hull, (float(uv[0]), float(uv[1])), True) > -2.0
    assert np.hypot(us - uv[0], vs - uv[1]).min() < 15.0
    # Every gripper pixel, lifted with depth0 and moved into the true TCP frame, lies on the
    # 2F-85: within its bounding box, the coupling face 0.131 m above the TCP.
    depth0 = np.load(occluded / "depth0.npy", allow_pickle=False)
    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    vs, us = np.nonzero(inner)
    p_base = camera.to_base(
        camera.backproject(np.column_stack([us, vs]).astype(float), depth0[vs, us])
    )
    T_tcp_base = np.linalg.inv(T0)
    p_tcp = p_base @ T_tcp_base[:3, :3].T + T_tcp_base[:3, 3]
    in_box = (
        (np.abs(p_tcp[:, 0]) < 0.05) & (np.abs(p_tcp[:, 1]) < 0.09) & (p_tcp[:, 2] > -0.14)
    ) & (p_tcp[:, 2] < 0.03)
    assert in_box.mean() > 0.98
    assert abs(np.percentile(p_tcp[:, 2], 1) + 0.131) < 0.015


def test_depth0_is_metric_z_depth_of_the_table_plane(occluded: Path) -> None:
    """Table pixels: depth0 equals the z-depth of the plane z = 0 seen through K, T_base_camera
    (mm); a ray length instead of z-depth would be off by centimetres away from the centre."""
    camera = _camera(_meta(occluded))
    depth0 = np.load(occluded / "depth0.npy", allow_pickle=False)
    v, u = np.mgrid[0:240, 0:320]
    rays = np.column_stack(
        [
            (u.ravel() - camera.K[0, 2]) / camera.K[0, 0],
            (v.ravel() - camera.K[1, 2]) / camera.K[1, 1],
            np.ones(u.size),
        ]
    )
    R, o = camera.T_base_camera[:3, :3], camera.T_base_camera[:3, 3]
    dz = rays @ R[2]
    t = -o[2] / np.where(np.abs(dz) > 1e-9, dz, np.nan)  # z-depth where the ray meets z = 0
    hit = o + t[:, None] * (rays @ R.T)
    cx, cy = TABLE_CENTER_XY
    sx, sy = TABLE_SIZE_XY
    on_table = (
        (t > 0)
        & (np.abs(hit[:, 0] - cx) < sx / 2 - 0.01)
        & (np.abs(hit[:, 1] - cy) < sy / 2 - 0.01)
    )
    err = depth0.ravel()[on_table] - t[on_table]
    seen = np.abs(err) < 0.01  # arm, cube and boxes hide parts of the table
    assert seen.mean() > 0.5 and seen.sum() > 5000
    assert np.median(np.abs(err[seen])) < 5e-4 and np.percentile(np.abs(err[seen]), 95) < 2e-3
    off_axis = np.hypot(u.ravel() - camera.K[0, 2], v.ravel() - camera.K[1, 2])[on_table][seen]
    assert off_axis.max() > 120  # the check reaches pixels where ray length and z differ by > 5 %


def test_video_decodes_to_every_frame_at_the_render_size(occluded: Path) -> None:
    frames = _frames(occluded)
    assert len(frames) == N_FRAMES
    assert all(f.shape == (240, 320, 3) for f in frames)
    assert min(float(f.mean()) for f in frames) > 20  # no black frames
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.5  # it moves


def test_relative_depth_is_affine_per_frame_and_flickers_as_configured(occluded: Path) -> None:
    gt = GroundTruth.load(occluded)
    assert gt.depth is not None
    kernel = np.ones((11, 11), np.uint8)
    scales, residuals = [], []
    for k in range(gt.n_frames):
        depth = gt.depth[k]
        rel = np.load(occluded / "depth" / f"{k:06d}.npy", allow_pickle=False)
        # Away from depth edges (the blur smears across them) the map is affine in depth.
        smooth = (cv2.dilate(depth, kernel) - cv2.erode(depth, kernel)) < 0.01
        valid = (depth > 0) & smooth
        A = np.column_stack([depth[valid], np.ones(valid.sum())])
        (s, d), *_ = np.linalg.lstsq(A, rel[valid], rcond=None)
        residuals.append(
            np.sqrt(np.mean((A @ [s, d] - rel[valid]) ** 2)) / (s * np.median(depth[valid]))
        )
        scales.append(s)
    assert max(residuals) < 0.005  # the configured noise is 0.2 % of depth
    scales_arr = np.array(scales)
    assert abs(scales_arr.mean() - 1.0) > 0.05  # it is relative: the scale is unknown
    jitter = np.std(np.diff(np.log(scales_arr))) / np.sqrt(2)
    assert 0.5 * FLICKER < jitter < 1.6 * FLICKER
    assert gt.rel_scale is not None
    np.testing.assert_allclose(scales_arr, gt.rel_scale, rtol=5e-3)


def test_occluder_hides_part_of_the_gripper_but_not_frame_0(occluded: Path, textured: Path) -> None:
    """Same seed and motion with and without the occluder: compare the visible tool masks."""
    with_pole = GroundTruth.load(occluded).tool_mask
    without = GroundTruth.load(textured).tool_mask
    assert with_pole is not None and without is not None
    area = without.sum(axis=(1, 2)).astype(float)
    visible = with_pole.sum(axis=(1, 2)) / area
    assert np.all(with_pole <= without)  # the pole only removes tool pixels
    assert visible[0] > 0.5
    assert visible.min() < 0.9


def test_dark_gripper_has_little_texture_and_textured_much(occluded: Path, textured: Path) -> None:
    """Mean gradient magnitude inside the (eroded) visible tool mask, over the decoded videos."""
    masks = GroundTruth.load(occluded).tool_mask
    assert masks is not None

    def energy(bundle: Path) -> float:
        values = []
        for k, frame in enumerate(_frames(bundle)):
            grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY).astype(np.float32)
            g = np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
            inner = cv2.erode(masks[k].astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
            values.append(g[inner])
        return float(np.concatenate(values).mean())

    dark, rich = energy(occluded), energy(textured)
    assert rich > 2.0 * dark, (dark, rich)


def test_texture_and_occluder_keep_the_seeds_camera_and_other_seeds_differ(
    franka: Embodiment, occluded: Path, textured: Path
) -> None:
    assert _meta(occluded)["camera"] == _meta(textured)["camera"]
    other = plan_scene(franka, RenderOptions(**{**CLIP, "seed": 4})).variation.camera
    T = np.array(_meta(occluded)["camera"]["T_base_camera"])
    assert np.linalg.norm(other.T_base_camera[:3, 3] - T[:3, 3]) > 0.05


def test_same_seed_renders_identical_meta_and_ground_truth(
    franka: Embodiment, tmp_path: Path
) -> None:
    options = RenderOptions(seed=5, width=160, height=120, max_frames=3, relative_depth=True)
    a = render_bundle(franka, tmp_path / "a", options)
    b = render_bundle(franka, tmp_path / "b", options)
    assert (a / "meta.json").read_text() == (b / "meta.json").read_text()
    with (
        np.load(a / "ground_truth.npz", allow_pickle=False) as za,
        np.load(b / "ground_truth.npz", allow_pickle=False) as zb,
    ):
        assert za.files == zb.files
        for key in za.files:
            np.testing.assert_array_equal(za[key], zb[key], err_msg=key)
    np.testing.assert_array_equal(
        np.load(a / "depth0.npy", allow_pickle=False), np.load(b / "depth0.npy", allow_pickle=False)
    )


def test_replay_calls_observers_at_every_waypoint(franka: Embodiment) -> None:
    from tcidm_core.demos.pick_place import PickPlaceTask, pick_place_plan

    plan = pick_place_plan(franka, PickPlaceTask())
    joint_plan = franka.solve(plan)
    seen: list[tuple[int, float]] = []
    short = type(joint_plan)(
        times=joint_plan.times[:5],
        q=joint_plan.q[:5],
        joint_names=joint_plan.joint_names,
        ctrl=joint_plan.ctrl[:5],
        actuator_names=joint_plan.actuator_names,
        ik_pos_err_m=joint_plan.ik_pos_err_m[:5],
        ik_rot_err_rad=joint_plan.ik_rot_err_rad[:5],
        reachable=joint_plan.reachable[:5],
    )
    replay(franka, short, hold_s=0.0, observers=[lambda m, d, k: seen.append((k, d.time))])
    assert [k for k, _ in seen] == [0, 1, 2, 3, 4]
    assert np.all(np.diff([t for _, t in seen]) > 0)


def test_cli_render_writes_a_bundle_and_reports_errors_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bundle"
    argv = ["render", "--seed", "6", "--out", str(out), "--size", "160x120", "--frames", "2"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "2 frames of 160x120" in printed and str(out.resolve()) in printed
    assert {p.name for p in out.iterdir()} == {
        "video.mp4",
        "depth0.npy",
        "meta.json",
        "ground_truth.npz",
    }
    bad = tmp_path / "bad"
    assert main(["render", "--out", str(bad), "--start", "50"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tcidm: error: ") and "\n" not in err and "10.00 s" in err
    assert not bad.exists()
    assert main(["render", "--out", str(bad), "--size", "640by480"]) == 2
    assert "WIDTHxHEIGHT" in capsys.readouterr().err


@pytest.mark.parametrize("seed", [200, 201, 202])
def test_training_expert_closes_in_the_air_and_dwells_open_at_the_place(
    franka: Embodiment, seed: int
) -> None:
    from tcidm_core.render.expert import expert_motion
    from tcidm_core.render.layout import streams

    options = RenderOptions(seed=seed, vary_aperture=True)
    motion = expert_motion(franka, streams(seed)["task"], options)
    aperture = motion.tool_plan.tool("gripper").effector.aperture
    times = motion.tool_plan.times
    task = motion.task
    assert task.air_grip is not None and 0.3 <= task.release_dwell_s <= 1.0
    at_home = times < 1.5
    assert aperture[at_home].min() == pytest.approx(task.air_grip, abs=1e-6)
    assert aperture[times > times[-1] - 1.0].min() == pytest.approx(1.0)  # opened, then rises
    plain = expert_motion(franka, streams(seed)["task"], RenderOptions(seed=seed)).tool_plan
    assert times[-1] == pytest.approx(plain.times[-1] + 1.5 + task.release_dwell_s, abs=0.04)


def test_offscreen_rendering_needs_no_mujoco_gl_without_a_display() -> None:
    """`import tcidm_core` picks MuJoCo's EGL backend when there is no display and the user chose
    none (a bare `tcidm bench metaworld` lost every Ray worker to a GL error before)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    env.pop("WAYLAND_DISPLAY", None)
    code = (
        "import tcidm_core, mujoco, os\n"
        'm = mujoco.MjModel.from_xml_string(\'<mujoco><worldbody><geom size="1"/>'
        "</worldbody></mujoco>')\n"
        "mujoco.Renderer(m, 16, 16)\n"
        "print(os.environ['MUJOCO_GL'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "egl", out.stderr[-500:]
