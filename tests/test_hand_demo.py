"""Human-hand video -> wrist trajectory + keypoints -> robot hand in MuJoCo (the ball task)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.demos.hand_tasks import render_hand_bundle, run_hand_task
from tcidm_core.errors import ConfigError
from tcidm_core.hands import human
from tcidm_core.perception.tracking.hand_track import skin_mask
from tcidm_core.registry import load_registry


def test_ball_hit_demo_moves_the_ball_from_a_human_hand_video(tmp_path: Path) -> None:
    # 640x480: the plan camera looks along the swipe (the back of the hand towards it, for a
    # detector), so the hand recedes; at 320x240 the wrist tracker drifts to about 100 mm.
    robot = load_registry().create("inspire_rh56")
    report = run_hand_task(robot, "ball", tmp_path, 640, 480, keypoints="oracle")
    assert report["perception"]["frames"] > 60
    assert report["wrist_err_mm"]["mean"] < 80.0
    assert report["object_moved_m"] >= 0.05 and report["success"]
    collisions = report["collisions"]  # the ball is the hand's to hit; the table is not touched
    assert collisions["checked_waypoints"] == report["perception"]["frames"]
    assert collisions["grasp_contact_waypoints"] and collisions["scene"]["grasped_voxels"] > 4
    assert not any(p[0] == "table" or p[1] == "table" for p in collisions["pairs"])
    assert (tmp_path / "report.json").is_file() and (tmp_path / "bundle" / "video.mp4").is_file()


def test_frame0_wrist_pose_comes_from_the_landmarks_and_depth_not_from_meta(
    tmp_path: Path,
) -> None:
    import json

    from tcidm_core.bench.perception import pose_errors
    from tcidm_core.camera import PinholeCamera
    from tcidm_core.errors import ToolNotVisibleError
    from tcidm_core.perception.hands.palm0 import tcp0_from_landmarks

    bundle = render_hand_bundle("ball", tmp_path / "b", 320, 240)
    meta = json.loads((bundle / "meta.json").read_text())
    assert "T_base_tcp0" not in meta and "q0" not in meta  # a human video: no proprioception
    cam = meta["camera"]
    camera = PinholeCamera(
        cam["width"], cam["height"], np.array(cam["K"]), np.array(cam["T_base_camera"])
    )
    gt = np.load(bundle / "ground_truth.npz", allow_pickle=False)
    depth0 = np.load(bundle / "depth0.npy", allow_pickle=False)
    px, _ = camera.project(gt["keypoints_base"][0])
    rng = np.random.default_rng(0)
    noisy_px = px + rng.normal(0.0, 1.0, px.shape)  # a detector's pixel noise
    T0 = tcp0_from_landmarks(noisy_px, gt["keypoints"][0], depth0, camera)
    dp, dr = pose_errors(T0[None], gt["T_base_tcp"][:1])
    assert dp[0] < 1.0 and dr[0] < 3.0, (dp, dr)  # cm, deg
    # A detector's 3D hand shape errs (here: fingers curled, thumb across, the palm's own):
    # PnP on it is misled, the palm lifted from the depth is not.
    wrong = human.keypoints(human.poses_from_closure(np.full((1, 5), 0.6)))[0]
    T0 = tcp0_from_landmarks(noisy_px, wrong, depth0, camera)
    dp, dr = pose_errors(T0[None], gt["T_base_tcp"][:1])
    assert dp[0] < 1.5 and dr[0] < 10.0, (dp, dr)  # cm, deg
    with pytest.raises(ToolNotVisibleError, match="without valid depth"):
        tcp0_from_landmarks(px, gt["keypoints"][0], np.zeros_like(depth0), camera)


def test_rendered_hand_is_skin_segmented_and_tcidm_run_retargets_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    bundle = render_hand_bundle("ball", tmp_path / "b", 160, 120)
    gt = np.load(bundle / "ground_truth.npz", allow_pickle=False)
    assert gt["keypoints"].shape[1:] == (21, 3)
    # The base-frame keypoint sites of the MJCF hand, in its wrist frame, are the model's.
    T = human.wrist_frame(gt["keypoints_base"][0])
    local = (gt["keypoints_base"][0] - T[:3, 3]) @ T[:3, :3]
    np.testing.assert_allclose(local, gt["keypoints"][0], atol=1e-6)
    import cv2

    rgb = cv2.cvtColor(cv2.imread(str(bundle / "frames" / "000000.png")), cv2.COLOR_BGR2RGB)
    mask = skin_mask(rgb)
    assert 0.005 < (mask > 0).mean() < 0.3  # the hand, not the table
    # The contract's depth0: metres where the camera hits the scene, 0 where it hits nothing.
    depth0 = np.load(bundle / "depth0.npy")
    assert 0.1 < (depth0 == 0).mean() < 0.6 and 0.2 < depth0[depth0 > 0].min() < 1.0
    assert depth0.max() < 10.0
    # `tcidm run` recognises a human-hand bundle (keypoints from its ground truth here, asked for).
    from tcidm_core.cli import main
    from tcidm_core.tool_plan import ToolPlan

    monkeypatch.setenv("TCIDM_HAND_TASK", str(tmp_path / "no.task"))
    out = tmp_path / "run"
    args = ["run", str(bundle), "--embodiment", "brainco_revo2", "--set", "mount.base=float"]
    # MediaPipe is the default; without it (no .task here) the run says what to do, one line.
    assert main([*args, "--out", str(tmp_path / "run_mediapipe")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--keypoints oracle" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run_mediapipe").exists()
    assert main([*args, "--keypoints", "oracle", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["perception"]["keypoint_source"] == "oracle"
    assert any("ORACLE" in w for w in report["perception"]["warnings"])
    plan = ToolPlan.load(out / "tool_plan.json")
    assert plan.tools[0].effector.type == "hand" and plan.n_frames == len(gt["times"])
    with np.load(out / "joint_plan.npz", allow_pickle=False) as jp:
        assert list(jp["actuator_names"]) == [
            "hand/thumb_flex", "hand/thumb_rotation", "hand/index", "hand/middle", "hand/ring",
            "hand/pinky",
        ]  # fmt: skip
    with pytest.raises(ConfigError, match=r"valid: \['ball', 'cloth'\]"):
        render_hand_bundle("juggle", tmp_path / "c", 160, 120)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="known regression since the adult-proportioned rendered hand (2026-12-24): at scene "
    "seed 0 the pull leaves 9 waypoints unreachable (3 allowed) and moves the cloth 2.8 cm of 3; "
    "docs/hands.md",
)
@pytest.mark.parametrize("hand", ["inspire_rh56", "brainco_revo2"])
def test_cloth_pull_demo_displaces_the_cloth_from_a_640x480_video(
    hand: str, tmp_path: Path
) -> None:
    robot = load_registry().create(hand)
    report = run_hand_task(robot, "cloth", tmp_path, 640, 480, keypoints="oracle")
    assert report["wrist_err_mm"]["mean"] < 30.0
    assert report["ik_unreachable"] <= 3
    assert report["object_moved_m"] >= 0.03 and report["success"]


def test_every_seed_frames_the_whole_hand_not_edge_on_and_varies_the_look() -> None:
    from tcidm_core.demos.hand_look import TABLE_COLOURS, sample_look
    from tcidm_core.demos.hand_tasks import (
        T_WRIST_TCP,
        TASKS,
        hand_task,
        plan_camera,
        scripted_motion,
    )

    w, h = 640, 480
    for name in TASKS:
        task = hand_task(name)
        _, T, kp = scripted_motion(task)
        T_w = T @ np.linalg.inv(T_WRIST_TCP)
        kp_base = np.einsum("nij,nkj->nki", T_w[:, :3, :3], kp) + T_w[:, None, :3, 3]
        for seed in range(20):
            camera = plan_camera(task, sample_look(seed), w, h)
            px, z = camera.project(kp_base.reshape(-1, 3))
            assert (z > 0).all()
            # All 21 keypoints of every frame at least 20 px inside the image.
            assert px[:, 0].min() > 20 and px[:, 0].max() < w - 20, (name, seed)
            assert px[:, 1].min() > 20 and px[:, 1].max() < h - 20, (name, seed)
            assert np.ptp(px[:21], axis=0).max() > 100  # the hand is large at frame 0
            # Frame 0 sees the back of the hand, not its edge: palm normal (+y) vs the view ray.
            ray = kp_base[0, 9] - camera.T_base_camera[:3, 3]
            assert abs(ray @ T_w[0, :3, 1]) / np.linalg.norm(ray) > 0.5, (name, seed)
    looks = [sample_look(seed) for seed in range(20)]
    assert len({lk.skin_rgb for lk in looks}) == 20 and len({lk.fovy_deg for lk in looks}) == 20
    assert np.ptp([lk.skin_rgb[0] for lk in looks]) > 0.2  # light to dark skin
    for lk in looks:  # every skin tone, and no table, is skin for the skin tracker
        assert skin_mask(
            np.full((8, 8, 3), np.round(np.multiply(lk.skin_rgb, 255)), np.uint8)
        ).all()
        assert not skin_mask(
            np.full((8, 8, 3), np.round(np.multiply(lk.table_rgb, 255)), np.uint8)
        ).any()
    assert len({lk.table_rgb for lk in looks}) == 20 and len(TABLE_COLOURS) >= 5
