"""Perception: the pipeline recovers a rendered trajectory, and every bad bundle gives its error.

Bundles are rendered by `tcidm_core.render` (offscreen GL: `MUJOCO_GL=egl`, set by `./run test`).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from tcidm_core import ToolPlan
from tcidm_core.bench.perception import pose_errors
from tcidm_core.cli import main
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import (
    BundleError,
    CameraError,
    DepthError,
    JointMismatchError,
    ToolNotVisibleError,
    VideoError,
)
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import PerceptionSettings, perceive, perception_settings
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle

# 2 s of the pick at 480x360: descent onto the cube, closing, start of the lift.
CLIP = {"seed": 2, "width": 480, "height": 360, "start_s": 2.4, "duration_s": 2.0}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def bundle_dir(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    options = RenderOptions(**CLIP, relative_depth=True, flicker=0.005, gt_depth=True)
    return render_bundle(franka, tmp_path_factory.mktemp("perception") / "bundle", options)


@pytest.fixture(scope="module")
def truth(bundle_dir: Path) -> GroundTruth:
    return GroundTruth.load(bundle_dir / "ground_truth.npz")


def test_pipeline_recovers_the_tcp_trajectory_from_relative_depth(
    franka: Embodiment, bundle_dir: Path, truth: GroundTruth
) -> None:
    result = perceive(load_bundle(bundle_dir), franka)
    track = result.plan.tool("gripper")
    dp, dr = pose_errors(track.T_base_tcp, truth.T_base_tcp)
    moved = np.linalg.norm(truth.T_base_tcp[-1, :3, 3] - truth.T_base_tcp[0, :3, 3]) * 100
    assert moved > 5.0, "the clip must move the tool for this test to mean anything"
    assert dp.mean() < 1.0 and dp.max() < 2.5, (dp.mean(), dp.max())
    assert dr.mean() < 3.0, dr.mean()
    assert track.valid.mean() > 0.9


def test_pipeline_sees_the_gripper_close(
    franka: Embodiment, bundle_dir: Path, truth: GroundTruth
) -> None:
    eff = perceive(load_bundle(bundle_dir), franka).plan.tool("gripper").effector
    assert eff.type == "gripper"
    opened = truth.aperture_m > 0.08
    closed = truth.aperture_m < 0.055
    assert opened.sum() > 5 and closed.sum() > 5
    assert np.median(eff.aperture_m[opened]) > 0.07
    assert np.median(eff.aperture_m[closed]) < 0.06


def test_robust_pipeline_beats_the_paper_top_k_chain_on_rotation(
    franka: Embodiment, bundle_dir: Path, truth: GroundTruth
) -> None:
    bundle = load_bundle(bundle_dir)
    _, default = pose_errors(perceive(bundle, franka).plan.tools[0].T_base_tcp, truth.T_base_tcp)
    paper = PerceptionSettings(solver="topk", depth_fit="frame0")
    _, chained = pose_errors(
        perceive(bundle, franka, paper).plan.tools[0].T_base_tcp, truth.T_base_tcp
    )
    assert chained.mean() > 2 * default.mean()


def test_run_writes_every_output_of_the_contract(bundle_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["run", str(bundle_dir), "--embodiment", "franka_2f85", "--out", str(out)]) == 0
    for name in ("tool_plan.json", "joint_plan.npz", "report.json", "overlay.mp4"):
        assert (out / name).is_file(), name
    plan = ToolPlan.load(out / "tool_plan.json")
    assert plan.n_frames == load_bundle(bundle_dir).n_frames
    cap = cv2.VideoCapture(str(out / "overlay.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == plan.n_frames
    report = json.loads((out / "report.json").read_text())
    assert report["perception"]["tools"]["gripper"]["tracked_points_mean"] > 5


# ------------------------------------------------------------------------------- bad input
def _copy(bundle_dir: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "bad"
    shutil.copytree(bundle_dir, dst)
    (dst / "ground_truth.npz").unlink()
    return dst


def _edit_meta(folder: Path, **changes: object) -> None:
    meta = json.loads((folder / "meta.json").read_text())
    for key, value in changes.items():
        node = meta
        *path, last = key.split("__")
        for k in path:
            node = node[k]
        node[last] = value
    (folder / "meta.json").write_text(json.dumps(meta))


def _fails(capsys: pytest.CaptureFixture[str], folder: Path, tmp_path: Path, pattern: str) -> None:
    out = tmp_path / "out"
    code = main(["run", str(folder), "--embodiment", "franka_2f85", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("tcidm: error: ") and "\n" not in err, err
    assert pattern in err, err
    assert not out.exists() or not any(out.iterdir()), "partial output left behind"


def test_missing_video(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    (folder / "video.mp4").unlink()
    _fails(capsys, folder, tmp_path, "no plan video")
    with pytest.raises(VideoError):
        load_bundle(folder)


def test_unreadable_video(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    (folder / "video.mp4").write_bytes(b"\x00" * 1000)
    _fails(capsys, folder, tmp_path, "video.mp4")


def test_zero_frames(bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = _copy(bundle_dir, tmp_path)
    (folder / "video.mp4").unlink()
    (folder / "frames").mkdir()
    _fails(capsys, folder, tmp_path, "zero frames")


def test_frame_size_differs_from_the_camera(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    _edit_meta(folder, camera__width=640)
    _fails(capsys, folder, tmp_path, "480x360 but the camera in meta.json is 640x360")


@pytest.mark.parametrize(
    "K, message",
    [
        ([[500, 0, 240], [0, 500, 180]], "expected shape (3, 3)"),
        ([[-500, 0, 240], [0, 500, 180], [0, 0, 1]], "must be positive"),
    ],
)
def test_bad_intrinsics(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], K: list, message: str
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    _edit_meta(folder, camera__K=K)
    _fails(capsys, folder, tmp_path, message)
    with pytest.raises(CameraError):
        load_bundle(folder)


def test_non_rigid_camera_pose(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    T = np.array(json.loads((folder / "meta.json").read_text())["camera"]["T_base_camera"])
    T[:3, :3] *= 1.1
    _edit_meta(folder, camera__T_base_camera=T.tolist())
    _fails(capsys, folder, tmp_path, "rigid")


@pytest.mark.parametrize(
    "depth, message",
    [
        (np.zeros((10, 10), np.float32), "shape (10, 10), expected (H, W) = (360, 480)"),
        (np.zeros((360, 480), np.float32), "no valid pixel"),
        (np.full((360, 480), 900.0, np.float32), "not a plausible distance in metres"),
        (np.full((360, 480), 1, np.int32), "dtype int32"),
    ],
)
def test_bad_depth(
    bundle_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    depth: np.ndarray,
    message: str,
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    np.save(folder / "depth0.npy", depth)
    _fails(capsys, folder, tmp_path, message)
    with pytest.raises(DepthError):
        load_bundle(folder)


def test_unknown_embodiment_in_the_bundle(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    _edit_meta(folder, embodiment="t1000")
    _fails(capsys, folder, tmp_path, "unknown embodiment 't1000'; available: ")


def test_q0_of_the_wrong_length(
    franka: Embodiment, bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    _edit_meta(folder, q0=[0.0, 0.1, 0.2])
    _fails(capsys, folder, tmp_path, "meta.json q0: 3 values for the 7 joint_names")
    with pytest.raises(BundleError):
        load_bundle(folder)
    _edit_meta(folder, joint_names=None)  # no joint names: the robot's joint count decides
    with pytest.raises(JointMismatchError, match="3 joint values, franka_2f85 has 7 joints"):
        perceive(load_bundle(folder), franka)


def test_q0_outside_the_joint_ranges_is_refused_before_perception(
    franka: Embodiment, bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    _edit_meta(folder, q0=[9.0] * 7)
    _fails(capsys, folder, tmp_path, "panda_joint1 = 9 (range [-2.897, 2.897])")
    with pytest.raises(JointMismatchError, match="and 4 more"):
        franka.check_q(np.full(7, 9.0), "q0")
    np.testing.assert_array_equal(franka.check_q(franka.home_q), franka.home_q)


def test_t_base_tcp0_that_disagrees_with_q0_is_refused(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    T = np.array(meta["T_base_tcp0"])
    T[2, 3] += 0.02  # 2 cm above where q0 puts the TCP
    _edit_meta(folder, T_base_tcp0=T.tolist())
    _fails(capsys, folder, tmp_path, "lies 20.0 mm / 0.0 deg from the forward kinematics of q0")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"effector0": {"gripper": {"aperture": "wide"}}}, "aperture: 'wide'; expected a number"),
        ({"effector0": {"aperture": 1.7}}, "effector0.aperture: 1.7; expected a number in [0, 1]"),
        ({"effector0": [0.5]}, "effector0: expected an object"),
    ],
)
def test_bad_effector0(
    bundle_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    change: dict,
    message: str,
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    _edit_meta(folder, **change)
    _fails(capsys, folder, tmp_path, message)
    with pytest.raises(BundleError):
        load_bundle(folder)


@pytest.mark.parametrize(
    ("damage", "message"),
    [("not json", "malformed JSON"), ("missing", "no meta.json")],
)
def test_a_bundle_without_readable_meta_is_named_as_a_bundle(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage: str, message: str
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    if damage == "missing":
        (folder / "meta.json").unlink()  # not taken for a folder holding tool_plan.json
    else:
        (folder / "meta.json").write_text("{not json")
    _fails(capsys, folder, tmp_path, message)


def test_tool_not_visible_in_frame_0(
    franka: Embodiment, bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _copy(bundle_dir, tmp_path)
    meta = json.loads((folder / "meta.json").read_text())
    T = np.array(meta["camera"]["T_base_camera"])
    T[:3, :3] = T[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # turn the camera around its y axis
    _edit_meta(folder, camera__T_base_camera=T.tolist())
    _fails(capsys, folder, tmp_path, "not visible in frame 0: its TCP projects to pixel")
    with pytest.raises(ToolNotVisibleError):
        perceive(load_bundle(folder), franka)


# ------------------------------------------------------------------------------- backends
class _DisparityModel:
    """Stands in for Depth Anything: an affine disparity of the true depth, frame by frame."""

    def __init__(self, depth: np.ndarray) -> None:
        self.depth = depth
        self.calls = 0

    def relative_depth(self, frame: np.ndarray) -> np.ndarray:
        d = self.depth[self.calls]
        self.calls += 1
        return np.where(d > 0, 0.3 / np.maximum(d, 1e-6) + 0.1, 0.0).astype(np.float32)


def test_depth_backend_chosen_by_config_replaces_the_bundle_depth(
    franka: Embodiment, bundle_dir: Path, truth: GroundTruth
) -> None:
    import dataclasses

    from tcidm_core.registry import ComponentEntry

    assert truth.depth is not None
    model = _DisparityModel(truth.depth)
    backends = {"depth:standin": ComponentEntry("standin", lambda: model)}
    bundle = dataclasses.replace(load_bundle(bundle_dir), relative_depth=None)
    settings = PerceptionSettings(depth="standin")
    result = perceive(bundle, franka, settings, backends=backends)
    assert model.calls == bundle.n_frames
    dp, dr = pose_errors(result.plan.tools[0].T_base_tcp, truth.T_base_tcp)
    assert dp.mean() < 1.0 and dr.mean() < 3.0, (dp.mean(), dr.mean())


def test_mask_backend_is_prompted_with_a_box_around_the_tool(
    franka: Embodiment, bundle_dir: Path, truth: GroundTruth
) -> None:
    from tcidm_core.registry import ComponentEntry

    boxes: list[list[float]] = []

    class Segmenter:
        def segment(self, frame: np.ndarray, box_xyxy: list[float]) -> np.ndarray:
            boxes.append(box_xyxy)
            assert truth.tool_mask is not None
            return truth.tool_mask[0]

    backends = {"mask:standin": ComponentEntry("standin", Segmenter)}
    bundle = load_bundle(bundle_dir)
    result = perceive(bundle, franka, PerceptionSettings(mask="standin"), backends=backends)
    ((x0, y0, x1, y1),) = boxes
    uv, _ = bundle.camera.project(truth.T_base_tcp[0][None, :3, 3])
    assert x0 <= uv[0, 0] <= x1 and y0 <= uv[0, 1] <= y1
    seeds = result.traces["gripper"].tracks_uv[0]
    assert len(seeds) > 0
    assert truth.tool_mask is not None
    inside = truth.tool_mask[0][seeds[:, 1].astype(int), seeds[:, 0].astype(int)]
    assert inside.all(), "frame-0 tracks must come from the segmenter's mask"


def test_unknown_backend_in_the_config_lists_the_valid_ones(
    bundle_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = [
        "run",
        str(bundle_dir),
        "--embodiment",
        "franka_2f85",
        "--out",
        str(out),
        "--set",
        "perception.depth=zoedepth",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "perception.depth = 'zoedepth'" in err and "depth_anything" in err and "vggt" in err


# A CoTracker3 stand-in with the real call signature whose tracks come from OpenCV
# Lucas-Kanade, frame to frame from each query's frame: a real tracker behind the adapter.
LK_COTRACKER = """
import cv2
import numpy as np
import torch

CALLS = []


class CoTrackerPredictor(torch.nn.Module):
    def __init__(self, checkpoint=None, offline=True, v2=False, window_len=60):
        super().__init__()
        torch.load(checkpoint)

    def forward(self, video, queries=None, backward_tracking=False, **kwargs):
        frames = video[0].permute(0, 2, 3, 1).numpy().astype(np.uint8)
        gray = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
        q = queries[0].numpy()
        CALLS.append((len(frames), sorted(set(q[:, 0].astype(int).tolist()))))
        n_t, n = len(frames), q.shape[0]
        xy = np.repeat(q[None, :, 1:], n_t, axis=0).astype(np.float32)
        vis = np.zeros((n_t, n), bool)
        for k in range(n):
            start = int(q[k, 0])
            vis[start, k] = True
            for t in range(start + 1, n_t):
                p, st, _ = cv2.calcOpticalFlowPyrLK(
                    gray[t - 1], gray[t], xy[t - 1, k].reshape(1, 1, 2), None,
                    winSize=(21, 21), maxLevel=3)
                xy[t, k] = p.reshape(2)
                vis[t, k] = bool(st[0, 0]) and vis[t - 1, k]
        return torch.from_numpy(xy)[None], torch.from_numpy(vis)[None]
"""


def test_pipeline_tracks_with_a_pretrained_tracker_backend_chosen_by_config(
    bundle_dir: Path, truth: GroundTruth, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    import torch

    site = tmp_path / "site"
    (site / "cotracker").mkdir(parents=True)
    (site / "cotracker" / "__init__.py").touch()
    (site / "cotracker" / "predictor.py").write_text(LK_COTRACKER)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "cotracker", raising=False)
    monkeypatch.delitem(sys.modules, "cotracker.predictor", raising=False)
    torch.save({}, tmp_path / "scaled_offline.pth")
    franka = load_registry().create(
        "franka_2f85",
        overrides=[
            "perception.tracker=cotracker3",
            f"perception.cotracker3.checkpoint='{tmp_path / 'scaled_offline.pth'}'",
            "effector.source=geometric",
        ],
    )
    settings = perception_settings(franka.config.table("perception"))
    result = perceive(load_bundle(bundle_dir), franka, settings)
    calls = sys.modules["cotracker.predictor"].CALLS
    assert len(calls) == truth.n_frames - 1  # one online step per frame after the first
    assert all(n <= settings.tracker_window and frames == [n - 2] for n, frames in calls)
    dp, dr = pose_errors(result.plan.tools[0].T_base_tcp, truth.T_base_tcp)
    assert dp.mean() < 1.0 and dr.mean() < 3.0, (dp.mean(), dr.mean())
    # The tracks survive the step as well as the embedded Lucas-Kanade's do (0 if they were lost).
    lk = perceive(load_bundle(bundle_dir), franka, dataclasses.replace(settings, tracker="lk"))
    n_backend = np.mean(result.traces["gripper"].n_tracks)
    assert n_backend >= 0.8 * np.mean(lk.traces["gripper"].n_tracks) > 0, n_backend
    sys.modules.pop("cotracker.predictor")
    sys.modules.pop("cotracker")


def test_unknown_tracker_backend_names_the_valid_ones(bundle_dir: Path, franka: Embodiment) -> None:
    from tcidm_core.errors import ConfigError

    with pytest.raises(ConfigError, match=r"perception\.tracker = 'tapir'.*'cotracker3'"):
        perceive(load_bundle(bundle_dir), franka, PerceptionSettings(tracker="tapir"))


def test_a_held_orientation_out_of_range_is_refused() -> None:
    from tcidm_core.errors import ConfigError
    from tcidm_core.perception.settings import perception_settings

    with pytest.raises(ConfigError, match=r"hold_orientation_sd_deg: expected .* >= 0, got -1"):
        perception_settings({"hold_orientation_sd_deg": -1.0})
    with pytest.raises(ConfigError, match=r"hold_orientation_sd_deg: 120\.0; expected .*\[0, 90\]"):
        perception_settings({"hold_orientation_sd_deg": 120.0})
    assert perception_settings({"hold_orientation_sd_deg": 3}).hold_orientation_sd_deg == 3
    with pytest.raises(ConfigError, match=r"arm_colour_bins: 300; expected .*\[4, 128\]"):
        perception_settings({"arm_colour_bins": 300})
    with pytest.raises(ConfigError, match=r"arm_accel_sd_rad_s2: 0\.0; expected .*\[0\.1, 1000\]"):
        perception_settings({"arm_accel_sd_rad_s2": 0.0})
    with pytest.raises(ConfigError, match=r"arm_opening_sd_m: 2\.0; expected .*\[0\.0001, 1\]"):
        perception_settings({"arm_opening_sd_m": 2.0})


def test_bench_plots_the_condition_that_ran(franka: Embodiment, tmp_path: Path) -> None:
    """Without the 1 % flicker condition the plot is of the first condition run, and says so."""
    from tcidm_core.bench.perception import run

    plot = tmp_path / "plot.png"
    table = run(
        franka, 160, 120, 1.0, n_scenarios=2, plot_path=plot, conditions=["exact"], cache=tmp_path
    )
    assert plot.is_file() and cv2.imread(str(plot)) is not None
    rows = [line.split() for line in table.splitlines() if line.startswith("exact")]
    assert [r[1] for r in rows] == ["default", "paper", "2D"], table


def test_perceive_defaults_to_the_embodiments_perception_table(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """`tcidm demo` and the benches call `perceive` without settings: the config's
    `[perception]` (and `--set perception.*`) must still apply."""
    import tcidm_core.perception.pipeline as pipeline

    seen: list[str] = []

    def stop(bundle: object, depth: str, *args: object) -> None:
        seen.append(depth)
        raise RuntimeError("stop")

    monkeypatch.setattr(pipeline, "apply_depth_backend", stop)
    franka = load_registry().create("franka_2f85", overrides=["perception.depth=depth_anything"])
    with pytest.raises(RuntimeError, match="stop"):
        pipeline.perceive(None, franka)  # type: ignore[arg-type]
    assert seen == ["depth_anything"]
