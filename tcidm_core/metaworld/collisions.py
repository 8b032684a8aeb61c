"""The collision check of the Meta-World bench's JointPlans (`tcidm_core.collision.check`).

Every plan an episode executes is checked as `tcidm run` checks its own: self-collision, the
table and the frame-0 scene of the episode's bundle (its `depth0.npy` back-projected, without
the Sawyer seen there at the bundle's q0 and without the object the plan's gripper closes on).
Meta-World's table is not the core's: its box and retaining walls are read from the task's
model (`table_boxes`, world frame = the Sawyer's base frame, m). The task's objects are what the
plan grasps or pushes: Meta-World's `_get_pos_objects` after the seed's reset (the block, the
drawer handle, the button's tip) and the frame-0 geoms of the bodies the filmed expert moved
(`film.moved_object_points`: the whole button, the drawer, the door); the frame-0 voxels within
`[collision].object_radius_m` of them are the grasped object, whose contacts with the effector
are counted (`allow.GRASP`), not flagged (an arm link in it still is).
The Franka's plans (`cross.py`) are checked in its base frame at `T_world_base`, against the
same scene moved there (the Sawyer, removed from its scene, masked out of frame 0 as well).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tcidm_core.collision.check import check_for_report
from tcidm_core.collision.frame0 import Frame0Scene, frame0_scene
from tcidm_core.collision.obstacles import Boxes, transformed
from tcidm_core.collision.summary import bench_summary
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.metaworld.env import make_env
from tcidm_core.perception.bundle import PlanBundle
from tcidm_core.tool_plan import ToolPlan

TABLE_BODIES = ("tablelink", "RetainingWall")
"""Meta-World's table top (z = 0) and the low walls around it (`tablebody.xml`)."""


@dataclass(frozen=True)
class EpisodeScene:
    """What an episode's plans are checked against (world frame, m): Meta-World's table, the
    task's object positions (K, 3), and the bundle (None: no video, self and table only) whose
    robot `seen` is masked out of frame 0 at the bundle's q0."""

    table: Boxes
    objects_m: np.ndarray
    bundle: PlanBundle | None
    seen: Embodiment


def table_boxes(model: Any, data: Any) -> Boxes:
    """The box geoms of `TABLE_BODIES` in the world frame (after a forward pass)."""
    centres, halves = [], []
    for g in range(model.ngeom):
        if model.body(int(model.geom_bodyid[g])).name in TABLE_BODIES and model.geom_type[g] == 6:
            R = data.geom_xmat[g].reshape(3, 3)
            centres.append(data.geom_xpos[g].copy())
            halves.append(np.abs(R) @ model.geom_size[g])
    return Boxes(np.array(centres).reshape(-1, 3), np.array(halves).reshape(-1, 3))


def episode_scene(
    task: str,
    seed: int,
    seen: Embodiment,
    bundle: PlanBundle | None,
    moved_m: np.ndarray | None = None,
) -> EpisodeScene:
    """The table and the objects of `task` / `seed` after Meta-World's reset (its
    `_get_pos_objects`, and `moved_m` (K, 3; m): points of the bodies the expert moved,
    `film.moved_object_points`), and the bundle (None: no video)."""
    env = make_env(task, seed)
    try:
        table = table_boxes(env.model, env.data)
        objects = np.asarray(env._get_pos_objects(), dtype=np.float64).reshape(-1, 3)
    finally:
        env.close()
    if moved_m is not None:
        objects = np.concatenate([objects, np.asarray(moved_m, dtype=np.float64).reshape(-1, 3)])
    return EpisodeScene(table, objects, bundle, seen)


def _moved(scene: Frame0Scene, T: np.ndarray) -> Frame0Scene:
    return replace(
        scene, obstacles=transformed(scene.obstacles, T), grasped=transformed(scene.grasped, T)
    )


def check_plan(
    embodiment: Embodiment,
    joint_plan: JointPlan | None,
    tool_plan: ToolPlan,
    scene: EpisodeScene,
    T_world_base: np.ndarray | None = None,
) -> dict[str, Any] | None:
    """The bench's summary (`collision.summary.bench_summary`) of the check of `joint_plan`
    (made from `tool_plan`, world frame) on `embodiment`, its base at `T_world_base` (default:
    the world origin, the Sawyer's); None when `[collision].check` is off."""
    settings = embodiment.config.collision
    if joint_plan is None or not settings.check:
        return None
    frame0 = None
    if scene.bundle is not None:
        b = scene.bundle
        frame0 = frame0_scene(
            scene.seen,
            b.q0,
            b.depth0_m,
            b.camera,
            tool_plan,
            settings,
            object_points_m=scene.objects_m,
        )
    table = scene.table
    if T_world_base is not None:
        T_base_world = np.linalg.inv(T_world_base)
        table = transformed(table, T_base_world)
        frame0 = _moved(frame0, T_base_world) if frame0 is not None else None
    return bench_summary(check_for_report(embodiment, joint_plan, frame0, table=table))
