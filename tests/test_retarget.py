"""Hand retargeting: human-hand model, optimisation and learned retargeters, config swapping."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tcidm_core.effector import HandState
from tcidm_core.errors import CheckpointError, ConfigError, ShapeError
from tcidm_core.hands import human
from tcidm_core.hands.learned import LearnedRetargeter
from tcidm_core.hands.optimisation import OptimisationRetargeter
from tcidm_core.hands.targets import tip_errors_m
from tcidm_core.hands.train import HELD_OUT_SEED, TrainSettings, perturb_tips, train
from tcidm_core.registry import load_registry
from tcidm_core.sim.replay import replay
from tcidm_core.tool_plan import ToolPlan
from tcidm_plugins.dexhand import DexHandEmbodiment

HANDS = ("inspire_rh56", "brainco_revo2")


def make(name: str, *overrides: str) -> DexHandEmbodiment:
    emb = load_registry().create(name, overrides=["mount.base=float", *overrides])
    assert isinstance(emb, DexHandEmbodiment)
    return emb


def held_out(closure: float, n: int = 20) -> np.ndarray:
    """Held-out poses near one closure: random hand sizes and per-finger deviations."""
    rng = np.random.default_rng(HELD_OUT_SEED + int(closure * 100))
    c = np.clip(closure + rng.normal(0.0, 0.05, (n, 5)), 0.0, 1.0)
    return human.keypoints(human.poses_from_closure(c, rng.uniform(*human.HAND_LENGTH_M, n)))


def test_human_hand_model_is_anatomical_and_in_the_wrist_frame() -> None:
    kp = human.keypoints(human.sample_poses(500, np.random.default_rng(0)))
    assert kp.shape == (500, 21, 3)
    np.testing.assert_allclose(kp[:, 0], 0.0)
    flat = human.keypoints(human.poses_from_closure(np.zeros((1, 5))))[0]
    np.testing.assert_allclose(human.wrist_frame(flat), np.eye(4), atol=1e-9)
    # Open hand: fingertips 0.15-0.21 m from the wrist (hand length 0.19 m); fist: all close.
    fist = human.keypoints(human.poses_from_closure(np.ones((1, 5))))[0]
    assert 0.17 < np.linalg.norm(flat[12]) < 0.2
    assert np.linalg.norm(fist[12]) < 0.11
    # Flexion curls towards the palm normal (+y); at most 10 deg of MCP hyperextension.
    assert np.all(kp[:, human.TIP_IDS[1:], 1] > -0.02)
    assert np.all(fist[human.TIP_IDS, 1] > 0.015)
    np.testing.assert_allclose(
        human.wrist_frame(human.mirror(flat), "left")[:3, :3], np.eye(3), atol=1e-9
    )


@pytest.mark.parametrize("name", HANDS)
@pytest.mark.parametrize("kind", ["optimisation", "learned"])
def test_robot_hand_closes_when_the_human_hand_closes_and_opens_when_it_opens(
    name: str, kind: str
) -> None:
    emb = make(name, f"effector.retargeter={kind}")
    hand = emb.hand
    opened = hand.closure_from_ctrl(emb.retargeter(held_out(0.0)))
    closed = hand.closure_from_ctrl(emb.retargeter(held_out(1.0)))
    half = hand.closure_from_ctrl(emb.retargeter(held_out(0.5)))
    assert opened.mean() < 0.1 and opened.max() < 0.35, opened.max(axis=0)
    assert closed.mean() > 0.8 and closed.min() > 0.5, closed.min(axis=0)
    assert np.all(opened.mean(0) < half.mean(0)) and np.all(half.mean(0) < closed.mean(0))


@pytest.mark.parametrize("name", HANDS)
def test_learned_commands_stay_in_range_even_for_wild_keypoints(name: str) -> None:
    emb = make(name)
    rng = np.random.default_rng(3)
    kp = rng.normal(0.0, 0.2, (300, 21, 3))
    ctrl = emb.retargeter(kp)
    lo, hi = emb.hand.ctrl_range.T
    assert np.all(ctrl >= lo) and np.all(ctrl <= hi)
    with pytest.raises(ShapeError, match=r"\(N, 21, 3\)"):
        emb.retargeter(rng.normal(size=(4, 20, 3)))


def test_learned_is_close_to_optimisation_on_held_out_poses() -> None:
    emb = make("inspire_rh56")
    opt = OptimisationRetargeter(emb.hand)
    kp = human.keypoints(human.sample_poses(40, np.random.default_rng(HELD_OUT_SEED)))
    err = np.abs(emb.retargeter(kp) - opt(kp, warm_start=False))
    assert err.mean() < 0.05


@pytest.mark.parametrize("name", HANDS)
def test_learned_follows_the_optimisation_on_hands_shaped_unlike_the_model(name: str) -> None:
    """A detector's hands are not the authored model's: other palms (each finger's chain moved
    about 1 cm) and fingertips off the model's flexion planes (held-out seed)."""
    emb = make(name)
    rng = np.random.default_rng(HELD_OUT_SEED + 1)
    kp = perturb_tips(human.keypoints(human.sample_poses(60, rng)), rng)
    for root, shift in zip(human.ROOT_IDS, rng.normal(0.0, 0.01, (5, 60, 1, 3))):
        kp[:, root : root + 4] += shift
    learned = tip_errors_m(emb.hand, emb.retargeter(kp), kp).mean()
    optimum = tip_errors_m(emb.hand, OptimisationRetargeter(emb.hand)(kp, warm_start=False), kp)
    assert learned < optimum.mean() + 0.001  # m: within 1 mm of the optimiser's fingertips


def test_perturbed_tips_turn_and_shorten_the_fingers_only() -> None:
    rng = np.random.default_rng(3)
    kp = human.keypoints(human.sample_poses(200, rng))
    out = perturb_tips(kp, rng)
    moved = np.setdiff1d(np.arange(21), human.TIP_IDS)
    np.testing.assert_array_equal(out[:, moved], kp[:, moved])
    before = kp[:, human.TIP_IDS] - kp[:, human.ROOT_IDS]
    after = out[:, human.TIP_IDS] - out[:, human.ROOT_IDS]
    cos = (
        np.sum(before * after, -1)
        / np.linalg.norm(before, axis=-1)
        / np.linalg.norm(after, axis=-1)
    )
    turn = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    assert 9.0 < np.median(turn) < 11.5  # |N(0, 15 deg)| has a median of 10.1 deg
    # Never longer than the finger's bones (as before the turn, up to the tip's own bone).
    assert np.all(np.linalg.norm(after, axis=-1) <= human.chain_lengths(kp) + 1e-9)


def _hand_plan(closure: np.ndarray, handedness: str = "right") -> ToolPlan:
    n = closure.shape[0]
    kp = human.keypoints(human.poses_from_closure(np.repeat(closure[:, None], 5, axis=1)))
    if handedness == "left":
        kp = human.mirror(kp)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = [0.5, 0.0, 0.3]
    return ToolPlan.single("hand", np.arange(n) / 30.0, T, HandState(kp, handedness))


def test_the_same_tool_plan_drives_either_hand_by_config_only() -> None:
    plan = _hand_plan(np.concatenate([np.zeros(10), np.linspace(0, 1, 30), np.ones(20)]))
    for name in HANDS:
        emb = make(name)
        joint_plan = emb.solve(plan)
        assert joint_plan.actuator_names == emb.hand_actuators
        result = replay(emb, joint_plan, hold_s=0.3)
        measured = result.effector_measured["hand"]
        assert measured[:10].max() < 0.15  # open while the human hand is open
        assert measured[-1] > 0.6  # closed at the end
    with pytest.raises(ConfigError, match="valid"):
        make("brainco_revo2", "effector.retargeter=dex")


def test_a_left_hand_is_mirrored_onto_the_right_robot_hand() -> None:
    emb = make("brainco_revo2")
    closure = np.linspace(0, 1, 5)
    right = emb.effector_ctrl(_hand_plan(closure))
    left = emb.effector_ctrl(_hand_plan(closure, "left"))
    for name in right:
        np.testing.assert_allclose(left[name], right[name], atol=1e-6)


def test_training_is_seeded_writes_safetensors_and_a_loss_plot(tmp_path: Path) -> None:
    emb = make("brainco_revo2")
    settings = TrainSettings(poses=300, epochs=15, batch=128)
    a = train(emb.hand, tmp_path / "a.safetensors", settings, progress=False)
    b = train(emb.hand, tmp_path / "b.safetensors", settings, progress=False)
    assert a.val_loss == b.val_loss  # seeded
    assert a.train_loss[-1] < 0.5 * a.train_loss[0]
    assert a.loss_png.is_file() and a.loss_png.stat().st_size > 1000
    net = LearnedRetargeter(emb.hand, a.weights)
    assert net(held_out(0.0)).shape == (20, 6)
    with pytest.raises(CheckpointError, match="for hand 'brainco_revo2', not 'inspire_rh56'"):
        LearnedRetargeter(make("inspire_rh56").hand, a.weights)
    (tmp_path / "bad.safetensors").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a safetensors file"):
        LearnedRetargeter(emb.hand, tmp_path / "bad.safetensors")
    with pytest.raises(CheckpointError, match="tcidm train retargeter --hand brainco_revo2"):
        LearnedRetargeter(emb.hand, tmp_path / "missing.safetensors")
    from safetensors import safe_open
    from safetensors.numpy import save_file

    with safe_open(str(a.weights), framework="np") as f:  # weights of the 63-feature input
        state, meta = {k: f.get_tensor(k) for k in f.keys()}, f.metadata()  # noqa: SIM118
    save_file(state, str(tmp_path / "old.safetensors"), metadata=meta | {"features": "63"})
    with pytest.raises(CheckpointError, match="63 input features, this retargeter 15"):
        LearnedRetargeter(emb.hand, tmp_path / "old.safetensors")


def test_cli_rejects_a_non_hand_embodiment_for_training(capsys: pytest.CaptureFixture[str]) -> None:
    from tcidm_core.cli import main

    assert main(["train", "retargeter", "--hand", "franka_2f85"]) == 2
    err = capsys.readouterr().err
    assert "franka_2f85" in err and "valid: ['brainco_revo2', 'inspire_rh56']" in err
