"""Static occluders in front of the robot at frame 0: the arm fit reads them as occluders (its
lines and the tool's tracks stop there), not as the robot's own unknown background."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tcidm_core.bench.perception import pose_errors
from tcidm_core.perception.bundle import PlanBundle, load_bundle
from tcidm_core.perception.pipeline import PerceptionSettings, perceive
from tcidm_core.perception.solve.arm_fit import ArmJointFit
from tcidm_core.perception.solve.tool_model import articulated_models
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle

SEED = 10950117
"""A randomized scene with an occluder bar across the gripper at frame 0 (a development scene
of the randomized perception suite since 2026-12-24: 7.9 deg mean with frame-0 depth)."""


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[PlanBundle, GroundTruth]:
    """The suite's frame-0 depth scene 10950117 as the suite rendered it (frame-0 depth only)."""
    options = RenderOptions(
        seed=SEED,
        width=640,
        height=480,
        start_s=2.73,
        duration_s=2.5,
        scene="randomized",
        gt_masks=False,
    )
    franka = load_registry().create("franka_2f85")
    folder = render_bundle(franka, tmp_path_factory.mktemp("bar") / "bundle", options)
    return load_bundle(folder), GroundTruth.load(folder / "ground_truth.npz")


def test_the_bar_in_front_of_the_gripper_is_a_known_occluder(
    clip: tuple[PlanBundle, GroundTruth],
) -> None:
    bundle, _ = clip
    franka = load_registry().create("franka_2f85")
    models = articulated_models(franka, "gripper")
    assert bundle.q0 is not None
    fit = ArmJointFit(
        franka,
        "gripper",
        models,
        bundle.camera,
        bundle.q0,
        len(models) - 1,
        bundle.frames[0],
        bundle.depth0_m,
    )
    robot = fit._full_mask()
    front = fit._in_front(bundle.depth0_m, robot, fit.options.occluder_m)
    assert front.sum() > 500  # the bar hides a strip of the gripper
    # ... and is kept as the static scene there (but for a 4 px band along the seen robot)
    core = front & ~cv2.dilate((robot & ~front).astype(np.uint8), np.ones((11, 11))).astype(bool)
    assert core.sum() > 100
    assert np.all(fit.static_depth_m[core] > 0)
    assert np.all(fit.static_depth_m[robot & ~front] == 0)  # the seen robot: unknown behind


def test_tracks_do_not_stick_to_the_bar_with_frame0_depth(
    clip: tuple[PlanBundle, GroundTruth],
) -> None:
    bundle, truth = clip
    franka = load_registry().create("franka_2f85")
    result = perceive(bundle, franka, PerceptionSettings())
    dp, dr = pose_errors(result.plan.tools[0].T_base_tcp, truth.T_base_tcp)
    # 7.9 deg / 0.46 cm mean when the bar's pixels were the robot's unknown background (the
    # tracks seeded on the bar held still while the gripper descended); 1.5 deg / 0.11 cm now.
    assert dr.mean() < 3.0, dr.round(1)
    assert dp.mean() < 0.3, dp.round(2)
