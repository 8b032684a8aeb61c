"""The main job end to end: plan video -> perception -> IK -> MuJoCo -> the cube on its target."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest

from tcidm_core.demos.pick_place_video import run_pick_place_from_video
from tcidm_core.registry import load_registry


@pytest.mark.parametrize(
    "seed, width, height",
    [
        (0, 480, 360),
        # Seed 1 sees the 2F-85 edge-on at the release: the learned head alone never sees it open
        # (the cube is carried off); the fused head takes the release from depth.
        pytest.param(1, 640, 480, marks=pytest.mark.slow),
    ],
)
def test_pick_and_place_from_the_plan_video_succeeds_in_simulation(
    tmp_path: Path, seed: int, width: int, height: int
) -> None:
    registry = load_registry()
    small_video = ["sim.video_width=240", "sim.video_height=180"]
    franka = registry.create("franka_2f85", overrides=small_video)
    outcome, report = run_pick_place_from_video(
        franka, registry, tmp_path, seed=seed, width=width, height=height, video=True
    )
    assert outcome.lifted_m > 0.08, outcome.report()
    assert outcome.final_error_m < 0.02, outcome.report()
    assert (
        report["perception"]["tools"]["gripper"]["valid_frames"]
        > 0.9 * outcome.joint_plan.n_waypoints
    )
    assert report["perception"]["effector_heads"]["gripper"]["source"] == "fused"
    collisions = report["collisions"]  # the frame-0 scene: only the grasped cube is touched
    assert collisions["colliding_waypoints"] == [] and collisions["grasp_contact_waypoints"]
    for name in ("tool_plan.json", "joint_plan.npz", "overlay.mp4", "bundle/meta.json"):
        assert (tmp_path / name).is_file(), name
    side = cv2.VideoCapture(str(tmp_path / "side_by_side.mp4"))
    frames = int(side.get(cv2.CAP_PROP_FRAME_COUNT))
    size = (int(side.get(cv2.CAP_PROP_FRAME_WIDTH)), int(side.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    side.release()
    assert frames == outcome.joint_plan.n_waypoints
    assert size == (width + width, height)  # plan | execution scaled to the plan's height
