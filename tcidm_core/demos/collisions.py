"""The collision check of the xylophone and hand demos' JointPlans (`tcidm_core.collision`).

- xylophone (`tcidm demo xylophone`): self (both arms and mallets), the table, the xylophone
  (`sim.xylophone.xylophone_workcell`: its frame and bars at rest) and the frame-0 scene of the plan
  bundle, without the robot seen there (at the bundle's q0) and the xylophone it plays; allowed:
  `allow.MALLET_STRIKES` (a mallet head in a bar) and `allow.GRASP`;
- hand tasks (`tcidm hand-demo`): self, the table and the frame-0 scene of the human-hand video,
  without the robot placed at the plan's first waypoint (where the demonstrator's hand is in
  frame 0: the video has no robot and no q0) and the task's object (the voxels within
  `[collision].object_radius_m` of the points the task names: the ball, the cloth); allowed:
  `allow.GRASP` (the hand's bodies on that object). The cloth is thinner than
  `[collision].table_clearance_m`: it is part of the table, and fingers pressed through it into
  the table are flagged.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.collision.allow import GRASP, MALLET_STRIKES
from tcidm_core.collision.check import check_for_report
from tcidm_core.collision.frame0 import frame0_scene
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import PlanBundle, load_bundle
from tcidm_core.sim.xylophone import Xylophone, xylophone_workcell
from tcidm_core.tool_plan import ToolPlan


def check_xylophone_plan(
    embodiment: Embodiment,
    xylo: Xylophone,
    seen: Embodiment,
    seen_xylo: Xylophone,
    bundle: PlanBundle,
    plan: ToolPlan,
    joint_plan: JointPlan,
) -> dict[str, Any] | None:
    """`report.json`'s `collisions` for the xylophone chain (see the module); `seen` is the robot
    of the plan video (its silhouette at the bundle's q0 and `seen_xylo` are not obstacles)."""
    settings = embodiment.config.collision
    if not settings.check:
        return None
    scene = frame0_scene(
        seen,
        bundle.q0,
        bundle.depth0_m,
        bundle.camera,
        plan,
        settings,
        workcell=xylophone_workcell(seen_xylo),
    )
    return check_for_report(
        embodiment,
        joint_plan,
        scene,
        workcell=xylophone_workcell(xylo),
        allowed=(GRASP, MALLET_STRIKES),
    )


def check_hand_plan(
    embodiment: Embodiment,
    bundle_dir: Path,
    joint_plan: JointPlan,
    object_points_m: np.ndarray,
) -> dict[str, Any] | None:
    """`report.json`'s `collisions` for a hand task (see the module); `object_points_m` (K, 3;
    base frame, m): where the task's object lies."""
    settings = embodiment.config.collision
    if not settings.check:
        return None
    bundle = load_bundle(bundle_dir)
    q0 = joint_plan.q[0] if joint_plan.q.shape[1] else None
    scene = frame0_scene(
        embodiment,
        q0,
        bundle.depth0_m,
        bundle.camera,
        None,
        settings,
        object_points_m=object_points_m,
    )
    return check_for_report(embodiment, joint_plan, scene, allowed=(GRASP,))
