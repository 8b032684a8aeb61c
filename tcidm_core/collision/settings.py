"""`[collision]` settings: what the collision check of a JointPlan looks at and how strict it is."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tcidm_core.errors import ConfigError
from tcidm_core.schema import parse_table

METRES = {"min": 0}


@dataclass(frozen=True)
class CollisionSettings:
    """Collision check of every emitted JointPlan (self, table, frame-0 scene); lengths in metres."""

    check: bool = True
    """Run the check at all."""
    fail: bool = False
    """A collision is an error (exit code 2, nothing written) instead of a flagged waypoint."""
    effector_at_plan: bool = True
    """Pose the effector's joints at each waypoint's commands (the plan's gripper aperture, a
    hand's retargeted fingers; `effector_pose.py`); false: at `home` (an open gripper)."""
    tolerance_m: float = field(default=0.001, metadata=METRES)
    """Penetrations up to this depth are not collisions (mesh hulls touching at 0)."""
    voxel_m: float = field(default=0.02, metadata=METRES)
    """Edge of the voxels the frame-0 depth points are binned into."""
    min_points: int = field(default=4, metadata={"min": 1})
    """Voxels holding fewer depth points are noise."""
    robot_margin_m: float = field(default=0.03, metadata=METRES)
    """Voxels within this distance of the seen robot's geoms at q0 are the robot itself."""
    object_radius_m: float = field(default=0.06, metadata=METRES)
    """Voxels within this distance of the TCP where the gripper closes are the grasped object."""
    grasp_drop: float = field(default=0.2, metadata=METRES)
    """The gripper closes where its normalised aperture falls this far below its last peak."""
    table_clearance_m: float = field(default=0.01, metadata=METRES)
    """Depth points lower than this above the table top (z = 0) are the table, checked as a box."""
    reach_m: float = field(default=1.3, metadata=METRES)
    """Depth points farther than this from the base origin are out of reach and dropped."""

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> CollisionSettings:
        """Settings from the config's `[collision]` table, with a specific error per bad key."""
        settings = parse_table(cls, table, "[collision]")
        if settings.voxel_m <= 0:
            raise ConfigError(f"[collision].voxel_m: expected > 0 m, got {settings.voxel_m:g}")
        return settings
