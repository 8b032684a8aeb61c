"""The `[limits]` table of an embodiment TOML: joint accelerations and jerks, per arm.

Joint ranges and velocities come from the robot's URDF (or the plugin's datasheet constants);
accelerations, which URDFs do not carry, and jerks where the maker publishes them are declared
per arm, one value per joint in the arm's joint order:

    [limits.arm]
    acceleration_rad_s2 = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    jerk_rad_s3 = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]   # optional

`acceleration_rad_s2` is required for every arm: a plan is retimed within it (`ik/retime.py`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tcidm_core.errors import ConfigError
from tcidm_core.validate import finite_number

KEYS = ("acceleration_rad_s2", "jerk_rad_s3")


@dataclass(frozen=True)
class RateLimits:
    """Accelerations (rad/s^2) and, if declared for every arm, jerks (rad/s^3) per joint."""

    acceleration: np.ndarray
    jerk: np.ndarray | None


def rate_limits(
    table: dict[str, Any], arms: Sequence[tuple[str, tuple[str, ...]]], embodiment: str
) -> RateLimits:
    """Read `[limits]` for `arms` ((arm name, joint names) in the embodiment's joint order)."""
    arm_names = [name for name, _ in arms]
    unknown = sorted(set(table) - set(arm_names))
    if unknown:
        raise ConfigError(
            f"[limits]: unknown arm table(s) {unknown} for {embodiment}; valid arms: {arm_names}"
        )
    acceleration: list[float] = []
    jerk: list[float] | None = []
    for arm, joints in arms:
        if not joints:  # e.g. a floating hand: nothing to limit
            continue
        where = f"[limits.{arm}]"
        sub = table.get(arm)
        if not isinstance(sub, dict):
            raise ConfigError(
                f"{where}.acceleration_rad_s2: required for {embodiment}, one positive value "
                f"(rad/s^2) per joint {list(joints)} from the maker's datasheet"
            )
        bad_keys = sorted(set(sub) - set(KEYS))
        if bad_keys:
            raise ConfigError(f"{where}: unknown key(s) {bad_keys}; valid keys are {list(KEYS)}")
        acceleration += _per_joint(
            sub.get("acceleration_rad_s2"),
            f"{where}.acceleration_rad_s2",
            joints,
            "rad/s^2",
            embodiment,
            required=True,
        )
        arm_jerk = sub.get("jerk_rad_s3")
        if arm_jerk is None:
            jerk = None
        else:
            values = _per_joint(arm_jerk, f"{where}.jerk_rad_s3", joints, "rad/s^3", embodiment)
            if jerk is not None:
                jerk += values
    return RateLimits(np.array(acceleration), None if jerk is None else np.array(jerk))


def _per_joint(
    value: Any,
    where: str,
    joints: tuple[str, ...],
    unit: str,
    embodiment: str,
    required: bool = False,
) -> list[float]:
    expected = f"one positive value ({unit}) per joint {list(joints)}"
    if value is None and required:
        raise ConfigError(
            f"{where}: required for {embodiment}, {expected} from the maker's datasheet"
        )
    ok = isinstance(value, list) and len(value) == len(joints)
    ok = ok and all(finite_number(v) and v > 0 for v in value)
    if not ok:
        raise ConfigError(f"{where}: expected {expected}, got {value!r}")
    return [float(v) for v in value]
