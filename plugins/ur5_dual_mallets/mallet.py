"""An authored xylophone mallet for a robot flange: adapter disc, handle, spherical head.

Sizes (m) are those of a common concert xylophone mallet (rattan or birch handle of about 10 mm,
rubber or phenolic head of 25-32 mm), the handle shortened for a robot: adapter 63 mm across
(the ISO 9409-1-50-4-M6 flange of the UR5), handle 0.20 m, head 30 mm. All along the flange z axis.
"""

from __future__ import annotations

import mujoco
import numpy as np

ADAPTER_RADIUS_M = 0.0315
ADAPTER_LENGTH_M = 0.012
HANDLE_RADIUS_M = 0.006
HANDLE_LENGTH_M = 0.20
HEAD_RADIUS_M = 0.015
TOOL_LENGTH_M = ADAPTER_LENGTH_M + HANDLE_LENGTH_M + HEAD_RADIUS_M
"""Flange to the head centre (the TCP) along the flange z axis."""


def T_flange_tcp() -> np.ndarray:
    """The TCP in the flange (`tool0`) frame: the head centre, flange axes (4x4, m)."""
    T = np.eye(4)
    T[2, 3] = TOOL_LENGTH_M
    return T


def _checker_material(spec: mujoco.MjSpec, name: str, rgb1: list[float], rgb2: list[float]) -> str:
    """A cube-mapped checker material (yarn-wound head, taped handle): texture to track."""
    spec.add_texture(
        name=f"{name}_tex",
        type=mujoco.mjtTexture.mjTEXTURE_CUBE,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=rgb1,
        rgb2=rgb2,
        width=64,
        height=64,
    )
    textures = [""] * 10
    textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = f"{name}_tex"
    spec.add_material(name=name, textures=textures, texrepeat=[2, 2])
    return name


PALETTES = {
    "left/": ([0.55, 0.08, 0.08], [0.95, 0.9, 0.75], [0.9, 0.6, 0.2]),
    "right/": ([0.1, 0.15, 0.5], [0.9, 0.85, 0.7], [0.3, 0.75, 0.35]),
}
"""Head checker colours and handle tape colour per mallet: the two mallets look different, so a
tracker cannot take one for the other when they pass close by."""


def add_mallet(spec: mujoco.MjSpec, flange: mujoco.MjsBody, prefix: str) -> mujoco.MjsBody:
    """Add body `<prefix>mallet` with the mallet's geoms (`<prefix>mallet_*`) to the flange."""
    head1, head2, tape = PALETTES.get(prefix, PALETTES["right/"])
    head_mat = _checker_material(spec, f"{prefix}mallet_head_mat", head1, head2)
    grip_mat = _checker_material(spec, f"{prefix}mallet_grip_mat", [0.15, 0.15, 0.15], tape)
    body = flange.add_body(name=f"{prefix}mallet")
    body.add_geom(
        name=f"{prefix}mallet_adapter",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[ADAPTER_RADIUS_M, 0.5 * ADAPTER_LENGTH_M, 0],
        pos=[0, 0, 0.5 * ADAPTER_LENGTH_M],
        material=grip_mat,
        mass=0.15,
        contype=0,
        conaffinity=0,
    )
    # Its collision shape: a bounding sphere (exact distances; disc-disc distances are not).
    body.add_geom(
        name=f"{prefix}mallet_adapter_collision",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[ADAPTER_RADIUS_M, 0, 0],
        pos=[0, 0, 0.5 * ADAPTER_LENGTH_M],
        group=3,
        density=0.0,
    )
    z0 = ADAPTER_LENGTH_M
    z1 = TOOL_LENGTH_M - HEAD_RADIUS_M
    body.add_geom(
        name=f"{prefix}mallet_handle",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, z0 + HANDLE_RADIUS_M, 0, 0, z1 - HANDLE_RADIUS_M],
        size=[HANDLE_RADIUS_M, 0, 0],
        material=grip_mat,
        mass=0.03,
    )
    body.add_geom(
        name=f"{prefix}mallet_head",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[HEAD_RADIUS_M, 0, 0],
        pos=[0, 0, TOOL_LENGTH_M],
        material=head_mat,
        mass=0.03,
        friction=[0.6, 0.005, 0.0001],
    )
    return body
