"""Collision check of emitted JointPlans: the table, self-collision, the scene seen in frame 0."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from depth_render import CAMERA, render_depth0, write_bundle

from tcidm_core.cli import main
from tcidm_core.collision.check import check_joint_plan
from tcidm_core.collision.frame0 import frame0_scene
from tcidm_core.collision.settings import CollisionSettings
from tcidm_core.demos.pick_place import CUBE_HALF_M, PickPlaceTask, pick_place_plan
from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.registry import load_registry
from tcidm_core.sim.scene import Box
from tcidm_core.tool_plan import ToolPlan

R_TOP_DOWN = np.diag([1.0, -1.0, -1.0])
STROKE_M = 0.085
FINGERS_ON_TABLE = {("gripper/left_finger", "table"), ("gripper/right_finger", "table")}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def straight_plan(start_m: list[float], end_m: list[float], n: int = 31) -> ToolPlan:
    """A top-down TCP moving in a straight line at 30 Hz, gripper open."""
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, :3, :3] = R_TOP_DOWN
    s = np.linspace(0.0, 1.0, n)[:, None]
    poses[:, :3, 3] = (1 - s) * np.array(start_m) + s * np.array(end_m)
    gripper = GripperState.from_metres(np.full(n, STROKE_M), STROKE_M)
    return ToolPlan.single("gripper", np.arange(n) / 30.0, poses, gripper, fps=30.0)


def joint_path(embodiment: Embodiment, q_end: np.ndarray, n: int = 21) -> JointPlan:
    s = np.linspace(0.0, 1.0, n)[:, None]
    q = (1 - s) * embodiment.home_q + s * q_end
    return JointPlan(
        times=np.arange(n) / 30.0,
        q=q,
        joint_names=embodiment.joint_names,
        ctrl=q,
        actuator_names=embodiment.arm_actuator_names,
        ik_pos_err_m=np.zeros(n),
        ik_rot_err_rad=np.zeros(n),
        reachable=np.ones(n, dtype=bool),
    )


def all_pairs(report) -> set[tuple[str, str]]:  # type: ignore[no-untyped-def]
    return {pair for c in report.collisions for pair in c.pairs}


def test_a_plan_into_the_table_is_flagged_with_the_fingers_and_the_table(
    franka: Embodiment,
) -> None:
    jp = franka.solve(straight_plan([0.5, 0.0, 0.2], [0.5, 0.0, -0.02]))
    assert jp.reachable.all()
    report = check_joint_plan(franka, jp)
    assert all_pairs(report) == FINGERS_ON_TABLE
    hits = report.colliding_waypoints
    assert hits == list(range(hits[0], 31)) and hits[0] > 20  # from the touch down to the end
    depths = [c.penetration_m for c in report.collisions]
    assert depths == sorted(depths) and 0.02 < depths[-1] < 0.035  # the last: ~27 mm deep


def test_a_self_collision_is_flagged_with_the_hand_and_the_shoulder(franka: Embodiment) -> None:
    folded = np.array([-0.29, 1.04, -1.56, -2.92, -0.55, 0.73, -2.37])  # gripper folded onto link1
    report = check_joint_plan(franka, joint_path(franka, folded))
    pairs = all_pairs(report)
    assert ("gripper/base", "panda_link1") in pairs
    assert all("panda_link1" in pair for pair in pairs), pairs
    assert report.colliding_waypoints[-1] == 20 and 0 not in report.colliding_waypoints


def test_the_demo_plan_collides_with_nothing_but_the_grasped_cube(franka: Embodiment) -> None:
    task = PickPlaceTask()
    plan = pick_place_plan(franka, task)
    jp = franka.solve(plan)
    cube = Box("cube", (CUBE_HALF_M,) * 3, (*task.cube_xy, CUBE_HALF_M), yaw_rad=task.cube_yaw_rad)
    depth0 = render_depth0(franka, jp.q[0], [cube], CAMERA)
    settings = CollisionSettings()
    scene = frame0_scene(franka, jp.q[0], depth0, CAMERA, plan, settings)
    assert scene.stats["robot_voxels"] > 100  # the arm seen at q0 is not an obstacle
    assert scene.stats["grasped_voxels"] > 4 and len(scene.grasped) > 0
    assert scene.stats["obstacle_voxels"] == 0
    np.testing.assert_allclose(scene.stats["grasp_points_m"], [[0.5, -0.15, CUBE_HALF_M]])
    report = check_joint_plan(franka, jp, scene, settings)
    assert report.collisions == ()
    assert check_joint_plan(franka, jp).collisions == ()  # self and table alone
    # Without the robot's own silhouette removed, the arm at q0 would collide with itself.
    unmasked = frame0_scene(franka, None, depth0, CAMERA, plan, settings)
    assert 0 in check_joint_plan(franka, jp, unmasked, settings).colliding_waypoints


def test_a_box_seen_in_frame_0_is_flagged_on_a_plan_through_it(
    franka: Embodiment, tmp_path: Path
) -> None:
    box = Box("box", (0.04, 0.04, 0.06), (0.45, 0.0, 0.06))
    plan = straight_plan([0.45, -0.25, 0.1], [0.45, 0.25, 0.1])
    jp = franka.solve(plan)
    settings = CollisionSettings()
    reports = {}
    for name, boxes in (("box", [box]), ("empty", [])):
        bundle = load_bundle(write_bundle(tmp_path / name, franka, boxes))
        scene = frame0_scene(franka, bundle.q0, bundle.depth0_m, bundle.camera, plan, settings)
        reports[name] = check_joint_plan(franka, jp, scene, settings)
    assert reports["empty"].collisions == ()
    hits = reports["box"].colliding_waypoints
    assert hits and min(hits) > 3 and max(hits) < 27  # where the gripper crosses y = 0 +- 8 cm
    pairs = all_pairs(reports["box"])
    assert {a for a, _ in pairs} == {"frame0_scene"}
    assert {b for _, b in pairs} <= {
        f"gripper/{s}_{p}" for s in ("left", "right") for p in ("driver", "finger")
    }


def test_run_flags_collisions_in_the_report_and_fails_on_request(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = straight_plan([0.5, 0.0, 0.2], [0.5, 0.0, -0.02]).save(tmp_path / "plan.json")
    args = ["run", str(plan), "--embodiment", "franka_2f85"]
    assert main([*args, "--out", str(tmp_path / "flagged")]) == 0
    report = json.loads((tmp_path / "flagged" / "report.json").read_text())
    hits = report["collisions"]["colliding_waypoints"]
    assert hits and {tuple(p) for h in hits for p in h["pairs"]} == FINGERS_ON_TABLE
    assert "colliding waypoint(s)" in capsys.readouterr().out

    assert main([*args, "--out", str(tmp_path / "failed"), "--fail-on-collision"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "gripper/left_finger / table" in err, err
    assert not (tmp_path / "failed").exists()
    assert main([*args, "--out", str(tmp_path / "cfg"), "--set", "collision.fail=true"]) == 2
    assert main([*args, "--out", str(tmp_path / "off"), "--set", "collision.check=false"]) == 0
    assert json.loads((tmp_path / "off" / "report.json").read_text())["collisions"] is None


@pytest.mark.parametrize(
    "override, message",
    [
        ("collision.voxel_m=0", r"\[collision\]\.voxel_m: expected > 0 m, got 0"),
        ("collision.voxel=0.01", r"\[collision\]: unknown key\(s\) \['voxel'\]"),
        ("collision.fail=1", r"\[collision\]\.fail: expected true or false, got 1"),
        (
            "collision.robot_margin_m=-0.1",
            r"robot_margin_m: expected a finite number >= 0, got -0.1",
        ),
    ],
)
def test_bad_collision_settings_are_refused(override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_registry().create("franka_2f85", overrides=[override])
