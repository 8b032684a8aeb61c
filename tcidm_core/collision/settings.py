"""`[collision]` settings: what the collision check of a JointPlan looks at and how strict it is."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from tcidm_core.errors import ConfigError


@dataclass(frozen=True)
class CollisionSettings:
    """Collision check of every emitted JointPlan (self, table, frame-0 scene); lengths in metres."""

    check: bool = True
    """Run the check at all."""
    fail: bool = False
    """A collision is an error (exit code 2, nothing written) instead of a flagged waypoint."""
    tolerance_m: float = 0.001
    """Penetrations up to this depth are not collisions (mesh hulls touching at 0)."""
    voxel_m: float = 0.02
    """Edge of the voxels the frame-0 depth points are binned into."""
    min_points: int = 4
    """Voxels holding fewer depth points are noise."""
    robot_margin_m: float = 0.03
    """Voxels within this distance of the seen robot's geoms at q0 are the robot itself."""
    object_radius_m: float = 0.06
    """Voxels within this distance of the TCP where the gripper closes are the grasped object."""
    grasp_drop: float = 0.2
    """The gripper closes where its normalised aperture falls this far below its last peak."""
    table_clearance_m: float = 0.01
    """Depth points lower than this above the table top (z = 0) are the table, checked as a box."""
    reach_m: float = 1.3
    """Depth points farther than this from the base origin are out of reach and dropped."""

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> CollisionSettings:
        """Settings from the config's `[collision]` table, with a specific error per bad key."""
        kinds = {f.name: type(f.default) for f in fields(cls)}
        unknown = sorted(set(table) - set(kinds))
        if unknown:
            raise ConfigError(
                f"[collision]: unknown key(s) {unknown}; valid keys are {sorted(kinds)}"
            )
        values: dict[str, Any] = {}
        for key, value in table.items():
            kind = kinds[key]
            if kind is bool:
                if not isinstance(value, bool):
                    raise ConfigError(f"[collision].{key}: expected true or false, got {value!r}")
            elif kind is int:
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise ConfigError(
                        f"[collision].{key}: expected a positive integer, got {value!r}"
                    )
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
                raise ConfigError(f"[collision].{key}: expected a number >= 0, got {value!r}")
            values[key] = float(value) if kind is float else value
        settings = cls(**values)
        if settings.voxel_m <= 0:
            raise ConfigError(f"[collision].voxel_m: expected > 0 m, got {settings.voxel_m}")
        return settings
