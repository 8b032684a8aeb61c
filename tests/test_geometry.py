"""The batched pose differences agree with mink's SO(3) logarithm."""

from __future__ import annotations

import numpy as np
from mink.lie import SE3, SO3

from tcidm_core.geometry import pose_errors, rotation_angle_rad


def test_rotation_angle_is_the_norm_of_minks_log_for_each_pose_of_a_batch() -> None:
    a = [SE3.sample_uniform().as_matrix() for _ in range(20)]
    b = [SE3.sample_uniform().as_matrix() for _ in range(20)]
    angles = rotation_angle_rad(np.stack(a), np.stack(b))
    for Ta, Tb, angle in zip(a, b, angles, strict=True):
        log = SO3.from_matrix(Ta[:3, :3].T @ Tb[:3, :3]).log()
        assert abs(angle - np.linalg.norm(log)) < 1e-6


def test_pose_errors_split_a_known_offset_into_metres_and_radians() -> None:
    T = np.eye(4)
    T_moved = np.eye(4)
    T_moved[:3, :3] = SO3.exp(np.array([0.0, 0.0, 0.3])).as_matrix()
    T_moved[:3, 3] = [0.03, -0.04, 0.0]
    dp, dr = pose_errors(np.stack([T, T]), np.stack([T, T_moved]))
    np.testing.assert_allclose(dp, [0.0, 0.05], atol=1e-12)
    np.testing.assert_allclose(dr, [0.0, 0.3], atol=1e-7)
