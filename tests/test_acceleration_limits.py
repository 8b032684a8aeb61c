"""Emitted joint plans respect the robot's published joint limits, checked independently.

The limits are read here from their sources, not from the code under test: ranges and velocities
from example-robot-data's `panda.urdf` (xml.etree), accelerations and jerks from the Franka
Emika Panda datasheet (FCI "Robot and interface specifications"); for the UR5, 180 deg/s (its
datasheet) and 40 rad/s^2 (the largest joint acceleration its controller accepts, ur_rtde). `joint_plan.npz` is
differentiated here by finite differences on its own timestamps.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from tcidm_core import ToolPlan
from tcidm_core.cli import main
from tcidm_core.demos.melody import load_melody
from tcidm_core.demos.xylophone import strike_plan
from tcidm_core.demos.xylophone_chain import head_radius_of, xylophone_of
from tcidm_core.ik.base import ArmLimits
from tcidm_core.ik.retime import retime
from tcidm_core.registry import load_registry
from tcidm_core.urdf import example_robot_data_dir

DATA = Path(__file__).parent / "data"
PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_ACCEL_RAD_S2 = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
PANDA_JERK_RAD_S3 = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
PANDA_VELOCITY_RAD_S = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
PERCEIVED = {  # each with the measured q0 of its bundle in `<name>.q0.json`
    # Perceived by `tcidm demo` (seed 0, 640x480) from its plan video: the demo's own plan.
    "demo_seed0": DATA / "perceived_demo_seed0.tool_plan.json",
    # Perceived from a randomized scene (`tcidm render --scene randomized`, depth error): harder.
    "randomized": DATA / "perceived_randomized.tool_plan.json",
}


def urdf_ranges_and_velocities() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, velocity) of the Panda joints, parsed from the URDF text."""
    path = example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"
    joints = {j.get("name"): j for j in ET.parse(path).getroot().iter("joint")}
    rows = []
    for name in PANDA_JOINTS:
        limit = joints[name].find("limit")
        assert limit is not None, name
        rows.append([float(limit.get(k, "nan")) for k in ("lower", "upper", "velocity")])
    lower, upper, velocity = np.array(rows).T
    return lower, upper, velocity


def rates(q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity per interval, acceleration at interior waypoints, jerk between them."""
    h = np.diff(t)
    v = np.diff(q, axis=0) / h[:, None]
    a = 2.0 * np.diff(v, axis=0) / (h[1:] + h[:-1])[:, None]
    j = np.diff(a, axis=0) / h[1:-1, None]
    return v, a, j


def assert_within_panda_limits(npz: Path) -> dict[str, float]:
    """Assert `npz` is within the Panda's limits; return its worst acceleration ratio before and
    after retiming (on the ToolPlan's times, then on its own)."""
    with np.load(npz) as plan:
        assert tuple(plan["joint_names"].tolist()) == PANDA_JOINTS
        q, t, t_plan = plan["q"], plan["times"], plan["tool_plan_times"]
    lower, upper, velocity = urdf_ranges_and_velocities()
    np.testing.assert_allclose(velocity, PANDA_VELOCITY_RAD_S)  # the URDF is the datasheet's
    assert np.all((q >= lower - 1e-9) & (q <= upper + 1e-9))
    v, a, j = rates(q, t)
    tol = 1.0 + 1e-6
    assert np.all(np.abs(v) <= velocity * tol), np.abs(v).max(axis=0) / velocity
    assert np.all(np.abs(a) <= PANDA_ACCEL_RAD_S2 * tol), np.abs(a).max(axis=0)
    assert np.all(np.abs(j) <= PANDA_JERK_RAD_S3 * tol), np.abs(j).max(axis=0)
    assert np.all(np.diff(t) >= np.diff(t_plan) * (1 - 1e-9))  # never faster than the plan
    _, a_plan, _ = rates(q, t_plan)
    return {
        "before": float((np.abs(a_plan) / PANDA_ACCEL_RAD_S2).max()),
        "after": float((np.abs(a) / PANDA_ACCEL_RAD_S2).max()),
    }


def test_the_demo_joint_plan_is_within_the_datasheet_limits(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--scripted", "--no-video", "--out", str(out)]) == 0
    ratio = assert_within_panda_limits(out / "joint_plan.npz")
    assert ratio["before"] > 1.5  # the plan as timed by the ToolPlan would have exceeded them
    report = json.loads((out / "report.json").read_text())
    assert report["success"]
    timing = report["timing"]
    assert timing["planned"]["acceleration"]["samples_over"] > 0
    assert timing["retimed"]["acceleration"]["samples_over"] == 0
    assert timing["duration_s"]["retimed"] > timing["duration_s"]["planned"]
    assert timing["segments"] and all(s["added_s"] > 0 for s in timing["segments"])
    # the simulation replayed the retimed plan, not the ToolPlan's clock
    assert report["sim"]["duration_s"] == pytest.approx(timing["duration_s"]["retimed"])


def test_a_fast_melody_on_the_ur5_pair_is_retimed_within_the_ur5_limits() -> None:
    """The twinkle melody's strikes, planned three times faster than written: over the UR5
    limits as planned; the emitted plan is within pi rad/s (datasheet, 180 deg/s) and
    40 rad/s^2 (the controller's accepted maximum)."""
    ur5s = load_registry().create("ur5_dual_mallets")
    melody = load_melody(Path(__file__).parents[1] / "examples" / "melodies" / "twinkle.txt")
    plan = strike_plan(ur5s, xylophone_of(ur5s), melody.notes[:4], head_radius_of(ur5s))
    fast = ToolPlan(fps=3 * plan.fps, times=plan.times / 3.0, tools=plan.tools)
    jp = ur5s.solve(fast, ur5s.home_q)
    assert len(jp.joint_names) == 12
    _, a_plan, _ = rates(jp.q, jp.tool_plan_times)
    assert np.abs(a_plan).max() > 40.0
    v, a, _ = rates(jp.q, jp.times)
    assert np.abs(v).max() <= np.pi * (1 + 1e-6)
    assert np.abs(a).max() <= 40.0 * (1 + 1e-6)


@pytest.mark.parametrize("name", sorted(PERCEIVED))
def test_perceived_plans_are_retimed_within_the_datasheet_limits(name: str, tmp_path: Path) -> None:
    source = PERCEIVED[name]
    q0 = json.loads(source.with_name(source.name.replace(".tool_plan.", ".q0.")).read_text())
    out = tmp_path / name
    argv = ["run", str(source), "--embodiment", "franka_2f85", "--out", str(out)]
    assert main([*argv, "--q0", json.dumps(q0)]) == 0
    ratio = assert_within_panda_limits(out / "joint_plan.npz")
    timing = json.loads((out / "report.json").read_text())["timing"]
    if name == "randomized":  # over the limits as timed by the ToolPlan: slowed where needed
        assert ratio["before"] > 2.0 and timing["stretched_segments"] > 0
    else:  # the demo's perceived plan is within them (0.47 x): its timing stays the plan's
        assert ratio["before"] < 1.0 and timing["stretched_segments"] == 0
    with np.load(out / "joint_plan.npz") as plan:
        duration = float(plan["times"][-1] - plan["times"][0])
    assert timing["duration_s"]["retimed"] == pytest.approx(duration)


def test_retiming_keeps_a_plan_that_is_already_within_its_limits() -> None:
    limits = ArmLimits(("j",), np.array([-3.0]), np.array([3.0]), np.array([2.0]), np.array([10.0]))
    t = np.arange(91) / 30.0
    q = (0.5 * (1 - np.cos(np.pi * t / t[-1])))[:, None]  # 0 -> 1 rad over 3 s, from rest
    new = retime(q, t, limits)
    assert new[0] == 0.0 and np.all(np.diff(new) >= np.diff(t) * (1 - 1e-9))
    np.testing.assert_allclose(new, t, atol=2e-3)  # toppra round-off only


def test_retiming_slows_only_where_the_acceleration_limit_binds() -> None:
    limits = ArmLimits(("j",), np.array([-3.0]), np.array([3.0]), np.array([5.0]), np.array([4.0]))
    t = np.arange(121) / 30.0
    q = np.where(t < 2.0, 0.0, 0.3 * np.sin(8.0 * (t - 2.0)) ** 2)[:, None]  # 19 rad/s^2 peaks
    new = retime(q, t, limits)
    _, a, _ = rates(q, new)
    assert np.abs(a).max() <= 4.0 * (1 + 1e-6)
    early = t < 1.9  # the still first part keeps its timing
    np.testing.assert_allclose(np.diff(new)[early[:-1]][2:], np.diff(t)[early[:-1]][2:], rtol=5e-3)
    assert new[-1] > t[-1] + 0.5


@pytest.mark.parametrize(
    "setting, expected",
    [
        ("limits.arm.acceleration_rad_s2=[15.0, 7.5, 10.0, 0.0, 15.0, 20.0, 20.0]", "> 0|positive"),
        ("limits.arm.acceleration_rad_s2=[15.0, 7.5]", "per joint"),
        ("limits.arm.jerk_rad_s3=-1", "positive"),
        ("limits.arm.acceleraton_rad_s2=[1.0]", "unknown key"),
        ("limits.elbow.acceleration_rad_s2=[1.0]", "unknown arm"),
    ],
)
def test_bad_limits_are_one_line_errors(
    setting: str, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = _still_plan(tmp_path)
    argv = ["run", str(plan), "--embodiment", "franka_2f85", "--out", str(tmp_path / "o")]
    assert main([*argv, "--set", setting]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tcidm: error: [limits") and "\n" not in err, err
    assert any(word in err for word in expected.split("|")), err


def test_missing_acceleration_limits_are_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = load_registry().embodiment("franka_2f85").config_path.read_text()
    start = text.index("[limits.arm]")
    end = text.index("\n[", start + 1)
    config = tmp_path / "no_limits.toml"
    config.write_text(text[:start] + text[end + 1 :])
    plan = _still_plan(tmp_path)
    argv = ["run", str(plan), "--embodiment", "franka_2f85", "--out", str(tmp_path / "o")]
    assert main([*argv, "--config", str(config)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "[limits.arm].acceleration_rad_s2: required" in err, err
    assert "panda_joint1" in err


def _still_plan(tmp_path: Path) -> Path:
    franka = load_registry().create("franka_2f85")
    T = np.repeat(franka.fk(franka.home_q)["gripper"][None], 10, axis=0)
    return ToolPlan.single("gripper", np.arange(10) / 30.0, T).save(tmp_path / "still.json")
