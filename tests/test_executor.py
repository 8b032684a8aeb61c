"""Executors: the `tcidm_register_executors` hook, the MuJoCo dry-run executor at 1 kHz and its
refusals on seeded violations, `tcidm dry-run`, and an out-of-tree executor plugin."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from demo_plans import DEMOS

from tcidm_core.cli import main
from tcidm_core.embodiment import Embodiment
from tcidm_core.execute.base import Executor, ExecutorOptions
from tcidm_core.execute.mujoco_executor import MujocoExecutor
from tcidm_core.joint_plan import JointPlan
from tcidm_core.registry import load_registry
from tcidm_core.tool_plan import ToolPlan


@pytest.fixture(scope="module")
def franka() -> tuple[Embodiment, JointPlan]:
    """The scripted pick-and-place of `tcidm demo --scripted`."""
    return DEMOS["pick_place_scripted"](load_registry())


def test_the_mujoco_executor_is_registered_through_the_hook() -> None:
    registry = load_registry()
    record = next(p for p in registry.plugins if p.name == "mujoco_executor")
    assert record.error is None and record.registered == ["executor:mujoco"]
    robot = registry.create("franka_mallet")
    executor = registry.executor("mujoco").factory(robot, ExecutorOptions())
    assert isinstance(executor, Executor) and executor.simulated


def test_the_demo_plan_runs_at_1khz_in_mujoco_with_no_refusal(
    franka: tuple[Embodiment, JointPlan],
) -> None:
    robot, plan = franka
    execution = MujocoExecutor(robot).execute(plan)
    assert execution.refusals == [], [str(r) for r in execution.refusals]
    m = execution.metrics
    assert m["commands"]["rate_hz"] == 1000.0 and m["physics_steps_per_command"] == 1
    assert m["commands"]["samples"] > 10_000
    assert all(r <= 1.0 for r in m["limit_ratios"].values()), m["limit_ratios"]
    assert m["tcp_tracking_mm"]["max"] < 10.0


def test_linear_commands_between_waypoints_are_refused_for_acceleration_and_jerk(
    franka: tuple[Embodiment, JointPlan],
) -> None:
    robot, plan = franka
    refusals = MujocoExecutor(robot, ExecutorOptions(interpolation="linear")).check(plan)
    kinds = {r.kind for r in refusals}
    assert kinds == {"acceleration", "jerk"}, [str(r) for r in refusals]
    worst = max((r for r in refusals if r.kind == "jerk"), key=lambda r: r.value / r.limit)
    assert worst.value / worst.limit > 10.0 and worst.joint.startswith("panda_joint")
    assert MujocoExecutor(robot).check(plan) == []  # the same plan, streamed by ruckig


def test_a_waypoint_outside_the_joint_range_is_refused(
    franka: tuple[Embodiment, JointPlan],
) -> None:
    robot, plan = franka
    q = plan.q.copy()
    q[120:125, 3] = robot.limits.upper[3] + 0.05
    execution = MujocoExecutor(robot).execute(replace(plan, q=q))
    assert [(r.kind, r.joint, r.count) for r in execution.refusals] == [
        ("position", "panda_joint4", 5)
    ]
    assert "waypoint 120: panda_joint4" in execution.refusals[0].message


def test_a_plan_through_the_table_is_refused_for_the_contact_and_the_tracking_error() -> None:
    robot = load_registry().create("franka_2f85")
    T = robot.fk(robot.home_q)["gripper"]
    times = np.arange(75) / 30.0
    poses = np.repeat(T[None], times.size, axis=0)
    poses[:, 2, 3] = np.interp(times, [0.0, 2.0], [T[2, 3], -0.04])  # 4 cm into the table top
    plan = robot.solve(ToolPlan.single("gripper", times, poses))
    assert plan.unreachable_waypoints.size == 0  # the IK knows no table
    execution = MujocoExecutor(robot).execute(plan)
    kinds = [r.kind for r in execution.refusals]
    assert "collision" in kinds and "tracking" in kinds, [str(r) for r in execution.refusals]
    hit = next(r for r in execution.refusals if r.kind == "collision")
    assert "table" in hit.joint and hit.value > hit.limit  # deeper than [collision].tolerance_m
    assert not {"velocity", "acceleration", "jerk"} & set(kinds)


def test_dry_run_exits_0_when_accepted_1_when_refused_2_on_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot, plan = DEMOS["xylophone_yellow"](load_registry())
    path = str(plan.save(tmp_path / "joint_plan.npz"))
    base = ["dry-run", path, "--embodiment", robot.name]
    assert main([*base, "--json", str(tmp_path / "ok.json")]) == 0
    out = capsys.readouterr().out
    assert "result accepted" in out and "TCP tracking" in out and "REFUSED" not in out
    assert json.loads((tmp_path / "ok.json").read_text())["accepted"] is True
    assert main([*base, "--interpolation", "linear", "--json", str(tmp_path / "bad.json")]) == 1
    out = capsys.readouterr().out
    assert "REFUSED jerk:" in out and "refusal(s): exit 1" in out
    report = json.loads((tmp_path / "bad.json").read_text())
    assert not report["accepted"] and {r["kind"] for r in report["refusals"]} >= {"jerk"}
    for extra, expected in (
        (["--executor", "franky"], "--executor: 'franky' is not an executor; valid: ['mujoco']"),
        (["--rate", "0"], "--rate: '0' Hz is not valid"),
        (["--interpolation", "cubic"], "--interpolation: 'cubic' is not valid; valid: ['ruckig'"),
        (["--tracking-mm", "-1"], "--tracking-mm: expected a number > 0"),
    ):
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and expected in err, err


FAKE_EXECUTOR = '''
"""An out-of-tree executor for a real arm: `check` compares the robot's state with the plan."""
from pathlib import Path

import numpy as np

from tcidm_core.execute.base import Refusal
from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import ComponentEntry


class FakeArm:
    name = "fake_arm"
    simulated = False

    def __init__(self, embodiment, options):
        self.state = embodiment.home_q  # what the robot would report
        self.rate_hz = options.rate_hz

    def check(self, plan):
        gap = float(np.max(np.abs(plan.q[0] - self.state)))
        if gap > 0.01:
            return [Refusal("start", f"the robot is {gap:.3f} rad from the first waypoint")]
        return []

    def execute(self, plan):
        Path(__file__ + ".moved").touch()
        raise AssertionError("a dry run must not move the robot")


@hookimpl
def tcidm_register_executors(register):
    register(ComponentEntry("fake_arm", FakeArm, "a real arm, pretend"))
'''


def test_an_out_of_tree_executor_plugin_is_found_and_only_checked_in_a_dry_run(
    tmp_path: Path,
) -> None:
    site = tmp_path / "site"
    info = site / "fake_arm-0.0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-arm\nVersion: 0.0.1\n")
    (info / "entry_points.txt").write_text("[tcidm]\nfake_arm = fake_arm_plugin\n")
    module = site / "fake_arm_plugin.py"
    module.write_text(FAKE_EXECUTOR)
    robot, plan = DEMOS["hand_ball_inspire"](load_registry())
    path = plan.save(tmp_path / "joint_plan.npz")
    env = {k: v for k, v in os.environ.items() if not k.startswith("TCIDM_")}
    env["PYTHONPATH"] = str(site)
    args = [sys.executable, "-m", "tcidm_core.cli", "dry-run", str(path)]
    args += ["--embodiment", robot.name, "--executor", "fake_arm"]
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert "REFUSED start: the robot is" in proc.stdout
    assert not Path(str(module) + ".moved").exists()
