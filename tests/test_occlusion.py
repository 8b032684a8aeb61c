"""Perception under occlusion: a pole in front of the gripper hides about half of it while the
gripper descends and grasps (seed 2 of the perception benchmark, 320x240, 2.5 s)."""

from __future__ import annotations

import numpy as np
import pytest

from tcidm_core.bench.perception import pose_errors
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import perceive
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle

CLIP = {"seed": 2, "width": 320, "height": 240, "start_s": 2.4, "duration_s": 2.5}
EXACT_DEPTH = {"relative_depth": True, "flicker": 0.0, "drift": 0.0, "blur_px": 0.0, "noise": 0.0}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def test_gripper_stays_tracked_behind_an_occluder(
    franka: Embodiment, tmp_path_factory: pytest.TempPathFactory
) -> None:
    options = RenderOptions(
        **CLIP, **EXACT_DEPTH, gripper_texture="textured", occluder=True, gt_masks=True
    )
    folder = render_bundle(franka, tmp_path_factory.mktemp("occlusion") / "bundle", options)
    truth = GroundTruth.load(folder / "ground_truth.npz")
    visible = truth.tool_mask.reshape(truth.n_frames, -1).sum(axis=1)
    assert visible.min() < 0.6 * visible.max(), "the occluder must hide much of the gripper"
    result = perceive(load_bundle(folder), franka)
    dp, dr = pose_errors(result.plan.tool("gripper").T_base_tcp, truth.T_base_tcp)
    # Before occlusion-aware tracking: 0.98 cm mean, 1.6 cm worst on this clip.
    assert dp.mean() < 0.3 and dp.max() < 0.6, (
        f"position error mean {dp.mean():.2f} cm, max {dp.max():.2f} cm"
    )
    assert dr.mean() < 1.0, f"rotation error mean {dr.mean():.2f} deg"
    assert bool(np.all(result.plan.tool("gripper").valid[visible > 0.5 * visible.max()]))
