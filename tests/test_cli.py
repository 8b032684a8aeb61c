"""The `tcidm` command line: outputs, and one-line errors with exit code 2 on bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tcidm_core import JointPlan, ToolPlan
from tcidm_core.cli import main
from tcidm_core.motion import wobble_trajectory
from tcidm_core.registry import load_registry


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    franka = load_registry().create("franka_2f85")
    times, T = wobble_trajectory(franka.fk(franka.home_q)["gripper"], 60, fps=30.0)
    return ToolPlan.single("gripper", times, T).save(tmp_path_factory.mktemp("plan") / "p.json")


def _run(plan: Path, out: Path, *extra: str, embodiment: str = "franka_2f85") -> list[str]:
    return ["run", str(plan), "--embodiment", embodiment, "--out", str(out), *extra]


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tcidm: error: ") and "\n" not in err
    return err


def test_run_writes_a_joint_plan_and_report(plan_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(_run(plan_file, out)) == 0
    jp = JointPlan.load(out / "joint_plan.npz")
    assert jp.n_waypoints == 60 and jp.reachable.all()
    report = json.loads((out / "report.json").read_text())
    assert report["unreachable_waypoints"] == [] and report["ik_pos_err_mm"]["max"] < 1.0
    assert (out / "tool_plan.json").is_file()


def test_run_reports_unreachable_waypoints_one_by_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    franka = load_registry().create("franka_2f85")
    T0 = franka.fk(franka.home_q)["gripper"]
    times = np.arange(40) / 30.0
    T = np.repeat(T0[None], 40, axis=0)
    T[20:, 0, 3] = 1.6  # far outside the Panda's 0.855 m reach
    plan = ToolPlan.single("gripper", times, T).save(tmp_path / "far.json")
    out = tmp_path / "out"
    assert main(_run(plan, out)) == 0
    report = json.loads((out / "report.json").read_text())
    flagged = [w["index"] for w in report["unreachable_waypoints"]]
    assert set(range(20, 40)) <= set(flagged)
    assert all(w["pos_err_m"] > 0.5 for w in report["unreachable_waypoints"] if w["index"] >= 20)
    assert "unreachable waypoint" in capsys.readouterr().out


def test_unknown_embodiment_lists_the_available_ones(
    plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _error(capsys, _run(plan_file, tmp_path, embodiment="t800"))
    assert "unknown embodiment 't800'" in err and "franka_2f85" in err


def test_missing_plan_file_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = _error(
        capsys,
        _run(tmp_path / "nope.json", tmp_path / "o"),
    )
    assert "not found" in err


def test_malformed_json_is_an_error_and_leaves_no_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    out = tmp_path / "out"
    err = _error(capsys, _run(bad, out))
    assert "malformed JSON" in err
    assert not out.exists() or not any(out.iterdir())


def test_bad_rotation_in_a_plan_file_is_an_error(
    plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    obj = json.loads(plan_file.read_text())
    obj["tools"][0]["T_base_tcp"][3][0][0] = 2.0
    bad = tmp_path / "rot.json"
    bad.write_text(json.dumps(obj))
    err = _error(capsys, _run(bad, tmp_path))
    assert "T_base_tcp[3]" in err and "orthonormal" in err


def test_nan_in_a_plan_file_is_an_error(
    plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = plan_file.read_text()
    obj = json.loads(text)
    obj["times"][2] = float("nan")
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(obj))
    err = _error(capsys, _run(bad, tmp_path))
    assert "NaN" in err


def test_unknown_tool_name_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    franka = load_registry().create("franka_2f85")
    times, T = wobble_trajectory(franka.fk(franka.home_q)["gripper"], 10, fps=30.0)
    plan = ToolPlan.single("left_mallet", times, T).save(tmp_path / "mallet.json")
    err = _error(capsys, _run(plan, tmp_path))
    assert "'left_mallet'" in err and "gripper" in err


def test_wrong_joint_count_is_an_error(
    plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _error(
        capsys,
        _run(plan_file, tmp_path, "--q0", "[0, 0, 0]"),
    )
    assert "3 joint values" in err and "7" in err


def test_replay_rejects_a_plan_for_other_joints(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    n = 5
    JointPlan(
        times=np.arange(n) / 30.0,
        q=np.zeros((n, 6)),
        joint_names=tuple(f"shoulder_{i}" for i in range(6)),
        ctrl=np.zeros((n, 6)),
        actuator_names=tuple(f"shoulder_{i}" for i in range(6)),
        ik_pos_err_m=np.zeros(n),
        ik_rot_err_rad=np.zeros(n),
        reachable=np.ones(n, bool),
    ).save(tmp_path / "jp.npz")
    err = _error(capsys, ["replay", str(tmp_path / "jp.npz"), "--embodiment", "franka_2f85"])
    assert "6 joints" in err and "panda_joint1" in err


def test_invalid_config_value_names_the_key_and_valid_values(
    plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _error(
        capsys,
        _run(plan_file, tmp_path, "--set", "ik.backend=ikfast"),
    )
    assert "[ik].backend" in err and "mink" in err and "placo" in err
    err = _error(
        capsys,
        _run(plan_file, tmp_path, "--set", "ik.itterations=3"),
    )
    assert "itterations" in err and "iterations" in err


def test_errors_print_no_traceback_from_a_real_process(tmp_path: Path) -> None:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "tcidm_core.cli",
            "demo",
            "--embodiment",
            "nope",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "available: " in proc.stderr
    assert "franka_2f85" in proc.stderr


def test_demo_succeeds_and_writes_its_outputs(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--no-video", "--scripted"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["success"] and report["cube_final_error_m"] < 0.02
    assert (out / "joint_plan.npz").is_file() and (out / "tool_plan.json").is_file()


@pytest.mark.parametrize(
    "argv",
    [
        ["demo", "xylophone", "--size", "foo"],
        ["render", "--embodiment", "franka_2f85", "--seed", "0", "--out", "x", "--size", "64x"],
        ["bench", "gripper-head", "--size", "0x48"],
    ],
)
def test_a_bad_size_is_one_line_with_exit_code_2(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected WIDTHxHEIGHT in pixels" in err
