"""The frame-0 scene of a plan bundle for a JointPlan made earlier (`tcidm dry-run --bundle`).

`collision.frame0.frame0_scene` on the bundle's `depth0.npy` (metric z-depth) and camera: the
obstacles are voxel columns in the base frame (m) with the target's `[collision]` settings. The
robot seen in the bundle (meta.json `embodiment`) is masked at the bundle's q0, with its known
workcell (the xylophone of a mallet robot: the executor's scene has none); a human-hand
bundle has no robot and no q0, so the target is masked at the plan's first waypoint (where the
demonstrator's hand is in frame 0), as in `demos.collisions`. The object to be grasped is found
from the ToolPlan's gripper closings when one is given (`tool_plan.json` of `tcidm run`).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from tcidm_core.collision.frame0 import Frame0Scene, frame0_scene
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.registry import Registry
from tcidm_core.sim.xylophone import Xylophone, xylophone_workcell
from tcidm_core.tool_plan import ToolPlan

HUMAN_HAND = "human_hand"


def bundle_scene(
    registry: Registry,
    target: Embodiment,
    bundle_dir: Path,
    joint_plan: JointPlan,
    tool_plan: ToolPlan | None = None,
) -> Frame0Scene:
    """Obstacles of `bundle_dir`'s frame 0 for `joint_plan` on `target` (see the module); its
    stats add the `bundle` path and the time taken (`ms`)."""
    start = time.perf_counter()
    bundle = load_bundle(bundle_dir)
    if bundle.embodiment == HUMAN_HAND:
        seen, q0 = target, (joint_plan.q[0] if joint_plan.q.shape[1] else None)  # floating hand
    elif bundle.embodiment == target.name:
        seen, q0 = target, bundle.q0
    else:
        seen, q0 = registry.create(bundle.embodiment), bundle.q0
    xylo = getattr(seen, "xylophone", None)
    workcell = xylophone_workcell(xylo) if isinstance(xylo, Xylophone) else None
    settings = target.config.collision
    scene = frame0_scene(
        seen, q0, bundle.depth0_m, bundle.camera, tool_plan, settings, workcell=workcell
    )
    ms = (time.perf_counter() - start) * 1e3
    return replace(scene, stats={**scene.stats, "bundle": str(bundle_dir), "ms": ms})
