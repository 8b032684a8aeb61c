"""Effector heads: the learned aperture head learns, ships, generalises, and is chosen by config."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tcidm_core.camera import PinholeCamera
from tcidm_core.cli import main
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import CheckpointError, ConfigError, MissingFileError
from tcidm_core.heads.aperture import load_gripper_head
from tcidm_core.heads.crop import CropGeometry
from tcidm_core.heads.dataset import HeadSamples
from tcidm_core.heads.encoders import HogEncoder
from tcidm_core.heads.fusion import (
    OFFSET_CAP,
    closing_axis_visibility,
    fuse_apertures,
    held_offset,
)
from tcidm_core.heads.gripper_head import GripperHead, HeadInfo
from tcidm_core.heads.metrics import events, score_aperture
from tcidm_core.heads.train import TrainSettings, fit_head
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import perceive
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle

# The grasp of seed 7 (never a training scene): open, closing onto the cube, closed.
CLIP = {"seed": 7, "width": 320, "height": 240, "start_s": 2.8, "duration_s": 2.5}


def toy_crops(n_scenes: int, per_scene: int, seed: int) -> HeadSamples:
    """Two dark fingers whose gap is the aperture, on a per-scene background, brightness, offset."""
    rng = np.random.default_rng(seed)
    crops, labels, scene = [], [], []
    for k in range(n_scenes):
        bg = rng.integers(60, 220, 3)
        dx, dy = rng.integers(-4, 5, 2)
        gain = rng.uniform(0.7, 1.3)
        for _ in range(per_scene):
            a = rng.uniform(0, 1)
            img = np.clip(bg + rng.normal(0, 12, (64, 64, 3)), 0, 255)
            half = 5 + 20 * a
            for side in (-1, 1):
                x = int(32 + dx + side * half)
                cv2.rectangle(img, (x - 3, 20 + dy), (x + 3, 52 + dy), (25, 25, 30), -1)
            cv2.rectangle(img, (8 + dx, 8 + dy), (56 + dx, 20 + dy), (25, 25, 30), -1)
            crops.append(np.clip(img * gain, 0, 255).astype(np.uint8))
            labels.append(a)
            scene.append(k)
    names = tuple(f"toy{k}" for k in range(n_scenes))
    return HeadSamples(np.stack(crops), np.array(labels), np.array(scene), names)


def test_head_learns_a_separable_toy_case_and_generalises_to_held_out_scenes() -> None:
    samples = toy_crops(10, 60, seed=0)
    info = HeadInfo("hog", 0.085, (128, 64), CropGeometry())
    result = fit_head(samples, HogEncoder(64), info, TrainSettings(epochs=40, val_fraction=0.2))
    assert result.val_scenes and not set(result.val_scenes) & set(result.train_scenes)
    assert result.val_mae < 0.06, result.val_mae  # 5 mm of a 2F-85 stroke
    fresh = toy_crops(3, 40, seed=1)  # scenes never seen, not even for model selection
    err = np.abs(result.head.predict_crops(fresh.crops) - fresh.aperture)
    assert err.mean() < 0.08, err.mean()


def test_saved_head_round_trips_and_bad_weights_give_specific_errors(tmp_path: Path) -> None:
    samples = toy_crops(3, 20, seed=2)
    info = HeadInfo("hog", 0.085, (16,), CropGeometry())
    head = fit_head(samples, HogEncoder(64), info, TrainSettings(epochs=2, hidden=(16,))).head
    path = head.save(tmp_path / "head.safetensors")
    back = GripperHead.load(path)
    assert back.info == info
    np.testing.assert_allclose(back.predict_crops(samples.crops), head.predict_crops(samples.crops))
    with pytest.raises(MissingFileError, match="not found"):
        GripperHead.load(tmp_path / "absent.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="unreadable"):
        GripperHead.load(tmp_path / "junk.safetensors")


def test_events_and_scores_count_open_close_timing_in_frames() -> None:
    truth = np.r_[np.ones(20), np.full(30, 0.6), np.ones(20)]
    late = np.r_[np.ones(22), np.full(30, 0.6), np.ones(18)]
    assert [(e.frame, e.kind) for e in events(truth, 0.8)] == [(20, "close"), (50, "open")]
    score = score_aperture(late, truth, stroke_m=0.085)
    assert score.event_errors == (2.0, 2.0) and score.spurious_events == 0
    assert score.mae_m == pytest.approx(4 * 0.4 / 70 * 0.085)
    never = score_aperture(np.ones(70), truth, stroke_m=0.085)
    assert never.max_event_error == float("inf")
    # A clip that carries the cube throughout: the simulation's noise about the held level is no
    # event; a reading that opens is a spurious one at the level the robot acts on.
    held = 0.59 + 0.002 * np.sin(np.arange(70))
    assert score_aperture(held, held[::-1], 0.085).event_errors == ()
    opens = np.r_[np.full(35, 0.59), np.ones(35)]
    assert score_aperture(opens, held, 0.085).event_errors == ()
    assert score_aperture(opens, held, 0.085, threshold=0.775).spurious_events == 1


def test_closing_axis_visibility_is_one_across_the_view_and_zero_along_the_ray() -> None:
    camera = PinholeCamera(
        640, 480, np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), np.eye(4)
    )
    across, along = np.eye(4), np.eye(4)
    across[:3, 3] = along[:3, 3] = [0.0, 0.0, 1.0]  # 1 m in front of the camera
    along[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # TCP +y along the optical axis
    vis = closing_axis_visibility(camera, np.stack([across, along]))
    np.testing.assert_allclose(vis, [1.0, 0.0], atol=1e-12)


def test_fused_aperture_takes_levels_from_the_image_and_timing_from_depth() -> None:
    """Truth: open, closed on a cube at frame 60, open at frame 160. The learned head has exact
    levels but is 4 frames late on the grasp and blind (stale) for 15 frames after the release,
    where the closing axis points along the line of sight; the geometric head is on time but
    reads the closed level 0.08 low, with noise."""
    n = 220
    truth = np.ones(n)
    truth[60:160] = 0.6
    learned = np.ones(n)
    learned[64:175] = 0.6
    rng = np.random.default_rng(0)
    geometric = truth - 0.08 * (truth < 0.8) + rng.normal(0.0, 0.01, n)
    visibility = np.full(n, 0.95)
    visibility[140:200] = 0.45
    fused = fuse_apertures(learned, geometric, visibility)
    assert score_aperture(learned, truth, 0.085).max_event_error >= 4  # each head alone fails
    assert np.abs(geometric - truth)[75:130].mean() > 0.05
    score = score_aperture(fused, truth, 0.085)
    assert score.max_event_error <= 1 and score.spurious_events == 0, score
    assert np.abs(fused - truth)[75:130].max() < 0.03  # the learned level, not the geometric
    # Blind while holding (140-160): the geometric head shifted by the held level difference.
    assert np.abs(fused - truth)[142:158].mean() < 0.03
    with pytest.raises(ValueError, match="shapes differ"):
        fuse_apertures(learned, geometric[:-1], visibility)


def test_fused_aperture_stays_open_while_depth_shows_the_fingers_open() -> None:
    """Truth: open, closed at frame 120. The learned head misreads 0.65 from frame 85 (a cube
    filling the gap between open fingers); the geometric head reads open until the grasp."""
    n = 200
    truth = np.ones(n)
    truth[120:] = 0.6
    learned = truth.copy()
    learned[85:120] = 0.65
    geometric = truth - 0.05 * (truth < 0.8)
    fused = fuse_apertures(learned, geometric, np.full(n, 0.9))
    assert score_aperture(learned, truth, 0.085).max_event_error >= 30
    score = score_aperture(fused, truth, 0.085)
    assert score.max_event_error <= 1 and score.spurious_events == 0, score
    assert fused[85:118].min() >= 0.95 - 1e-9


def test_held_offset_comes_from_steady_seen_frames_and_is_held_through_the_blind_ones() -> None:
    """Learned 0.6 throughout; geometric 0.5 while seen (offset +0.1), then 0.3 while blind
    (frames 40-79, not trusted), then 0.8 with a seen but moving learned head (80-99)."""
    n = 100
    learned = np.full(n, 0.6)
    learned[80:] = 0.6 + 0.1 * np.sin(np.arange(20))  # not steady: never trusted
    geometric = np.full(n, 0.5)
    geometric[40:80] = 0.3
    geometric[80:] = 0.8
    visibility = np.ones(n)
    visibility[40:80] = 0.3
    offset = held_offset(learned, geometric, visibility)
    np.testing.assert_allclose(offset[:38], 0.1, atol=1e-9)
    np.testing.assert_allclose(offset[45:], 0.1, atol=1e-9)  # held from the last trusted frames
    assert not np.any(held_offset(learned, geometric, np.zeros(n)))  # never seen: no offset
    # Partly seen (sin 0.6): a steady level still counts, as the level of a hold.
    np.testing.assert_allclose(held_offset(learned, geometric, np.full(n, 0.6))[:38], 0.1)
    # A collapsed geometric fit (0.6 below the learned level) is not a held object's bias.
    collapsed = held_offset(learned, np.zeros(n), visibility)
    np.testing.assert_allclose(collapsed[:38], OFFSET_CAP)


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def grasp_clip(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    options = RenderOptions(**CLIP, relative_depth=True, flicker=0.005, gt_masks=False)
    return render_bundle(franka, tmp_path_factory.mktemp("heads") / "bundle", options)


def test_shipped_head_reads_open_and_closed_on_every_frame_away_from_transitions(
    grasp_clip: Path,
) -> None:
    learned = load_registry().create("franka_2f85", overrides=["effector.source=learned"])
    result = perceive(load_bundle(grasp_clip), learned)
    head = result.effector_heads["gripper"]
    assert head["source"] == "learned" and head["weights"].endswith(".safetensors")
    predicted = result.plan.tool("gripper").effector.aperture
    truth = GroundTruth.load(grasp_clip / "ground_truth.npz").aperture
    near = np.zeros(truth.shape, bool)
    for ev in events(truth, 0.8):
        near[max(0, ev.frame - 4) : ev.frame + 5] = True
    opened, closed = (truth > 0.95) & ~near, (truth < 0.65) & ~near
    assert opened.sum() >= 10 and closed.sum() >= 10, "the clip must show both states"
    assert np.all(predicted[opened] > 0.8), predicted[opened].min()
    assert np.all(predicted[closed] < 0.7), predicted[closed].max()


def _run(bundle: Path, out: Path, *extra: str) -> dict:
    argv = ["run", str(bundle), "--embodiment", "franka_2f85", "--out", str(out), *extra]
    assert main(argv) == 0
    return json.loads((out / "report.json").read_text())["perception"]["effector_heads"]


def test_config_switches_the_effector_head_as_report_json_shows(
    grasp_clip: Path, tmp_path: Path
) -> None:
    default = _run(grasp_clip, tmp_path / "default")["gripper"]
    assert default["source"] == "fused" and default["encoder"] == "hog"
    by_set = _run(grasp_clip, tmp_path / "set", "--set", "effector.source=geometric")
    assert by_set["gripper"]["source"] == "geometric"
    config = load_registry().embodiment("franka_2f85").config_path.read_text()
    scripted = tmp_path / "scripted.toml"
    scripted.write_text(config.replace('source = "fused"', 'source = "scripted"'))
    by_file = _run(grasp_clip, tmp_path / "file", "--config", str(scripted))
    assert by_file["gripper"]["source"] == "scripted"
    plan = json.loads((tmp_path / "file" / "tool_plan.json").read_text())
    truth = GroundTruth.load(grasp_clip / "ground_truth.npz")
    np.testing.assert_allclose(plan["tools"][0]["effector"]["aperture_m"], truth.aperture_m)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "effector.source=magic",
            r"\[effector\]\.source: 'magic' is not valid; valid: \['learned'",
        ),
        ("effector.encoder=clip", r"\[effector\]\.encoder: 'clip' is not valid; valid: \['hog'"),
        ("effector.weights=3", r"\[effector\]\.weights: expected a path string"),
        (
            "effector.rest_align_s=-1",
            r"\[effector\]\.rest_align_s: expected seconds in \[0, 5\] \(0 = off\), got -1",
        ),
    ],
)
def test_bad_effector_config_names_the_key_and_lists_valid_values(
    override: str, message: str, grasp_clip: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    argv = ["run", str(grasp_clip), "--embodiment", "franka_2f85", "--out", str(tmp_path)]
    assert main([*argv, "--set", override]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "tcidm: error:" in err
    with pytest.raises(ConfigError, match=message):
        load_registry().create("franka_2f85", overrides=[override])


def test_learned_head_with_missing_weights_or_unshipped_encoder_says_what_to_do() -> None:
    registry = load_registry()
    franka = registry.create("franka_2f85", overrides=["effector.weights=nowhere.safetensors"])
    with pytest.raises(MissingFileError, match=r"\[effector\]\.weights: no such file"):
        load_gripper_head(franka.config.gripper_head, franka, "gripper")
    dino = registry.create("franka_2f85", overrides=["effector.encoder=dinov3"])
    with pytest.raises(ConfigError, match="ships no dinov3 gripper-head weights"):
        load_gripper_head(dino.config.gripper_head, dino, "gripper")


def test_dinov3_encoder_head_trains_saves_and_loads_from_a_local_checkpoint(
    tmp_path: Path,
) -> None:
    transformers = pytest.importorskip("transformers")
    from tcidm_core.heads.encoders import create_encoder

    config = transformers.DINOv3ViTConfig(
        patch_size=8,
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=2,
        num_attention_heads=2,
        image_size=32,
        num_register_tokens=2,
    )
    transformers.DINOv3ViTModel(config).save_pretrained(tmp_path / "dinov3")
    options = {"checkpoint": str(tmp_path / "dinov3")}
    encoder = create_encoder("dinov3", 64, options)
    assert encoder.dim == 64  # CLS + mean of the patch tokens
    samples = toy_crops(3, 16, seed=3)
    info = HeadInfo("dinov3", 0.085, (16,), CropGeometry())
    head = fit_head(samples, encoder, info, TrainSettings(epochs=2, hidden=(16,))).head
    back = GripperHead.load(head.save(tmp_path / "dino_head.safetensors"), options)
    assert back.info.encoder == "dinov3"
    np.testing.assert_allclose(
        back.predict_crops(samples.crops), head.predict_crops(samples.crops), atol=1e-6
    )
    with pytest.raises(ConfigError, match="needs a local DINOv3 checkpoint"):
        GripperHead.load(tmp_path / "dino_head.safetensors")


def test_train_cli_writes_loadable_weights_and_a_loss_curve(
    grasp_clip: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    import shutil

    data = tmp_path / "data"
    shutil.copytree(grasp_clip, data / "a")
    argv = ["train", "gripper-head", "--bundles", str(data), "--epochs", "3", "--members", "2"]
    argv += ["--out", str(tmp_path / "h.safetensors"), "--plot", str(tmp_path / "loss.png")]
    assert main(argv) == 2
    assert "need >= 2" in capsys.readouterr().err
    shutil.copytree(grasp_clip, data / "b")
    assert main([*argv, "--members", "0"]) == 2
    assert "--members 0" in capsys.readouterr().err
    assert main(argv) == 0
    head = GripperHead.load(tmp_path / "h.safetensors")
    assert head.info.encoder == "hog" and json.loads(head.info.trained_on) == ["a", "b"]
    assert head.info.members == len(head.mlps) == 2
    assert cv2.imread(str(tmp_path / "loss.png")) is not None


def test_head_members_predict_their_mean_and_survive_a_save(tmp_path: Path) -> None:
    import torch

    from tcidm_core.heads.gripper_head import ApertureMLP

    info = HeadInfo("hog", 0.085, (16,), CropGeometry())
    encoder = HogEncoder(64)
    members = []
    for seed in (1, 2):
        torch.manual_seed(seed)
        members.append(ApertureMLP(encoder.dim, (16,)))
    crops = np.random.default_rng(0).integers(0, 256, (8, 64, 64, 3), dtype=np.uint8)
    alone = [GripperHead(info, m, encoder).predict_crops(crops) for m in members]
    assert np.abs(alone[0] - alone[1]).max() > 1e-3  # the members differ
    head = GripperHead(info, members, encoder)
    np.testing.assert_allclose(head.predict_crops(crops), np.mean(alone, axis=0), atol=1e-6)
    loaded = GripperHead.load(head.save(tmp_path / "two.safetensors"))
    assert loaded.info.members == 2
    np.testing.assert_allclose(loaded.predict_crops(crops), head.predict_crops(crops), atol=1e-7)


def test_aperture_bench_refuses_seeds_the_head_trained_on(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    args = ["bench", "gripper-head", "--first-seed", "105", "--cache", str(tmp_path)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--first-seed 105" in err and ">= 1000" in err
    assert not any(tmp_path.iterdir())  # nothing rendered
    randomized = ["bench", "gripper-head", "--suite", "randomized", "--first-seed", "5030"]
    assert main([*randomized, "--scenes", "3", "--cache", str(tmp_path)]) == 2
    assert "5000-5039" in capsys.readouterr().err  # the randomized scenes it trained on
    assert not any(tmp_path.iterdir())


def test_hog_encodes_large_sets_in_batches_with_the_same_features() -> None:
    crops = np.random.default_rng(3).integers(0, 256, (50, 64, 64, 3), dtype=np.uint8)
    whole = HogEncoder(64).encode(crops)
    batched = HogEncoder(64)
    batched.batch = 16  # 50 crops: 4 batches, the last one short
    np.testing.assert_array_equal(batched.encode(crops), whole)
    assert whole.shape == (50, HogEncoder(64).dim)
    with pytest.raises(ConfigError, match=r"\(N, 64, 64, 3\)"):
        HogEncoder(64).encode(crops[0])


def test_a_plugin_registers_an_aperture_source_chosen_by_config_and_timed_by_the_core() -> None:
    from types import SimpleNamespace

    from tcidm_core.heads.aperture import ApertureInputs, estimate_aperture
    from tcidm_core.registry import ComponentEntry

    def half_open(inputs: ApertureInputs) -> tuple[np.ndarray, dict[str, str], list[str]]:
        stroke = float(inputs.embodiment.gripper_stroke_m(inputs.tool) or 0.0)
        return np.full(inputs.T_base_tcp.shape[0], 0.5 * stroke), {"model": "half"}, ["half"]

    registry = load_registry()
    with pytest.raises(ConfigError, match=r"\[effector\]\.source: 'half' is not valid; valid: "):
        registry.create("franka_2f85", overrides=["effector.source=half"])
    registry.effector_heads["half"] = ComponentEntry("half", lambda: half_open)
    # held_check (on for the Franka since issue 18) needs the video; this bundle has none.
    franka = registry.create(
        "franka_2f85", overrides=["effector.source=half", "effector.held_check=false"]
    )
    bundle = SimpleNamespace(n_frames=40, fps=30.0)
    T = np.repeat(np.eye(4)[None], 40, axis=0)
    state, info, warnings = estimate_aperture(bundle, franka, "gripper", T, np.zeros(40), True)  # type: ignore[arg-type]
    np.testing.assert_allclose(state.aperture, 0.5)
    assert info["source"] == "half" and info["model"] == "half" and warnings == ["half"]


def test_a_true_event_too_near_the_clip_s_end_to_be_scored_is_left_out() -> None:
    from tcidm_core.heads.metrics import EVENT_WINDOW, MIN_HOLD, score_aperture

    n = 40
    truth = np.where(np.arange(n) < 20, 1.0, 0.5)
    late = np.where(np.arange(n) < 23, 1.0, 0.5)  # 3 frames late: a miss
    assert score_aperture(late, truth, 0.085).event_errors == (3.0,)
    edge = n - EVENT_WINDOW - MIN_HOLD  # the last frame whose +-2 window fits the clip
    for frame, scored in ((edge, True), (edge + 1, False)):
        truth = np.where(np.arange(n) < frame, 1.0, 0.5)
        errors = score_aperture(truth, truth, 0.085).event_errors
        assert errors == ((0.0,) if scored else ())
