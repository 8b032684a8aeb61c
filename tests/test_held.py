"""Held or empty from co-motion: what is between the fingers moves with the tool, or stays."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.demos.pick_place import run_pick_place
from tcidm_core.effector import GripperState
from tcidm_core.errors import ConfigError
from tcidm_core.heads.aperture import estimate_aperture
from tcidm_core.heads.config import GripperHeadConfig
from tcidm_core.heads.held import (
    GapBox,
    HeldEvidence,
    Motion,
    apply_held,
    carry,
    held_evidence,
    motions,
)
from tcidm_core.heads.metrics import events
from tcidm_core.heads.timing import align_to_rest, rest_mask
from tcidm_core.perception.bundle import PlanBundle, load_bundle
from tcidm_core.perception.solve.tool_model import ToolModel
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, plan_scene, render_bundle
from tcidm_core.tool_plan import ToolPlan

OPTIONS = RenderOptions(seed=12, width=320, height=240, scene="randomized", gt_masks=False)
LEVEL = 0.775
"""The 2F-85's command level (mid-way between close_below and open_above)."""


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> tuple[PlanBundle, GroundTruth]:
    franka = load_registry().create("franka_2f85")
    folder = render_bundle(franka, tmp_path_factory.mktemp("held") / "bundle", OPTIONS)
    return load_bundle(folder), GroundTruth.load(folder / "ground_truth.npz")


def _evidence(bundle: PlanBundle, T: np.ndarray) -> tuple[HeldEvidence, np.ndarray]:
    franka = load_registry().create("franka_2f85")
    open_tool = ToolModel(franka, "gripper", 0.085)
    rest = rest_mask(T, bundle.fps)
    evidence = held_evidence(
        bundle.frames,
        bundle.camera,
        T,
        bundle.fps,
        GapBox.for_stroke(0.085),
        lambda pose: open_tool.mask(bundle.camera, pose),
        bundle.depth0_m,
        rest,
    )
    return evidence, rest


def test_the_carried_cube_moves_with_the_tool_and_the_scene_behind_an_open_gripper_stays(
    scene: tuple[PlanBundle, GroundTruth],
) -> None:
    bundle, truth = scene
    evidence, rest = _evidence(bundle, truth.T_base_tcp)
    closed = truth.aperture < LEVEL
    scored = np.isfinite(evidence.score)
    # Most moving frames of each grip state are compared, and the comparisons say the truth.
    assert scored[closed & ~rest].mean() > 0.3 and scored[~closed & ~rest].mean() > 0.3
    assert np.mean(evidence.score[scored & closed] > 0.3) > 0.95
    assert np.mean(evidence.score[scored & ~closed] < -0.3) > 0.95
    judged = motions(rest, evidence)
    states = {m.state for m in judged}
    assert {"held", "empty"} <= states
    for m in judged:
        middle = (m.start + m.end) // 2
        if m.state != "unknown":
            assert (m.state == "held") == bool(closed[middle]), m


def test_a_late_close_and_an_early_open_are_corrected_and_the_cube_is_placed(
    scene: tuple[PlanBundle, GroundTruth],
) -> None:
    bundle, truth = scene
    franka = load_registry().create("franka_2f85")
    true_events = events(truth.aperture, LEVEL)
    assert [e.kind for e in true_events] == ["close", "open"]
    close, release = true_events[0].frame, true_events[1].frame
    # A head that reads the close 45 frames (1.5 s) late and the release 60 frames early: the
    # timing by rests alone (1 s) cannot fix either.
    misread = truth.aperture.copy()
    misread[close : close + 45] = misread[close - 5]
    misread[release - 60 : release] = misread[-1]
    evidence, rest = _evidence(bundle, truth.T_base_tcp)
    corrected, judged = apply_held(misread, motions(rest, evidence))
    assert sum(m.changed for m in judged) > 0
    timed, _ = align_to_rest(corrected, truth.T_base_tcp, bundle.fps, 1.0)
    found = events(timed, LEVEL)
    assert [e.kind for e in found] == ["close", "open"]
    for event, true_frame in zip(found, (close, release), strict=True):
        # In the rest where the truth changes (the tool waits there while the fingers move).
        lo, hi = sorted((event.frame, true_frame))
        assert rest[lo : hi + 1].all() or hi - lo <= 3, (event, true_frame)

    task = plan_scene(franka, OPTIONS)
    plan = ToolPlan.single("gripper", bundle.times, truth.T_base_tcp)

    def placed(aperture: np.ndarray) -> bool:
        track = replace(plan.tools[0], effector=GripperState.from_metres(aperture * 0.085, 0.085))
        outcome = run_pick_place(
            franka,
            task.variation.task,
            plan=replace(plan, tools=(track,)),
            q0=bundle.q0,
            obstacles=task.variation.distractors,
        )
        return bool(outcome.success)

    untimed, _ = align_to_rest(misread, truth.T_base_tcp, bundle.fps, 1.0)
    assert not placed(untimed)
    assert placed(timed)


def test_held_and_empty_motions_take_the_heads_own_levels() -> None:
    a = np.array([1.0] * 10 + [0.6] * 5 + [0.95] * 10 + [0.6] * 5 + [0.5] * 5 + [1.0] * 5)
    judged = [
        Motion(0, 10, "empty", 5),
        Motion(10, 25, "held", 8),
        Motion(25, 35, "unknown", 0),
        Motion(35, 40, "empty", 5),
    ]
    out, changed = apply_held(a, judged)
    assert np.allclose(out[15:25], 0.6)  # read open while held: the held level read elsewhere
    assert np.allclose(out[25:35], a[25:35])  # unknown: untouched
    assert [m.changed for m in changed] == [0, 10, 0, 0]
    # Without enough closed readings anywhere, the held level is half the stroke.
    out, _ = apply_held(np.ones(20), [Motion(0, 20, "held", 9)])
    assert np.allclose(out, 0.5)
    out, _ = apply_held(np.zeros(20), [Motion(0, 20, "empty", 9)])
    assert np.allclose(out, 1.0)


def test_a_held_judgement_carries_on_until_the_head_reads_the_release() -> None:
    # The head reads a carried cube as open (0.95) throughout, as behind an occluder bar; the
    # co-motion evidence judged only the lift held. The unjudged transport after it is held too
    # (the head reads no change), the retreat after the head reads the release is not.
    a = np.array([1.0] * 10 + [0.95] * 10 + [0.93] * 20 + [0.6] * 10 + [1.0] * 10)
    judged = [
        Motion(0, 10, "empty", 5),
        Motion(10, 20, "held", 8),
        Motion(20, 40, "unknown", 0),
        Motion(40, 50, "unknown", 0),
        Motion(50, 60, "unknown", 0),
    ]
    carried = carry(a, judged)
    assert [m.state for m in carried] == ["empty", "held", "held", "held", "unknown"]
    assert [m.carried for m in carried] == [False, False, True, True, False]
    out, _ = apply_held(a, carried)
    assert np.allclose(out[10:40], 0.6)  # the held level the head read at 40-50
    assert np.allclose(out[50:], 1.0)
    # Never carried backwards, nor an empty judgement (the head's grasp misread stays its own).
    back = carry(a[::-1].copy(), [Motion(0, 10, "unknown", 0), Motion(10, 20, "held", 8)])
    assert back[0].state == "unknown"
    assert carry(a, [Motion(0, 10, "empty", 5), Motion(10, 60, "unknown", 0)])[1].state == "unknown"


def test_the_gripper_head_reports_what_it_judged(scene: tuple[PlanBundle, GroundTruth]) -> None:
    bundle, truth = scene
    franka = load_registry().create("franka_2f85", overrides=["effector.source=learned"])
    assert franka.config.gripper_head.held_check  # the plugin turns it on
    n = bundle.n_frames
    state, info, _ = estimate_aperture(
        bundle, franka, "gripper", truth.T_base_tcp, np.zeros(n), depth_per_frame=False
    )
    assert state.aperture.shape == (n,)
    judged = info["held"]["motions"]
    assert {"held", "empty"} <= {m["state"] for m in judged}
    assert info["held_check"] is True


def test_held_check_must_be_a_boolean(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"\[effector\]\.held_check: expected true or false"):
        GripperHeadConfig.from_table({"held_check": "yes"})
    assert GripperHeadConfig.from_table({}).held_check is False


def test_a_moving_camera_skips_the_check_with_a_warning(
    scene: tuple[PlanBundle, GroundTruth],
) -> None:
    bundle, truth = scene
    poses = np.repeat(bundle.camera.T_base_camera[None], bundle.n_frames, axis=0)
    poses[:, 0, 3] += np.linspace(0.0, 0.05, bundle.n_frames)  # 5 cm along the plan
    moving = replace(bundle, camera_poses=poses)
    franka = load_registry().create("franka_2f85", overrides=["effector.source=learned"])
    n = bundle.n_frames
    _, info, warnings = estimate_aperture(
        moving, franka, "gripper", truth.T_base_tcp, np.zeros(n), depth_per_frame=False
    )
    assert "held" not in info
    assert any("held_check skipped: the bundle's camera_poses move" in w for w in warnings)


def test_a_pause_between_two_held_motions_stays_closed() -> None:
    # The head reads the carried cube open everywhere but at 20-30; the pause 30-35 between two
    # motions judged held is not a release.
    a = np.array([0.95] * 20 + [0.6] * 10 + [0.95] * 5 + [0.95] * 15)
    judged = [Motion(0, 30, "held", 9), Motion(35, 50, "held", 9)]
    out, changed = apply_held(a, judged)
    assert np.allclose(out, 0.6)
    assert [m.changed for m in changed] == [20, 20]
    out, _ = apply_held(a, [Motion(0, 30, "held", 9), Motion(35, 50, "empty", 9)])
    assert np.allclose(out[30:35], 0.95)  # before an empty motion the pause keeps its reading
