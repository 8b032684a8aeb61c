"""MuJoCo 4 compatibility of metaworld 3.1.1 (written for MuJoCo 3.3).

Under MuJoCo 4 a weld's `eq_data` row is 12 wide; `SawyerMocapBase.reset_mocap_welds` assigns an
11-value row and raises `ValueError` when an environment is built. The shim writes the same weld
by slot: anchor 0 (slots 0-2), relative pose identity (slots 3-5 position, 6-9 quaternion wxyz
as Meta-World writes it, -1 0 0 0) and torque scale 5.0 (slot 10); the remaining slots keep their
compiled values. Nothing else of Meta-World is changed.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

WELD_RELPOSE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
"""Anchor (3), relative position (3) and quaternion (4) that Meta-World's mocap weld uses."""
WELD_TORQUE_SCALE = 5.0
TORQUE_SCALE_SLOT = 10


def reset_mocap_welds(model: mujoco.MjModel) -> None:
    """Meta-World's mocap weld reset, slot by slot (any `eq_data` width >= 11)."""
    if model.nmocap == 0:
        return
    for i in range(model.neq):
        if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
            model.eq_data[i, : WELD_RELPOSE.size] = WELD_RELPOSE
            model.eq_data[i, TORQUE_SCALE_SLOT] = WELD_TORQUE_SCALE


def _reset_mocap_welds(env: object) -> None:
    reset_mocap_welds(env.model)  # type: ignore[attr-defined]


ORIGINAL: dict[str, Callable[..., None]] = {}
"""Meta-World's own `reset_mocap_welds`, kept when the shim replaces it (tests call it)."""


def install_shim() -> None:
    """Replace `SawyerMocapBase.reset_mocap_welds` by the slot-wise reset (idempotent)."""
    from metaworld.sawyer_xyz_env import SawyerMocapBase

    if "reset_mocap_welds" not in ORIGINAL:
        ORIGINAL["reset_mocap_welds"] = SawyerMocapBase.reset_mocap_welds
    SawyerMocapBase.reset_mocap_welds = _reset_mocap_welds  # type: ignore[method-assign,assignment]
