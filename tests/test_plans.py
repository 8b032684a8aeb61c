"""ToolPlan / JointPlan contracts: round trips and specific errors on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tcidm_core import GripperState, HandState, JointPlan, NoEffector, ToolPlan, ToolTrack
from tcidm_core.errors import (
    MissingFileError,
    NonFiniteError,
    PlanFormatError,
    RotationError,
    ShapeError,
    TimeOrderError,
    UnknownToolError,
)
from tcidm_core.motion import wobble_trajectory


def _poses(n: int = 20) -> tuple[np.ndarray, np.ndarray]:
    start = np.eye(4)
    start[:3, 3] = [0.4, 0.0, 0.3]
    return wobble_trajectory(start, n, fps=30.0)


def _two_tool_plan() -> ToolPlan:
    times, T = _poses()
    n = times.shape[0]
    left = ToolTrack("left_mallet", T, np.ones(n, bool), np.zeros(n), NoEffector())
    right = ToolTrack(
        "right_gripper",
        T,
        np.arange(n) % 2 == 0,
        np.linspace(0, 1e-3, n),
        GripperState.from_metres(np.linspace(0.0, 0.085, n), 0.085),
    )
    return ToolPlan(fps=30.0, times=times, tools=(left, right))


def test_tool_plan_round_trips_through_json_with_several_tools(tmp_path: Path) -> None:
    plan = _two_tool_plan()
    path = plan.save(tmp_path)
    assert path.name == "tool_plan.json"
    back = ToolPlan.load(tmp_path)
    assert back.tool_names == ("left_mallet", "right_gripper")
    np.testing.assert_allclose(back.tool("right_gripper").T_base_tcp, plan.tools[1].T_base_tcp)
    np.testing.assert_array_equal(back.tool("right_gripper").valid, plan.tools[1].valid)
    eff = back.tool("right_gripper").effector
    assert isinstance(eff, GripperState)
    np.testing.assert_allclose(eff.aperture_m[-1], 0.085)
    np.testing.assert_allclose(eff.aperture[-1], 1.0)
    assert isinstance(back.tool("left_mallet").effector, NoEffector)


def test_tool_plan_json_matches_the_design_contract(tmp_path: Path) -> None:
    obj = json.loads(_two_tool_plan().save(tmp_path).read_text())
    assert set(obj) == {"fps", "times", "tools"}
    tool = obj["tools"][1]
    assert set(tool) == {"name", "T_base_tcp", "valid", "residual_m", "status", "effector"}
    assert tool["effector"]["type"] == "gripper"
    assert np.asarray(tool["T_base_tcp"]).shape == (len(obj["times"]), 4, 4)


def test_hand_state_round_trips(tmp_path: Path) -> None:
    times, T = _poses(5)
    kp = np.random.default_rng(0).normal(scale=0.05, size=(5, 21, 3))
    plan = ToolPlan.single("hand", times, T, HandState(kp, "left"))
    back = ToolPlan.load(plan.save(tmp_path / "p.json"))
    eff = back.tool("hand").effector
    assert isinstance(eff, HandState) and eff.handedness == "left"
    np.testing.assert_allclose(eff.keypoints, kp)


def test_non_orthonormal_rotation_is_rejected_with_its_frame_index() -> None:
    times, T = _poses()
    T[7, :3, :3] *= 1.01
    with pytest.raises(RotationError, match=r"\[7\].*orthonormal"):
        ToolPlan.single("gripper", times, T)


def test_reflection_is_rejected() -> None:
    times, T = _poses()
    T[3, :3, 0] *= -1
    with pytest.raises(RotationError, match="det"):
        ToolPlan.single("gripper", times, T)


def test_non_increasing_times_are_rejected() -> None:
    times, T = _poses()
    times[5] = times[4]
    with pytest.raises(TimeOrderError, match="strictly increasing"):
        ToolPlan.single("gripper", times, T)


def test_nan_pose_is_rejected() -> None:
    times, T = _poses()
    T[2, 0, 3] = np.nan
    with pytest.raises(NonFiniteError, match="NaN"):
        ToolPlan.single("gripper", times, T)


def test_wrong_pose_shape_is_rejected() -> None:
    times, T = _poses()
    with pytest.raises(ShapeError, match=r"\(N, 4, 4\)"):
        ToolPlan.single("gripper", times, T[:, :3, :])
    track = ToolPlan.single("gripper", times, T).tools[0]
    with pytest.raises(ShapeError, match="20 poses but 19 times"):
        ToolPlan(fps=30.0, times=times[:-1], tools=(track,))


def test_unknown_tool_lists_the_plan_tools() -> None:
    with pytest.raises(UnknownToolError, match="left_mallet"):
        _two_tool_plan().tool("hammer")


def test_malformed_json_gives_a_format_error(tmp_path: Path) -> None:
    path = tmp_path / "tool_plan.json"
    path.write_text('{"fps": 30, "times": [0, 0.1], "tools": [')
    with pytest.raises(PlanFormatError, match="malformed JSON"):
        ToolPlan.load(path)
    path.write_text('{"fps": 30, "tools": []}')
    with pytest.raises(PlanFormatError, match="missing keys"):
        ToolPlan.load(path)


def test_missing_plan_file_is_reported() -> None:
    with pytest.raises(MissingFileError, match="not found"):
        ToolPlan.load("/nonexistent/tool_plan.json")


def test_aperture_outside_the_unit_range_is_rejected() -> None:
    with pytest.raises(ShapeError, match=r"\[0, 1\]"):
        GripperState(aperture=np.array([0.5, 1.5]), aperture_m=np.array([0.04, 0.09]))


def _joint_plan(n: int = 10) -> JointPlan:
    return JointPlan(
        times=np.arange(n) / 30.0,
        q=np.zeros((n, 7)),
        joint_names=tuple(f"j{i}" for i in range(7)),
        ctrl=np.zeros((n, 8)),
        actuator_names=tuple(f"a{i}" for i in range(8)),
        ik_pos_err_m=np.zeros(n),
        ik_rot_err_rad=np.zeros(n),
        reachable=np.ones(n, bool),
    )


def test_joint_plan_round_trips_through_npz(tmp_path: Path) -> None:
    plan = _joint_plan()
    back = JointPlan.load(plan.save(tmp_path))
    assert back.joint_names == plan.joint_names and back.actuator_names == plan.actuator_names
    np.testing.assert_array_equal(back.q, plan.q)
    with np.load(tmp_path / "joint_plan.npz", allow_pickle=False) as npz:
        assert set(npz.files) == {
            "times",
            "q",
            "joint_names",
            "ctrl",
            "actuator_names",
            "ik_pos_err_m",
            "ik_rot_err_rad",
            "reachable",
            "tool_plan_times",
        }
    np.testing.assert_array_equal(back.tool_plan_times, plan.times)


def test_a_joint_plan_file_without_tool_plan_times_loads_with_its_own_times(
    tmp_path: Path,
) -> None:
    plan = _joint_plan()
    plan.save(tmp_path)
    with np.load(tmp_path / "joint_plan.npz") as npz:
        old = {k: npz[k] for k in npz.files if k != "tool_plan_times"}
    np.savez(tmp_path / "old.npz", **old)
    back = JointPlan.load(tmp_path / "old.npz")
    np.testing.assert_array_equal(back.tool_plan_times, plan.times)


def test_joint_plan_with_wrong_joint_count_is_rejected() -> None:
    with pytest.raises(ShapeError, match=r"q: expected shape \(10, 6\)"):
        JointPlan(**{**_joint_plan().__dict__, "joint_names": tuple(f"j{i}" for i in range(6))})


def test_corrupt_joint_plan_file_gives_a_format_error(tmp_path: Path) -> None:
    path = tmp_path / "joint_plan.npz"
    path.write_bytes(b"not a zip file")
    with pytest.raises(PlanFormatError, match="not a readable"):
        JointPlan.load(path)
