"""Base placement of an arm (`[mount]`): where its root body stands in the world frame; and
where an effector sits on an arm's flange.

The world (workcell) frame is the one an embodiment's `T_base_tcp` targets are expressed in; a
base is placed by a position (m, world frame) and a yaw (deg, about world z), never tilted.
`BaseMount` is the `[mount]` table of a one-arm plugin (`EmbodimentEntry.tables`); a plugin with
several arms builds its own table from `position_field` / `yaw_field` (one pair per arm, e.g.
`left_pos_m`, `left_yaw_deg`) and makes a `BaseMount` per arm. `T_world_base` is the 4x4 pose (for
a URDF's root joint, or to move targets); `place_body` sets an MjSpec body (the arm's root) there.

`FlangeMount` is the `[mount]` table of a plugin that puts a gripper or hand on an arm's flange:
a yaw about the flange's z (deg) and an adapter plate's thickness (m); a plugin subclasses it to
set its own default yaw (and to add keys), and `T_flange_mount` is the effector's mounting frame
in the flange frame (attach the effector there, `tcidm_core.arm_model.attach_effector`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from tcidm_core.errors import TcidmError
from tcidm_core.schema import parse_table

POSITION_LIMIT_M = 100.0
"""Bound on each coordinate of a base position (m): a workcell, not a unit slip (mm for m)."""
YAW_LIMIT_DEG = 360.0
"""Bound on a base yaw (deg): one turn either way."""


class UnknownBodyError(TcidmError):
    """A body name does not match any body of the MuJoCo model (spec)."""


def position_field(default: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Any:
    """A schema field for a base position `[x, y, z]` (m, world frame), each in +-100 m."""
    limits = {"length": 3, "min": -POSITION_LIMIT_M, "max": POSITION_LIMIT_M}
    return field(default=tuple(float(v) for v in default), metadata=limits)


def yaw_field(default: float = 0.0) -> Any:
    """A schema field for a base yaw about world z (deg), in [-360, 360]."""
    return field(default=float(default), metadata={"min": -YAW_LIMIT_DEG, "max": YAW_LIMIT_DEG})


@dataclass(frozen=True)
class BaseMount:
    """`[mount]`: the arm base's position in the world frame (m) and its yaw about world z (deg).

    The default is the identity: the base frame is the world frame.
    """

    pos_m: tuple[float, ...] = position_field()
    yaw_deg: float = yaw_field()

    @classmethod
    def from_table(cls, table: Any, where: str = "[mount]") -> BaseMount:
        """The placement from a TOML table; a wrong key or value is a one-line `ConfigError`."""
        return parse_table(cls, table, where)

    @property
    def quat_wxyz(self) -> np.ndarray:
        """The base orientation in the world frame, a unit quaternion (w, x, y, z)."""
        half = np.deg2rad(self.yaw_deg) / 2.0
        return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


PLATE_LIMIT_M = 0.2
"""Bound on an adapter plate's thickness (m)."""


@dataclass(frozen=True)
class FlangeMount:
    """`[mount]` of an effector on a flange: `yaw_deg` about the flange's z (deg), then an adapter
    plate `offset_m` thick along it (m, in [0, 0.2]). Subclass it to change the default yaw."""

    yaw_deg: float = yaw_field()
    offset_m: float = field(default=0.0, metadata={"min": 0.0, "max": PLATE_LIMIT_M})

    @classmethod
    def from_table(cls, table: Any, where: str = "[mount]") -> Any:
        """The mounting from a TOML table (an instance of `cls`); a wrong key or value is a
        one-line `ConfigError` that lists the valid keys."""
        return parse_table(cls, table, where)

    @property
    def T_flange_mount(self) -> np.ndarray:
        """The effector's mounting frame in the flange frame (4x4, m)."""
        T = _yaw(self.yaw_deg)
        T[2, 3] = self.offset_m
        return T


def _yaw(deg: float) -> np.ndarray:
    """A 4x4 rotation of `deg` degrees about z."""
    yaw = np.deg2rad(deg)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    return T


def T_world_base(mount: BaseMount) -> np.ndarray:
    """The base frame in the world frame (4x4, m): a rotation of `yaw_deg` about world z, then
    the translation `pos_m`. Maps base-frame points to world points."""
    T = _yaw(mount.yaw_deg)
    T[:3, 3] = np.asarray(mount.pos_m, dtype=np.float64)
    return T


def place_body(spec: mujoco.MjSpec, body: str, mount: BaseMount) -> mujoco.MjsBody:
    """Set the pose of `spec`'s body `body` (the arm's root, a child of the world body) to
    `mount`: its `pos` (m) and `quat` (wxyz) in its parent's frame, replacing what they were.
    Returns the body; an unknown name is an `UnknownBodyError` naming the valid bodies."""
    placed = spec.body(body)
    if placed is None:
        valid = [b.name for b in spec.bodies if b.name != "world"]
        raise UnknownBodyError(f"place_body: no body {body!r} in the model; valid: {valid}")
    placed.pos = np.asarray(mount.pos_m, dtype=np.float64)
    placed.quat = mount.quat_wxyz
    return placed
