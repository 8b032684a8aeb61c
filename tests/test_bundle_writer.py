"""The one bundle writer: what it writes loads as a plan bundle; partial extras are refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.bundle_writer import BundleMeta, BundleWriter, per_tool, write_bundle
from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import TcidmError
from tcidm_core.perception.bundle import load_bundle

W, H, N = 64, 48, 3
CAMERA = PinholeCamera.look_at(W, H, 50.0, np.array([1.0, 0.0, 0.5]), np.zeros(3))
META = BundleMeta(
    embodiment="franka_2f85",
    effector0=per_tool({"gripper": {"aperture": 1.0}}),
    instruction="test",
    joint_names=["j1", "j2"],
    q0=np.array([0.1, -0.2]),
    T_base_tcp0=per_tool({"gripper": np.eye(4)}),
    relative_kind="disparity",
)


def _frames() -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (H, W, 3), dtype=np.uint8) for _ in range(N)]


def test_a_written_bundle_loads_with_every_part(tmp_path: Path) -> None:
    depth = np.full((H, W), 0.8, np.float32)
    poses = [np.eye(4) for _ in range(N)]
    with BundleWriter(tmp_path, 30.0, CAMERA, png_frames=True) as writer:
        for rgb, T in zip(_frames(), poses):
            writer.add_frame(rgb, depth * 2.0, T)
        writer.finish(depth, META)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert list(meta) == [
        "instruction", "fps", "camera", "embodiment", "joint_names", "q0", "T_base_tcp0",
        "effector0", "relative_kind", "camera_poses",
    ]  # fmt: skip
    assert meta["effector0"] == {"aperture": 1.0} and np.shape(meta["T_base_tcp0"]) == (4, 4)
    assert len(list((tmp_path / "frames").glob("*.png"))) == N
    bundle = load_bundle(tmp_path)
    assert bundle.frames.shape == (N, H, W, 3) and bundle.fps == 30.0
    assert bundle.relative_depth is not None and bundle.relative_depth.shape == (N, H, W)
    assert bundle.relative_kind == "disparity" and bundle.camera_poses is not None
    np.testing.assert_array_equal(bundle.depth0_m, depth)
    np.testing.assert_allclose(bundle.camera.K, CAMERA.K)


def test_relative_depth_for_some_frames_only_is_refused(tmp_path: Path) -> None:
    depth = np.ones((H, W), np.float32)
    with pytest.raises(TcidmError, match="relative depth for 2 of 3 frames"):
        write_bundle(tmp_path, 30.0, CAMERA, _frames(), depth, META, [depth, depth])


def test_a_frame_of_another_size_than_the_camera_is_refused(tmp_path: Path) -> None:
    writer = BundleWriter(tmp_path, 30.0, CAMERA)
    with pytest.raises(TcidmError, match="frame 0 is"):
        writer.add_frame(np.zeros((H + 1, W, 3), np.uint8))
    writer.close()
