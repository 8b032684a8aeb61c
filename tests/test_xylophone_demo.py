"""The xylophone chain end to end: plan video -> both mallets perceived -> IK -> MuJoCo notes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tcidm_core.cli import main
from tcidm_core.demos.xylophone_chain import run_xylophone_from_video
from tcidm_core.demos.xylophone_cli import YELLOW_KEY
from tcidm_core.joint_plan import JointPlan
from tcidm_core.registry import load_registry


def test_yellow_bar_from_the_plan_video_sounds_and_no_other(tmp_path: Path) -> None:
    ur5s = load_registry().create("ur5_dual_mallets")
    outcome = run_xylophone_from_video(
        ur5s, YELLOW_KEY, tmp_path, width=480, height=360, video=False
    )
    report = outcome.report()
    assert [n for _, n in outcome.expert.played] == ["E5"]  # the video shows the yellow bar struck
    assert [n for _, n in outcome.execution.played] == ["E5"], report["played"]
    assert abs(outcome.execution.played[0][0] - YELLOW_KEY[0].time_s) < 0.05
    assert report["score"]["wrong_bar_hits"] == 0
    assert outcome.execution.contacts["arm_arm_steps"] == 0
    assert outcome.execution.violations == {"position": 0, "velocity": 0, "acceleration": 0}
    collisions = report["collisions"]  # self, table, xylophone and frame 0: the strike allowed
    assert collisions["colliding_waypoints"] == [] and collisions["scene"]["obstacle_voxels"] == 0
    assert collisions["scene"]["robot_voxels"] == collisions["scene"]["voxels"] > 100
    assert collisions["allowed"]["*mallet_head / xylophone/bar_*"]["waypoints"]
    # Both mallets were tracked in the video: measured 7.2 / 15.9 mm (left / right) since the
    # colour model learns from the covered-pixel mask (8.2 / 10.1 mm before, 2026-12-24).
    for tool in ("left_mallet", "right_mallet"):
        assert report["perception"]["error_vs_render_mm"][tool]["mean"] < 20.0
        assert (
            report["perception"]["tools"][tool]["valid_frames"]
            > 0.9 * outcome.joint_plan.n_waypoints
        )
    for name in (
        "tool_plan.json",
        "joint_plan.npz",
        "timeline.png",
        "report.json",
        "bundle/video.mp4",
    ):
        assert (tmp_path / name).is_file(), name


def test_demo_rejects_a_bad_melody_file_with_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    melody = tmp_path / "bad.txt"
    melody.write_text("tempo 120\n0 L H9\n")
    code = main(["demo", "xylophone", "--melody", str(melody), "--out", str(tmp_path / "out")])
    assert code == 2
    assert "no bar 'H9'" in capsys.readouterr().err


def test_franka_plan_video_is_replayed_by_the_right_ur5_arm(tmp_path: Path) -> None:
    out = tmp_path / "cross"
    args = ["demo", "xylophone", "--plan-embodiment", "franka_mallet", "--size", "480x360"]
    assert main([*args, "--no-video", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert [p["note"] for p in report["played"]] == ["E5"]
    assert report["collisions"]["colliding_waypoints"] == []  # the Franka's silhouette masked
    assert report["perception"]["error_vs_render_mm"]["right_mallet"]["mean"] < 15.0
    meta = json.loads((out / "bundle" / "meta.json").read_text())
    assert meta["embodiment"] == "franka_mallet"
    assert JointPlan.load(out / "joint_plan.npz").joint_names[0].startswith("left/")


@pytest.mark.slow
def test_two_hand_melody_from_the_plan_video_meets_the_targets(tmp_path: Path) -> None:
    melody = Path(__file__).resolve().parents[1] / "examples" / "melodies" / "twinkle.txt"
    assert (
        main(["demo", "xylophone", "--melody", str(melody), "--no-video", "--out", str(tmp_path)])
        == 0
    )
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["score"]["f1"] >= 0.95 and report["score"]["median_abs_onset_error_ms"] <= 30
    assert len(report["intended"]) >= 16
