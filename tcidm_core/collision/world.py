"""The MuJoCo model the check runs in: the robot, the table and static obstacle boxes.

Static obstacles are mocap bodies, each with its own weld id (not the world's). Their geoms have
contype 0 and every conaffinity bit: they collide with any robot geom that collides at all, never
with each other. MuJoCo never collides two static bodies, so the robot's base link (welded to the
world) is not checked against them: it does not move, and near it frame 0 shows the robot itself.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from tcidm_core.collision.obstacles import Boxes
from tcidm_core.sim.scene import TABLE_CENTER_XY, TABLE_SIZE_XY

TABLE_BODY = "table"
SCENE_BODY = "frame0_scene"
GRASPED_BODY = "grasped_object"
TABLE_HALF_HEIGHT_M = 0.375
"""As in `tcidm_core.sim.scene`: the table top is the plane z = 0."""
ALL_BITS = (1 << 31) - 1


@dataclass(frozen=True)
class Workcell:
    """Known objects of a task's scene beside the table (e.g. the xylophone): `add(spec)` adds
    them to a robot's spec; every geom it adds is named `{prefix}...`. The check collides the
    plan with them, and frame-0 voxels within `[collision].robot_margin_m` of them are theirs,
    not obstacles."""

    name: str
    add: Callable[[mujoco.MjSpec], None]
    prefix: str


def add_boxes(
    spec: mujoco.MjSpec, body: str, boxes: Boxes, margin_m: float = 0.0
) -> mujoco.MjsBody:
    """A static (mocap) body `body` holding `boxes` as collision-only geoms `{body}/{k}`."""
    parent = spec.worldbody.add_body(name=body, mocap=True)
    for k, (centre, half) in enumerate(zip(boxes.centres_m, boxes.half_m, strict=True)):
        parent.add_geom(
            name=f"{body}/{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half.tolist(),
            pos=centre.tolist(),
            contype=0,
            conaffinity=ALL_BITS,
            margin=margin_m,
            group=4,
            rgba=[0.9, 0.3, 0.1, 0.4],
        )
    return parent


def table_box() -> Boxes:
    """The table of `tcidm_core.sim.scene` as one box (top face at z = 0)."""
    (cx, cy), (sx, sy) = TABLE_CENTER_XY, TABLE_SIZE_XY
    return Boxes(
        np.array([[cx, cy, -TABLE_HALF_HEIGHT_M]]),
        np.array([[sx / 2, sy / 2, TABLE_HALF_HEIGHT_M]]),
    )


def robot_data_at(
    model: mujoco.MjModel, joint_names: tuple[str, ...]
) -> tuple[mujoco.MjData, np.ndarray]:
    """Data at the model's `home` keyframe (effector joints stay there) and the qpos addresses of
    `joint_names`."""
    data = mujoco.MjData(model)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key >= 0:
        mujoco.mj_resetDataKeyframe(model, data, key)
    qadr = np.array([model.joint(name).qposadr[0] for name in joint_names], dtype=int)
    return data, qadr


def body_name(model: mujoco.MjModel, geom: int) -> str:
    return str(model.body(int(model.geom_bodyid[geom])).name)
