"""Human-hand perception: HaMeR adapter on a stand-in, MediaPipe task file, headless OpenCV."""

from __future__ import annotations

import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.errors import CheckpointError, MissingDependencyError, ShapeError
from tcidm_core.hands import human
from tcidm_core.perception.adapters.hamer import MANO_TO_OPENPOSE, HamerAdapter
from tcidm_core.perception.hands import landmarker as hand_landmarker

STANDIN = '''
"""Stand-in for HaMeR's `hamer.models`: same `load_hamer` signature and output keys."""
from pathlib import Path
import numpy as np
import torch

KP = np.load(Path(__file__).with_name("kp.npy"), allow_pickle=False)


class Model(torch.nn.Module):
    def forward(self, batch):
        img = batch["img"]
        assert img.shape[1:] == (3, 224, 224), img.shape
        kp = torch.from_numpy(KP).float()[None].repeat(img.shape[0], 1, 1)
        return {"pred_keypoints_3d": kp, "pred_cam": torch.zeros(img.shape[0], 3)}


def load_hamer(checkpoint_path):
    assert Path(checkpoint_path).is_file()
    return Model(), {"MODEL": {"IMAGE_SIZE": 224}}
'''


def _standin(tmp_path: Path, kp_out: np.ndarray, monkeypatch: pytest.MonkeyPatch) -> Path:
    pkg = tmp_path / "hamer_standin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "models.py").write_text(textwrap.dedent(STANDIN))
    np.save(pkg / "kp.npy", kp_out)
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in [m for m in sys.modules if m.startswith("hamer_standin")]:
        del sys.modules[name]
    ckpt = tmp_path / "hamer.ckpt"
    ckpt.write_bytes(b"weights")
    return ckpt


def _posed_right_hand() -> np.ndarray:
    """OpenPose-order keypoints of a half-closed hand, turned and moved as in a camera frame."""
    kp = human.keypoints(human.poses_from_closure(np.array([[0.3, 0.5, 0.6, 0.2, 0.4]])))[0]
    a = 0.7
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return kp @ R.T + [0.05, -0.02, 0.6]


@pytest.mark.parametrize("order", ["mano", "openpose"])
def test_hamer_adapter_remaps_mano_and_returns_wrist_frame_keypoints(
    order: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    openpose = _posed_right_hand()
    out = openpose
    if order == "mano":
        out = np.empty_like(openpose)
        out[MANO_TO_OPENPOSE] = openpose
    ckpt = _standin(tmp_path, out, monkeypatch)
    adapter = HamerAdapter(ckpt, module="hamer_standin.models", joint_order=order)  # type: ignore[arg-type]
    rgb = np.zeros((240, 320, 3), np.uint8)
    kp = adapter.predict(rgb, np.array([100, 60, 200, 180]), "right")
    expected = human.keypoints(human.poses_from_closure(np.array([[0.3, 0.5, 0.6, 0.2, 0.4]])))[0]
    T = human.wrist_frame(expected)
    np.testing.assert_allclose(kp, (expected - T[:3, 3]) @ T[:3, :3], atol=1e-5)
    # A left hand: HaMeR sees the flipped crop as a right hand; the adapter mirrors it back.
    left = adapter.predict(rgb, np.array([100, 60, 200, 180]), "left")
    np.testing.assert_allclose(human.mirror(left), kp, atol=1e-5)
    with pytest.raises(ShapeError, match="hand box"):
        adapter.predict(rgb, np.array([200, 60, 100, 180]), "right")


def test_hamer_adapter_errors_name_what_is_missing(tmp_path: Path) -> None:
    with pytest.raises(MissingDependencyError, match="no_such_hamer"):
        HamerAdapter(tmp_path / "x.ckpt", module="no_such_hamer.models")
    with pytest.raises(CheckpointError, match="never downloads"):
        HamerAdapter(tmp_path / "missing.ckpt", module="json")


def test_task_file_is_built_from_the_wheel_members(tmp_path: Path) -> None:
    wheel = tmp_path / "mediapipe-0.10.21-cp311-cp311-manylinux_2_28_x86_64.whl"
    with zipfile.ZipFile(wheel, "w") as z:
        for member in hand_landmarker.WHEEL_MEMBERS.values():
            z.writestr(member, member.encode())
    task = hand_landmarker.task_from_wheel(wheel, tmp_path / "out" / "hand.task")
    with zipfile.ZipFile(task) as z:
        assert sorted(z.namelist()) == ["hand_detector.tflite", "hand_landmarks_detector.tflite"]
        assert z.read("hand_detector.tflite").decode().endswith("palm_detection_full.tflite")
    bad = tmp_path / "other.whl"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("x", b"")
    with pytest.raises(CheckpointError, match="mediapipe 0.10.21 wheel"):
        hand_landmarker.task_from_wheel(bad, tmp_path / "bad.task")


def test_headless_opencv_still_imports_and_writes_video(tmp_path: Path) -> None:
    import cv2

    writer = cv2.VideoWriter(str(tmp_path / "a.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (64, 48))
    for _ in range(3):
        writer.write(np.zeros((48, 64, 3), np.uint8))
    writer.release()
    assert (tmp_path / "a.mp4").stat().st_size > 0


def test_keypoints_in_wrist_frame_undo_any_rigid_motion() -> None:
    kp = _posed_right_hand()
    expected = human.keypoints(human.poses_from_closure(np.array([[0.3, 0.5, 0.6, 0.2, 0.4]])))[0]
    T = human.wrist_frame(expected)
    got = hand_landmarker.keypoints_in_wrist_frame(kp, "right")
    np.testing.assert_allclose(got, (expected - T[:3, 3]) @ T[:3, :3], atol=1e-9)
    with pytest.raises(ShapeError, match=r"\(21, 3\)"):
        hand_landmarker.keypoints_in_wrist_frame(kp[:20], "right")


def test_mediapipe_finds_the_rendered_hand_and_the_robot_hand_closes_when_it_closes(
    tmp_path: Path,
) -> None:
    """Only with the optional `hand` extra (`./run setup-hand`); skipped cleanly without it."""
    pytest.importorskip("mediapipe", exc_type=ImportError)
    if not hand_landmarker.default_task_path().is_file():
        pytest.skip("no hand landmarker .task file (run ./run setup-hand)")
    from tcidm_core.demos.hand_tasks import render_hand_bundle
    from tcidm_core.perception.hands.pipeline import perceive_hand
    from tcidm_core.registry import load_registry

    bundle = render_hand_bundle("cloth", tmp_path / "b", 320, 240)
    plan, report = perceive_hand(bundle, "mediapipe")
    assert report["keypoint_source"] == "mediapipe"
    assert report["keypoint_frames_detected"] >= 0.4 * report["frames"]
    assert report["keypoint_err_mm"] < 60.0
    hand = plan.tools[0].effector
    assert report["keypoint_filter"] == {
        "min_cutoff_hz": 1.0,
        "beta_s_per_m": 5.0,
        "d_cutoff_hz": 1.0,
    }
    assert hand.confidence is not None and hand.confidence.shape == (report["frames"],)
    assert (hand.confidence > 0).sum() == report["keypoint_frames_detected"]
    assert "confidence" in plan.to_json()["tools"][0]["effector"]
    robot = load_registry().create("brainco_revo2", overrides=["mount.base=float"])
    closure = robot.hand.closure_from_ctrl(robot.retargeter(plan.tools[0].effector.keypoints))
    n = len(closure)
    # The human hand is open for the first third of the clip and closed for the last third.
    assert closure[-n // 3 :].mean() > closure[: n // 4].mean() + 0.15


@pytest.mark.parametrize("seed", [0, 7])
def test_mediapipe_detects_the_rendered_right_hand_at_frame_0_of_the_ball_clip(
    seed: int, tmp_path: Path
) -> None:
    """Frame 0 seeds the wrist track (PnP of the landmarks + depth): the hand must be found
    there. Only with the optional `hand` extra (`./run setup-hand`); skipped cleanly without it."""
    pytest.importorskip("mediapipe", exc_type=ImportError)
    if not hand_landmarker.default_task_path().is_file():
        pytest.skip("no hand landmarker .task file (run ./run setup-hand)")
    import cv2

    from tcidm_core.demos.hand_tasks import render_hand_bundle

    bundle = render_hand_bundle("ball", tmp_path / "b", 640, 480, seed)
    rgb = cv2.cvtColor(cv2.imread(str(bundle / "frames" / "000000.png")), cv2.COLOR_BGR2RGB)
    landmarker = hand_landmarker.HandLandmarker()
    try:
        det = landmarker.detect(rgb)
    finally:
        landmarker.close()
    assert det is not None and det.handedness == "right"
    with np.load(bundle / "ground_truth.npz", allow_pickle=False) as gt:
        kp_gt = gt["keypoints"][0]
    kp = hand_landmarker.keypoints_in_wrist_frame(det.world_m, "right")
    assert np.linalg.norm(kp - kp_gt, axis=-1).mean() < 0.05  # m
