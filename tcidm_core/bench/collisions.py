"""The collision check of the pick-place benches' JointPlans, as `tcidm run` checks its own.

Self-collision, the table and the frame-0 scene of the episode's bundle (`depth0.npy` in the
base frame), without the robot at the bundle's q0 (the bench renders and executes the same
robot) and the cube the plan's gripper closes on (`collision.frame0`); per plan the bench keeps
`collision.summary.bench_summary` (colliding waypoints, the worst pair and its depth in mm).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tcidm_core.collision.check import check_for_report
from tcidm_core.collision.frame0 import frame0_scene
from tcidm_core.collision.summary import bench_summary
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import PlanBundle
from tcidm_core.tool_plan import ToolPlan


def check_bench_plan(
    embodiment: Embodiment, bundle: PlanBundle, tool_plan: ToolPlan, joint_plan: JointPlan
) -> dict[str, Any] | None:
    """The summary of the check of `joint_plan` (solved from `tool_plan`) against `bundle`'s
    frame 0; None when `[collision].check` is off."""
    settings = embodiment.config.collision
    if not settings.check:
        return None
    scene = frame0_scene(embodiment, bundle.q0, bundle.depth0_m, bundle.camera, tool_plan, settings)
    return bench_summary(check_for_report(embodiment, joint_plan, scene))


def write_results(path: Path, rows: list[dict[str, Any]]) -> None:
    """The bench's per-episode rows as JSON (`results.json`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rows, indent=2, default=str) + "\n")
