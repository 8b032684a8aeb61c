"""`tcidm dry-run --bundle`: the obstacles of a bundle's frame-0 depth join the executor's scene,
contacts with them are refused as `collision`; the object to be grasped (from the ToolPlan's
gripper closings) is left out; bad `--tool-plan` input is one line, exit code 2."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from depth_render import write_bundle

from tcidm_core.cli import main
from tcidm_core.collision.bundle_scene import bundle_scene
from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.execute.base import ExecutorOptions
from tcidm_core.execute.mujoco_executor import MujocoExecutor
from tcidm_core.registry import load_registry
from tcidm_core.sim.scene import Box
from tcidm_core.tool_plan import ToolPlan

R_TOP_DOWN = np.diag([1.0, -1.0, -1.0])
STROKE_M = 0.085
FINGERS = {f"gripper/{s}_{p}" for s in ("left", "right") for p in ("driver", "finger", "pad")}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def top_down(xyz: np.ndarray, aperture_m: np.ndarray) -> ToolPlan:
    """A top-down TCP through `xyz` (N, 3; base frame, m) at 30 Hz, the 2F-85 at `aperture_m`."""
    poses = np.repeat(np.eye(4)[None], xyz.shape[0], axis=0)
    poses[:, :3, :3], poses[:, :3, 3] = R_TOP_DOWN, xyz
    gripper = GripperState.from_metres(aperture_m, STROKE_M)
    return ToolPlan.single("gripper", np.arange(xyz.shape[0]) / 30.0, poses, gripper, fps=30.0)


def across(n: int = 31) -> ToolPlan:
    """The TCP 10 cm above the table from y = -25 cm to +25 cm at x = 45 cm, gripper open."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    xyz = (1 - s) * np.array([0.45, -0.25, 0.1]) + s * np.array([0.45, 0.25, 0.1])
    return top_down(xyz, np.full(n, STROKE_M))


def pick(n: int = 61, close: bool = True) -> ToolPlan:
    """Down at (0.5, 0) to z = 3 cm, 2.8 cm off `CUBE`'s centre (a pad lands on its top); close
    on it (or stay open); up."""
    t = np.arange(n)
    z = np.interp(t, [0, 30, 45, 60], [0.2, 0.03, 0.03, 0.15])
    xyz = np.column_stack([np.full(n, 0.5), np.zeros(n), z])
    shut = np.interp(t, [0, 33, 42, 60], [STROKE_M, STROKE_M, 0.05, 0.05])
    return top_down(xyz, shut if close else np.full(n, STROKE_M))


BOX = Box("box", (0.04, 0.04, 0.06), (0.45, 0.0, 0.06))  # in the path of `across`
CUBE = Box("cube", (0.025, 0.025, 0.025), (0.5, -0.028, 0.025))  # what `pick` grasps


def test_the_executor_refuses_contacts_with_the_frame0_obstacles_of_a_bundle(
    franka: Embodiment, tmp_path: Path
) -> None:
    plan = across()
    jp = franka.solve(plan)
    registry = load_registry()
    refusals = {}
    for name, boxes in (("box", [BOX]), ("empty", [])):
        scene = bundle_scene(registry, franka, write_bundle(tmp_path / name, franka, boxes), jp)
        assert scene.stats["robot_voxels"] > 100  # the arm seen at q0 is no obstacle
        options = ExecutorOptions(obstacles=scene.obstacles)
        refusals[name] = MujocoExecutor(franka, options).execute(jp).refusals
    assert MujocoExecutor(franka).execute(jp).refusals == []  # the table alone
    assert refusals["empty"] == []
    hits = [r for r in refusals["box"] if r.kind == "collision"]
    assert hits, [str(r) for r in refusals["box"]]
    for r in hits:
        scene_body, finger = r.joint.split(" / ")
        assert scene_body == "frame0_scene" and finger in FINGERS, r.joint
        assert r.value > r.limit and 0.2 < r.time_s < 0.8  # the fingers reach y = -4 cm at ~0.4 s


def dry_run(plan_dir: Path, *extra: str) -> list[str]:
    return ["dry-run", str(plan_dir / "joint_plan.npz"), "--embodiment", "franka_2f85", *extra]


def test_dry_run_with_a_bundle_refuses_the_box_in_the_arms_path(
    franka: Embodiment, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    jp = franka.solve(across())
    (tmp_path / "plan").mkdir()
    jp.save(tmp_path / "plan" / "joint_plan.npz")
    bundle = str(write_bundle(tmp_path / "bundle", franka, [BOX]))
    out_json = tmp_path / "dry.json"
    assert main(dry_run(tmp_path / "plan", "--bundle", bundle, "--json", str(out_json))) == 1
    out = capsys.readouterr().out
    assert "  scene  frame 0 of" in out and "REFUSED collision: frame0_scene / gripper/" in out
    report = json.loads(out_json.read_text())
    assert not report["accepted"] and report["scene"]["obstacle_voxels"] > 10
    assert any(r["kind"] == "collision" for r in report["refusals"])
    assert main(dry_run(tmp_path / "plan")) == 0  # without --bundle: the table alone
    assert "result accepted" in capsys.readouterr().out


def test_the_tool_plan_beside_the_joint_plan_leaves_the_grasped_cube_out(
    franka: Embodiment, tmp_path: Path
) -> None:
    bundle = str(write_bundle(tmp_path / "bundle", franka, [CUBE]))
    grasp, open_ = pick(), pick(close=False)
    (tmp_path / "plan").mkdir()
    franka.solve(grasp).save(tmp_path / "plan" / "joint_plan.npz")
    open_path = str(open_.save(tmp_path / "open.json"))
    report = tmp_path / "dry.json"

    def run(*extra: str) -> tuple[int, dict[str, Any]]:
        rc = main(dry_run(tmp_path / "plan", "--bundle", bundle, "--json", str(report), *extra))
        return rc, json.loads(report.read_text())

    rc, alone = run()  # no ToolPlan: the cube is an obstacle, a pad lands on it
    assert rc == 1 and alone["scene"]["grasped_voxels"] == 0, alone["scene"]
    assert alone["scene"]["obstacle_voxels"] > 10 and alone["refusals"]
    grasp.save(tmp_path / "plan" / "tool_plan.json")  # as `tcidm run` writes it
    rc, beside = run()
    assert rc == 0 and beside["accepted"], beside["refusals"]
    assert beside["scene"]["grasped_voxels"] > 10 and beside["scene"]["obstacle_voxels"] <= 2
    np.testing.assert_allclose(beside["scene"]["grasp_points_m"], [[0.5, 0.0, 0.03]], atol=1e-3)
    rc, never = run("--tool-plan", open_path)  # a ToolPlan that never closes marks no object
    assert rc == 1 and never["scene"]["grasped_voxels"] == 0


def test_bad_tool_plan_input_is_one_line_and_exit_code_2(
    franka: Embodiment, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "plan").mkdir()
    franka.solve(across()).save(tmp_path / "plan" / "joint_plan.npz")
    bundle = str(write_bundle(tmp_path / "bundle", franka, []))
    short = str(across(n=21).save(tmp_path / "short.json"))
    missing = str(tmp_path / "missing.json")
    for extra, expected in (
        (["--bundle", bundle, "--tool-plan", missing], f"--tool-plan: {missing} not found"),
        (["--tool-plan", short], "--tool-plan: only with --bundle"),
        (["--bundle", bundle, "--tool-plan", short], "21 frames, the joint plan has 31 waypoints"),
        (["--bundle", str(tmp_path / "nope")], "plan bundle folder not found"),
    ):
        assert main(dry_run(tmp_path / "plan", *extra)) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and expected in err, err
