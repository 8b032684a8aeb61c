"""`tcidm run BUNDLE`: perceive the plan video, then map the tool motion onto a robot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from tcidm_core.collision.check import check_for_report
from tcidm_core.collision.frame0 import frame0_scene
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import PlanBundle, load_bundle
from tcidm_core.perception.overlay import write_overlay
from tcidm_core.perception.pipeline import (
    PerceptionResult,
    PerceptionSettings,
    initial_poses,
    perceive,
)
from tcidm_core.registry import Registry

BUNDLE_FILES = ("meta.json", "video.mp4", "frames", "depth0.npy", "depth0.png")
"""Any of these makes a folder a plan bundle (loading then names what it lacks)."""


def is_bundle(path: Path) -> bool:
    """A folder with any plan-bundle file (a folder with only tool_plan.json is a ToolPlan)."""
    return path.is_dir() and any((path / name).exists() for name in BUNDLE_FILES)


def run_bundle(
    bundle_dir: Path,
    registry: Registry,
    target: Embodiment,
    stage: Path,
    settings: PerceptionSettings | None = None,
    overlay: bool = True,
) -> tuple[PerceptionResult, JointPlan, dict[str, Any]]:
    """Perceive `bundle_dir` with the robot seen in the video, solve it on `target`, write files.

    The robot in the video (meta.json `embodiment`) gives the tool geometry and the frame-0 state;
    `target` may be another robot (cross-embodiment): it then starts from its own home posture.
    """
    bundle = load_bundle(bundle_dir)
    seen = target if bundle.embodiment == target.name else registry.create(bundle.embodiment)
    initial_poses(bundle, seen)  # q0 in range, FK consistent, tools known: before perception
    with tqdm(
        total=bundle.n_frames, desc="perception", unit="frame", leave=False, disable=None
    ) as bar:
        result = perceive(bundle, seen, settings, progress=bar.update)
    result.plan.save(stage / "tool_plan.json")
    same_robot = seen is target
    q0 = bundle.q0 if same_robot else None
    joint_plan = target.solve(result.plan, q0=q0)
    collisions = _collisions(bundle, seen, target, result, joint_plan)
    joint_plan.save(stage / "joint_plan.npz")
    if overlay:
        write_overlay(stage / "overlay.mp4", bundle.frames, bundle.camera, result)
    report = {
        "bundle": str(bundle_dir),
        "video_embodiment": bundle.embodiment,
        "perception": result.report(),
        "joint_plan": {
            "embodiment": target.name,
            "waypoints": joint_plan.n_waypoints,
            "ik_pos_err_mm_max": float(joint_plan.ik_pos_err_m.max() * 1e3),
            "ik_rot_err_deg_max": float(np.rad2deg(joint_plan.ik_rot_err_rad.max())),
            "unreachable_waypoints": joint_plan.unreachable_waypoints.tolist(),
        },
        "collisions": collisions,
        "warnings": result.warnings,
    }
    return result, joint_plan, report


def _collisions(
    bundle: PlanBundle,
    seen: Embodiment,
    target: Embodiment,
    result: PerceptionResult,
    joint_plan: JointPlan,
) -> dict[str, Any] | None:
    """The collision check of `joint_plan` against the scene of frame 0, without the robot seen
    there (at the bundle's q0) and the object its gripper closes on."""
    settings = target.config.collision
    if not settings.check:
        return None
    scene = frame0_scene(seen, bundle.q0, bundle.depth0_m, bundle.camera, result.plan, settings)
    return check_for_report(target, joint_plan, scene)
