"""Kabsch, RANSAC Kabsch, the rigid top-K filter and scale/shift depth alignment on known answers."""

from __future__ import annotations

import cv2
import numpy as np

from tcidm_core.perception.solve.rigid import (
    apply,
    fit_scale_shift,
    kabsch,
    ransac_kabsch,
    rigid_top_k,
)


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    R, _ = cv2.Rodrigues(rng.normal(size=3) * 0.8)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = rng.normal(size=3) * 0.3
    return T


def _angle_deg(A: np.ndarray, B: np.ndarray) -> float:
    R = A[:3, :3].T @ B[:3, :3]
    return float(np.rad2deg(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def test_kabsch_recovers_an_exact_rigid_motion() -> None:
    rng = np.random.default_rng(0)
    T = _random_pose(rng)
    src = rng.normal(size=(20, 3)) * 0.05
    est = kabsch(src, apply(T, src))
    np.testing.assert_allclose(est, T, atol=1e-10)


def test_kabsch_never_returns_a_reflection() -> None:
    rng = np.random.default_rng(1)
    src = rng.normal(size=(10, 3))
    dst = src * np.array([1.0, 1.0, -1.0])  # a mirror image: best proper rotation, det +1
    assert np.linalg.det(kabsch(src, dst)[:3, :3]) > 0.999


def test_ransac_kabsch_rejects_moving_fingers_and_noise() -> None:
    rng = np.random.default_rng(2)
    T = _random_pose(rng)
    palm = rng.normal(size=(40, 3)) * 0.03
    dst = apply(T, palm) + rng.normal(scale=0.0005, size=palm.shape)
    dst[:12] += rng.normal(scale=0.03, size=(12, 3))  # 30 % outliers (fingers, slid tracks)
    est, inliers = ransac_kabsch(palm, dst, threshold_m=0.003, rng=rng)
    assert np.linalg.norm(est[:3, 3] - T[:3, 3]) < 0.001
    assert _angle_deg(est, T) < 0.5
    assert not inliers[:12].any() and inliers[12:].mean() > 0.9
    plain = kabsch(palm, dst)
    assert _angle_deg(plain, T) > 3 * _angle_deg(est, T)


def test_rigid_top_k_keeps_the_consistent_tracks() -> None:
    rng = np.random.default_rng(3)
    T = _random_pose(rng)
    prev = rng.normal(size=(30, 3)) * 0.05
    curr = apply(T, prev)
    curr[:5] += 0.02 * rng.normal(size=(5, 3))
    kept = rigid_top_k(prev, curr, k=10)
    assert len(kept) == 10 and not set(kept.tolist()) & set(range(5))


def test_scale_shift_fit_recovers_the_affine_map_despite_outliers() -> None:
    rng = np.random.default_rng(4)
    metric = rng.uniform(0.5, 2.0, 5000)
    rel = (metric - 0.3) / 2.5 + rng.normal(scale=0.0005, size=metric.shape)
    rel[:500] = rng.uniform(0, 1, 500)  # moving pixels and depth-edge smear
    s, d = fit_scale_shift(rel, metric)
    assert abs(s - 2.5) < 0.01 and abs(d - 0.3) < 0.01


def test_relative_camera_poses_are_scaled_and_aligned_to_the_known_first_pose() -> None:
    from tcidm_core.camera import PinholeCamera
    from tcidm_core.perception.depth.alignment import as_seen_by_first_camera
    from tcidm_core.perception.pipeline import moving_cameras

    rng = np.random.default_rng(5)
    truth = [_random_pose(rng) for _ in range(4)]
    cam0 = PinholeCamera.from_fovy(64, 48, 50.0, truth[0])
    # A reconstruction in its own frame and at 1/3 of the metric scale.
    frame = _random_pose(rng)
    rel = [frame @ T for T in truth]
    for T in rel:
        T[:3, 3] /= 3.0
    cams = moving_cameras(cam0, np.stack(rel), scale=3.0)
    for cam, T in zip(cams, truth):
        np.testing.assert_allclose(cam.T_base_camera, T, atol=1e-9)
    # Tool poses as the first camera would see them project where each frame's camera sees them.
    tcp = np.stack([_random_pose(rng) for _ in range(4)])
    seen = as_seen_by_first_camera(cams, tcp)
    pts = rng.normal(scale=0.05, size=(6, 3))
    for cam, T, S in zip(cams, tcp, seen):
        uv_true, z_true = cam.project(pts @ T[:3, :3].T + T[:3, 3])
        uv_seen, z_seen = cams[0].project(pts @ S[:3, :3].T + S[:3, 3])
        np.testing.assert_allclose(uv_seen, uv_true, atol=1e-9)
        np.testing.assert_allclose(z_seen, z_true, atol=1e-9)
