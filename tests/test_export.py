"""`tcidm export`: ROS 2 JointTrajectory YAML and CSV of the 1 kHz stream; bad input refused."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from demo_plans import DEMOS
from test_stream import assert_through_waypoints, assert_within_limits

from tcidm_core.cli import main
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.registry import load_registry


@pytest.fixture(scope="module")
def yellow(tmp_path_factory: pytest.TempPathFactory) -> tuple[Embodiment, JointPlan, Path]:
    """The xylophone demo's yellow-bar plan (dual UR5), saved as joint_plan.npz."""
    robot, plan = DEMOS["xylophone_yellow"](load_registry())
    path = plan.save(tmp_path_factory.mktemp("yellow") / "joint_plan.npz")
    return robot, plan, path


def test_ros2_export_is_a_joint_trajectory_at_1khz_within_the_limits(
    yellow: tuple[Embodiment, JointPlan, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    yaml = pytest.importorskip("yaml")
    robot, plan, path = yellow
    out = tmp_path / "trajectory.yaml"
    args = ["export", str(path), "--embodiment", robot.name, "--format", "ros2", "--out", str(out)]
    assert main([*args, "--rate", "1000"]) == 0
    printed = capsys.readouterr().out
    assert "largest deviation from the piecewise-linear plan" in printed and "mrad" in printed
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's, where built
    msg = yaml.load(out.read_text(), Loader=loader)
    assert set(msg) == {"header", "joint_names", "points"}
    assert msg["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert msg["joint_names"] == list(plan.joint_names)
    points = msg["points"]
    stamps = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"] for p in points]
    assert stamps == [i * 1_000_000 for i in range(len(points))]
    assert all(0 <= p["time_from_start"]["nanosec"] < 10**9 for p in points)
    for key in ("positions", "velocities", "accelerations"):
        assert all(len(p[key]) == len(plan.joint_names) for p in points)
    assert all(p["effort"] == [] for p in points)
    q = np.array([p["positions"] for p in points])
    assert np.array_equal(q[0], plan.q[0]) and np.allclose(q[-1], plan.q[-1])
    assert points[0]["velocities"] == [0.0] * len(plan.joint_names)
    assert_within_limits(q, 1000.0, robot.limits)
    assert_through_waypoints(plan, q, 1000.0, robot.limits)


def test_csv_export_has_time_and_per_joint_columns_at_the_chosen_rate(tmp_path: Path) -> None:
    robot, plan = DEMOS["pick_place_scripted"](load_registry())
    path = plan.save(tmp_path / "joint_plan.npz")
    out = tmp_path / "stream.csv"
    assert main(["export", str(path), "--rate", "500", "--out", str(out)]) == 0  # csv by suffix
    with out.open() as f:
        rows = list(csv.reader(f))
    header = rows[0]
    joints = list(plan.joint_names)
    assert header[: 1 + len(joints)] == ["time_s", *joints]
    assert header[1 + len(joints)] == f"{joints[0]}.velocity"
    assert header[-1].endswith(".ctrl")  # the gripper's command
    table = np.array(rows[1:], dtype=np.float64)
    assert np.allclose(np.diff(table[:, 0]), 1.0 / 500.0)
    q = table[:, 1 : 1 + len(joints)]
    assert_within_limits(q, 500.0, robot.limits)
    grip = table[:, -1]
    assert grip.min() < grip.max()  # the gripper closes and opens again
    assert np.isclose(grip[0], plan.ctrl[0, -1]) and np.isclose(grip[-1], plan.ctrl[-1, -1])


def _error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--format", "json"], "--format: 'json' is not a format; valid: ['ros2', 'csv']"),
        (["--rate", "0"], "--rate: '0' Hz is not valid; expected a number > 0"),
        (["--rate", "-100"], "--rate: '-100' Hz is not valid"),
        (["--rate", "fast"], "--rate: 'fast' Hz is not valid"),
        (["--embodiment", "franka_2f85"], "joint plan has 12 joints"),
        (["--embodiment", "nao"], "unknown embodiment 'nao'; available:"),
    ],
)
def test_bad_options_are_one_line_errors_with_exit_2_and_nothing_written(
    extra: list[str],
    expected: str,
    yellow: tuple[Embodiment, JointPlan, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    robot, _, path = yellow
    out = tmp_path / "out" / "trajectory.yaml"
    args = ["export", str(path), "--embodiment", robot.name, "--out", str(out), *extra]
    assert main(args) == 2
    assert expected in _error(capsys)
    assert not (tmp_path / "out").exists()


def test_a_missing_plan_or_an_unknown_suffix_is_refused(
    yellow: tuple[Embodiment, JointPlan, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot, _, path = yellow
    assert main(["export", str(tmp_path / "none.npz"), "--out", str(tmp_path / "a.yaml")]) == 2
    assert "joint plan file not found" in _error(capsys)
    args = ["export", str(path), "--embodiment", robot.name, "--out", str(tmp_path / "a.txt")]
    assert main(args) == 2
    err = _error(capsys)
    assert "--format: not given" in err and "valid: ['ros2', 'csv']" in err
    assert main([*args[:-1], str(tmp_path)]) == 2  # a folder
    assert "is a folder; expected a file path" in _error(capsys)
    assert list(tmp_path.iterdir()) == []


def test_a_plan_with_unreachable_waypoints_is_refused_unless_allowed(
    yellow: tuple[Embodiment, JointPlan, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot, plan, _ = yellow
    reachable = plan.reachable.copy()
    reachable[[30, 31]] = False
    path = replace(plan, reachable=reachable).save(tmp_path / "joint_plan.npz")
    out = tmp_path / "out.csv"
    args = ["export", str(path), "--embodiment", robot.name, "--out", str(out)]
    assert main(args) == 2
    err = _error(capsys)
    assert "2 of 87 waypoints are unreachable: 30 (" in err and "--allow-unreachable" in err
    assert not out.exists()
    assert main([*args, "--allow-unreachable"]) == 0
    assert "WARNING: 2 unreachable waypoint(s) exported" in capsys.readouterr().err
    assert out.is_file()
