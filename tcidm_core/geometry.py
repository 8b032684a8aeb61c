"""Pose differences shared by the core: rotation angles and position errors of SE(3) poses.

Rotations are 3x3 matrices (or 4x4 homogeneous poses), batched over any leading axes; angles in
radians, positions in the poses' own units (metres everywhere in tcidm). Exponential and
logarithm maps come from `mink.lie` (single poses) or OpenCV's `Rodrigues`; this module holds
only the batched angle, written once.
"""

from __future__ import annotations

import numpy as np


def rotation_angle_rad(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between `R_a` and `R_b` (..., 3, 3), i.e. of R_a^T R_b."""
    R_a = np.asarray(R_a, dtype=np.float64)[..., :3, :3]
    R_b = np.asarray(R_b, dtype=np.float64)[..., :3, :3]
    trace = np.einsum("...ji,...ji->...", R_a, R_b)  # trace(R_a^T R_b)
    return np.asarray(np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0)))


def pose_errors(T_a: np.ndarray, T_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error (m) and rotation angle (rad) between poses `T_a` and `T_b` (..., 4, 4)."""
    T_a = np.asarray(T_a, dtype=np.float64)
    T_b = np.asarray(T_b, dtype=np.float64)
    dp = np.linalg.norm(T_a[..., :3, 3] - T_b[..., :3, 3], axis=-1)
    return np.asarray(dp), rotation_angle_rad(T_a, T_b)
