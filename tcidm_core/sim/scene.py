"""Scenes composed in code with `mujoco.MjSpec`: a table, lights, cameras and task objects.

The robot base frame is the world frame; the table top is the plane z = 0 in front of the robot.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from tcidm_core.sim.view import PREFIX, check_reserved_cameras, look_at_quat

TABLE_CENTER_XY = (0.55, 0.0)
TABLE_SIZE_XY = (0.9, 1.2)


SHAPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


@dataclass(frozen=True)
class Box:
    """A box object: half extents (m), position (m), colour; free-floating when `mass_kg` > 0.

    `shape` "cylinder" (vertical) uses half_size_m = (radius, radius, half height), "sphere"
    (r, r, r): the half extents stay the object's bounding box."""

    name: str
    half_size_m: tuple[float, float, float]
    pos_m: tuple[float, float, float]
    rgba: tuple[float, float, float, float] = (0.85, 0.15, 0.1, 1.0)
    mass_kg: float = 0.0
    friction: float = 1.0
    yaw_rad: float = 0.0
    shape: str = "box"

    @property
    def geom_size(self) -> list[float]:
        """MuJoCo's `size` of the geom (box: half extents; cylinder: radius, half height)."""
        hx, _, hz = self.half_size_m
        if self.shape == "cylinder":
            return [hx, hz, 0.0]
        if self.shape == "sphere":
            return [hx, 0.0, 0.0]
        return list(self.half_size_m)


@dataclass(frozen=True)
class Marker:
    """A visual-only disc on the table (e.g. a place target)."""

    name: str
    pos_m: tuple[float, float, float]
    radius_m: float = 0.03
    rgba: tuple[float, float, float, float] = (0.1, 0.7, 0.2, 0.5)


@dataclass(frozen=True)
class Camera:
    """A camera looking from `pos_m` at `target_m` (world frame), vertical field of view in deg;
    core cameras are named `tcidm/<role>` (`tcidm_core.sim.view.PREFIX`)."""

    name: str
    pos_m: tuple[float, float, float]
    target_m: tuple[float, float, float]
    fovy_deg: float = 50.0


FRONT_CAMERA = PREFIX + "front"
SIDE_CAMERA = PREFIX + "side"
DEFAULT_CAMERAS = (
    Camera(FRONT_CAMERA, pos_m=(1.55, 0.45, 0.95), target_m=(0.3, 0.0, 0.25), fovy_deg=55.0),
    Camera(SIDE_CAMERA, pos_m=(0.6, -1.4, 0.6), target_m=(0.5, 0.0, 0.15)),
)


def compose_scene(
    robot: mujoco.MjSpec,
    objects: Sequence[Box] = (),
    markers: Sequence[Marker] = (),
    cameras: Sequence[Camera] = DEFAULT_CAMERAS,
    timestep_s: float = 0.002,
) -> mujoco.MjSpec:
    """Add floor, table, lights, cameras and objects to `robot` (modified and returned).

    Keyframes are removed: the free joints of objects change the state size. Replay sets the
    initial state by joint name instead. The robot's own cameras are kept; a camera of the
    robot named with the core's prefix `tcidm/` is a `ConfigError`.
    """
    spec = robot
    check_reserved_cameras(spec, f"robot model {spec.modelname!r}")
    for key in list(spec.keys):
        spec.delete(key)
    spec.option.timestep = timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    world = spec.worldbody
    checker = spec.add_texture(
        name="scene_floor_tex",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.25, 0.27, 0.3],
        rgb2=[0.32, 0.34, 0.37],
        width=256,
        height=256,
    )
    spec.add_material(name="scene_floor_mat", texrepeat=[6, 6], textures=["", "scene_floor_tex"])
    del checker
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.1],
        pos=[0, 0, -0.75],
        material="scene_floor_mat",
    )
    cx, cy = TABLE_CENTER_XY
    sx, sy = TABLE_SIZE_XY
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[sx / 2, sy / 2, 0.375],
        pos=[cx, cy, -0.375],
        rgba=[0.62, 0.5, 0.38, 1],
        friction=[1.0, 0.005, 0.0001],
    )
    world.add_light(name="key_light", pos=[0.8, -0.6, 2.2], dir=[-0.2, 0.3, -1], castshadow=True)
    world.add_light(name="fill_light", pos=[-0.6, 0.8, 2.0], dir=[0.3, -0.3, -1], diffuse=[0.4] * 3)
    for cam in cameras:
        pos = np.asarray(cam.pos_m, dtype=np.float64)
        world.add_camera(
            name=cam.name,
            pos=pos,
            quat=look_at_quat(pos, np.asarray(cam.target_m, dtype=np.float64)),
            fovy=cam.fovy_deg,
        )
    for box in objects:
        quat = [np.cos(box.yaw_rad / 2), 0.0, 0.0, np.sin(box.yaw_rad / 2)]
        if box.mass_kg > 0:
            body = world.add_body(name=box.name, pos=list(box.pos_m), quat=quat)
            body.add_freejoint(name=f"{box.name}_free")
            body.add_geom(
                name=f"{box.name}_geom",
                type=SHAPES[box.shape],
                size=box.geom_size,
                rgba=list(box.rgba),
                mass=box.mass_kg,
                friction=[box.friction, 0.01, 0.001],
                condim=4,
            )
        else:
            world.add_geom(
                name=box.name,
                type=SHAPES[box.shape],
                size=box.geom_size,
                pos=list(box.pos_m),
                quat=quat,
                rgba=list(box.rgba),
            )
    for marker in markers:
        world.add_geom(
            name=marker.name,
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[marker.radius_m, 0.0005, 0],
            pos=list(marker.pos_m),
            rgba=list(marker.rgba),
            contype=0,
            conaffinity=0,
        )
    return spec
