"""Honest per-frame output: how each pose was obtained, and re-acquisition after a loss."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tcidm_core.bench.perception import pose_errors
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import PlanFormatError
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import perceive
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle
from tcidm_core.tool_plan import ToolPlan, ToolTrack

CLIP = {"seed": 2, "width": 320, "height": 240, "start_s": 2.4, "duration_s": 3.0}
HIDDEN = range(25, 45)
"""Frames in which a grey patch covers the gripper."""


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def clip_dir(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("status") / "bundle"
    return render_bundle(franka, folder, RenderOptions(**CLIP, gt_masks=True))


def test_status_round_trips_through_tool_plan_json(tmp_path: Path) -> None:
    n = 4
    T = np.tile(np.eye(4), (n, 1, 1))
    status = ("measured", "extrapolated", "reacquired", "held")
    track = ToolTrack("gripper", T, np.array([1, 0, 1, 0], bool), np.zeros(n), status=status)
    plan = ToolPlan(fps=30.0, times=np.arange(n) / 30.0, tools=(track,))
    path = plan.save(tmp_path / "tool_plan.json")
    assert json.loads(path.read_text())["tools"][0]["status"] == list(status)
    assert ToolPlan.load(path).tools[0].status == status
    with pytest.raises(PlanFormatError, match="valid must be true exactly"):
        ToolTrack("gripper", T, np.ones(n, bool), np.zeros(n), status=status)
    with pytest.raises(PlanFormatError, match="guessed"):
        ToolTrack("gripper", T, np.ones(n, bool), np.zeros(n), status=("guessed",) * n)
    old = json.loads(path.read_text())
    del old["tools"][0]["status"]  # files written before `status` existed still load
    assert ToolPlan.from_json(old).tools[0].status == ("measured", "held", "measured", "held")


def test_a_hidden_gripper_is_flagged_and_reacquired_when_it_reappears(
    franka: Embodiment, clip_dir: Path
) -> None:
    truth = GroundTruth.load(clip_dir / "ground_truth.npz")
    assert truth.tool_mask is not None
    bundle = dataclasses.replace(load_bundle(clip_dir), relative_depth=None)
    frames = bundle.frames.copy()
    for t in HIDDEN:
        x, y, w, h = cv2.boundingRect(truth.tool_mask[t].astype(np.uint8))
        frames[t, max(0, y - 8) : y + h + 8, max(0, x - 8) : x + w + 8] = (128, 128, 128)
    result = perceive(dataclasses.replace(bundle, frames=frames), franka)
    track = result.plan.tools[0]
    status = track.status or ()
    dp, dr = pose_errors(track.T_base_tcp, truth.T_base_tcp)
    hidden = [status[t] for t in HIDDEN]
    assert hidden.count("extrapolated") >= 15, hidden
    assert all(status[t] == "measured" for t in range(HIDDEN.start)), status[: HIDDEN.start]
    back = HIDDEN.stop + 5
    assert all(s in ("measured", "reacquired") for s in status[back:]), status[HIDDEN.stop :]
    assert "reacquired" in status[HIDDEN.stop : back], status[HIDDEN.stop : back]
    assert dp[back:].max() < 2.0 and dr[back:].max() < 5.0, (dp[back:].max(), dr[back:].max())
    assert not track.valid[HIDDEN.start + 5 : HIDDEN.stop].any()
    report = result.report()["tools"]["gripper"]
    assert set(report["extrapolated_frames"]) <= set(HIDDEN)
