"""Obstacles seen in frame 0: the bundle's metric depth back-projected into the base frame.

Pixels -> base-frame points (`T_base_camera`, `K`) -> points within reach and above the table ->
voxels -> minus the seen robot (voxels within `robot_margin_m` of its geoms at `q0`, visual or
colliding (`seen_geoms`), found by MuJoCo's narrow phase with that margin) and of the known
workcell (`world.Workcell`, e.g. the xylophone, checked as its own geoms) -> minus the object to
be grasped (voxels near the TCP where the gripper closes, or near the points a task names as its
object, kept apart so that the effector's contacts with it are counted, not flagged) -> columns
standing on the table plane, less the voxels frame 0 sees through (`carved_columns`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.collision.obstacles import Boxes, cell_boxes, near_any, voxel_cells
from tcidm_core.collision.settings import CollisionSettings
from tcidm_core.collision.world import Workcell, add_boxes, robot_data_at
from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import DepthError
from tcidm_core.mujoco_errors import compile_spec
from tcidm_core.tool_plan import ToolPlan

CANDIDATES_BODY = "frame0_candidates"
HIDDEN_GROUPS = 3
"""MuJoCo renders geom groups 0-2 by default; higher groups are hidden."""


@dataclass(frozen=True)
class Frame0Scene:
    """What frame 0 shows around the robot, as boxes: obstacles, and the object to be grasped."""

    obstacles: Boxes
    grasped: Boxes
    stats: dict[str, Any]


def depth_points(depth0_m: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """Base-frame points (N, 3) of the valid (finite, > 0) pixels of a metric z-depth map."""
    if depth0_m.shape != (camera.height, camera.width):
        raise DepthError(
            f"depth0: shape {depth0_m.shape}, expected (height, width) = "
            f"({camera.height}, {camera.width}) of the camera"
        )
    v, u = np.nonzero(np.isfinite(depth0_m) & (depth0_m > 0))
    uv = np.column_stack([u, v]).astype(np.float64)
    return camera.to_base(camera.backproject(uv, depth0_m[v, u].astype(np.float64)))


def closing_onsets(aperture: np.ndarray, drop: float) -> list[int]:
    """Frames where a normalised aperture has fallen `drop` below its peak since it last opened
    (a gripper closing on an object stops at the object's width, not at 0)."""
    onsets: list[int] = []
    closed, peak, trough = False, float(aperture[0]), float(aperture[0])
    for k, a in enumerate(aperture.tolist()):
        if not closed:
            peak = max(peak, a)
            if a <= peak - drop:
                closed, trough = True, a
                onsets.append(k)
        else:
            trough = min(trough, a)
            if a >= trough + drop:
                closed, peak = False, a
    return onsets


def grasp_points(plan: ToolPlan, drop: float) -> np.ndarray:
    """TCP positions (K, 3) where each gripper closes on an object: the lowest TCP between the
    previous closing (or the start) and each closing onset, so that a close read late, after
    the lift has begun, still finds the object."""
    found = []
    for track in plan.tools:
        if not isinstance(track.effector, GripperState):
            continue
        previous = 0
        for onset in closing_onsets(track.effector.aperture, drop):
            z = track.T_base_tcp[previous : onset + 1, 2, 3]
            found.append(track.T_base_tcp[previous + int(np.argmin(z)), :3, 3])
            previous = onset + 1
    return np.array(found).reshape(-1, 3)


def seen_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Boolean (ngeom,): geoms a camera sees (group < `HIDDEN_GROUPS`, alpha > 0) or that collide.

    A robot whose visual meshes do not collide (Meta-World's Sawyer: only its hand collides)
    shows them in frame 0, so they mask voxels too."""
    visible = (model.geom_group < HIDDEN_GROUPS) & (model.geom_rgba[:, 3] > 0)
    return np.asarray(visible | ((model.geom_contype | model.geom_conaffinity) != 0))


def robot_cells(
    embodiment: Embodiment,
    q0: np.ndarray,
    cells: np.ndarray,
    settings: CollisionSettings,
    workcell: Workcell | None = None,
) -> np.ndarray:
    """Boolean (M,): cell m lies within `robot_margin_m` of a robot geom at `q0` (or of a geom of
    `workcell`).

    Distances come from `mj_geomDistance` (MuJoCo's own narrow phase): contacts would miss the
    base link, as MuJoCo never collides two static bodies."""
    if cells.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    spec = embodiment.robot_spec()
    if workcell is not None:
        workcell.add(spec)
    add_boxes(spec, CANDIDATES_BODY, cell_boxes(cells, settings.voxel_m))
    model = compile_spec(spec, f"{embodiment.name}: the frame-0 collision scene")
    data, qadr = robot_data_at(model, embodiment.joint_names)
    data.qpos[qadr] = q0
    mujoco.mj_forward(model, data)
    body = model.body(CANDIDATES_BODY).id
    first = int(model.body_geomadr[body])
    candidates = np.arange(first, first + cells.shape[0])
    robot = np.flatnonzero((model.geom_bodyid != body) & seen_geoms(model))
    known = model.geom_bodyid[robot] != 0
    if workcell is not None:
        names = [model.geom(int(g)).name for g in robot]
        known |= np.array([n.startswith(workcell.prefix) for n in names], dtype=bool)
    robot = robot[known]
    margin = settings.robot_margin_m
    gap = np.linalg.norm(
        data.geom_xpos[candidates][:, None, :] - data.geom_xpos[robot][None, :, :], axis=2
    ) - (model.geom_rbound[candidates][:, None] + model.geom_rbound[robot][None, :])
    hit = np.zeros(cells.shape[0], dtype=bool)
    for i, j in zip(*np.nonzero(gap < margin), strict=True):
        if hit[i]:
            continue
        dist = mujoco.mj_geomDistance(model, data, int(candidates[i]), int(robot[j]), margin, None)
        hit[i] = dist < margin
    return hit


def carved_columns(
    cells: np.ndarray, voxel_m: float, depth0_m: np.ndarray, camera: PinholeCamera
) -> Boxes:
    """`obstacles.columns` of `cells`, less the voxels below each top that frame 0 sees
    through: their centre projects onto a pixel whose depth lies more than half a voxel beyond it
    (the space under an overhang, e.g. a button sticking out of its box); a voxel hidden from
    the camera or at an invalid pixel stays solid. One box per run of solid voxels (m)."""
    cells = cells[cells[:, 2] >= 0]
    if cells.shape[0] == 0:
        return Boxes.empty()
    xy, inverse = np.unique(cells[:, :2], axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    top = np.zeros(xy.shape[0], dtype=np.int64)
    np.maximum.at(top, inverse, cells[:, 2])
    heights = top + 1
    starts = np.concatenate([[0], np.cumsum(heights)[:-1]])
    col = np.repeat(np.arange(xy.shape[0]), heights)
    z = np.arange(int(heights.sum())) - starts[col]
    solid = np.zeros(z.shape[0], dtype=bool)
    solid[starts[inverse] + cells[:, 2]] = True
    centres = np.column_stack([(xy[col] + 0.5) * voxel_m, (z + 0.5) * voxel_m])
    uv, zc = camera.project(centres)
    u, v = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
    inside = (zc > 0) & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    seen = np.zeros(z.shape[0])
    seen[inside] = depth0_m[v[inside], u[inside]]
    solid |= ~(np.isfinite(seen) & (seen > zc + voxel_m / 2))
    first = solid & ((z == 0) | ~np.concatenate([[False], solid[:-1]]))
    last = solid & ((z == top[col]) | ~np.concatenate([solid[1:], [False]]))
    lo, hi = np.flatnonzero(first), np.flatnonzero(last)
    bottom_m, top_m = z[lo] * voxel_m, (z[hi] + 1) * voxel_m
    centres_m = np.column_stack([(xy[col[lo]] + 0.5) * voxel_m, (bottom_m + top_m) / 2])
    half = np.column_stack([np.full((lo.shape[0], 2), voxel_m / 2), (top_m - bottom_m) / 2])
    return Boxes(centres_m, half)


def frame0_scene(
    seen: Embodiment,
    q0: np.ndarray | None,
    depth0_m: np.ndarray,
    camera: PinholeCamera,
    plan: ToolPlan | None,
    settings: CollisionSettings,
    *,
    workcell: Workcell | None = None,
    object_points_m: np.ndarray | None = None,
) -> Frame0Scene:
    """Obstacles from frame-0 depth, without the seen robot (at `q0`, when known), the known
    `workcell` and the object the `plan`'s gripper closes on or that lies within
    `object_radius_m` of `object_points_m` (K, 3; base frame, m)."""
    points = depth_points(depth0_m, camera)
    keep = (np.linalg.norm(points, axis=1) <= settings.reach_m) & (
        points[:, 2] >= settings.table_clearance_m
    )
    cells = voxel_cells(points[keep], settings.voxel_m, settings.min_points)
    robot = (
        robot_cells(seen, q0, cells, settings, workcell)
        if q0 is not None
        else np.zeros(cells.shape[0], dtype=bool)
    )
    grasps = grasp_points(plan, settings.grasp_drop) if plan is not None else np.zeros((0, 3))
    if object_points_m is not None:
        grasps = np.concatenate([grasps, np.asarray(object_points_m, float).reshape(-1, 3)])
    grasped = near_any(cells, settings.voxel_m, grasps, settings.object_radius_m) & ~robot
    scene = ~robot & ~grasped
    stats = {
        "source": "frame-0 depth",
        "points": int(points.shape[0]),
        "points_in_reach": int(keep.sum()),
        "voxel_m": settings.voxel_m,
        "voxels": int(cells.shape[0]),
        "robot_voxels": int(robot.sum()),
        "grasped_voxels": int(grasped.sum()),
        "obstacle_voxels": int(scene.sum()),
        "grasp_points_m": grasps.tolist(),
    }
    return Frame0Scene(
        obstacles=carved_columns(cells[scene], settings.voxel_m, depth0_m, camera),
        grasped=carved_columns(cells[grasped], settings.voxel_m, depth0_m, camera),
        stats=stats,
    )
