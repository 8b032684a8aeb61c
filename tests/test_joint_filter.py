"""The joint-space constant-velocity Kalman filter behind the frame-0-depth arm fit."""

from __future__ import annotations

import numpy as np

from tcidm_core.perception.solve.joint_filter import JointFilter


def _run(noise_rad: np.ndarray, info: np.ndarray | None, frames: int = 120):
    """A 2-joint arm moving at constant velocity, measured with per-joint noise `noise_rad`
    (information `info`, or none at all): the filter's and the raw measurements' errors."""
    dt, v_true = 1 / 30, np.array([0.6, -0.3])
    rng = np.random.default_rng(0)
    f = JointFilter(np.zeros(2), dt, accel_rad_s2=0.5, velocity0_rad_s=1.0)
    err_filter, err_raw = [], []
    for k in range(1, frames + 1):
        q_true = v_true * k * dt
        q_pred, info_pred = f.predict()
        z = q_true + rng.normal(0.0, 1.0, 2) * noise_rad
        # The fit's answer: the information-weighted mean of prediction and measurement.
        if info is None:
            q = q_pred
        else:
            q = np.linalg.solve(info_pred + info, info_pred @ q_pred + info @ z)
        f.update(q_pred, q, info)
        err_filter.append(np.abs(f.q - q_true))
        err_raw.append(np.abs(z - q_true))
    return np.array(err_filter), np.array(err_raw), f


def test_filter_averages_noisy_fits_and_learns_the_velocity() -> None:
    noise = np.array([0.02, 0.02])
    err_filter, err_raw, f = _run(noise, np.diag(1 / noise**2))
    late = slice(60, None)
    assert err_filter[late].mean() < 0.5 * err_raw[late].mean(), (
        err_filter[late].mean(),
        err_raw[late].mean(),
    )
    assert np.allclose(f.v, [0.6, -0.3], atol=0.1), f.v


def test_a_direction_never_measured_keeps_its_prediction_and_grows_uncertain() -> None:
    """Joint 1 is measured, joint 2 never is (zero information in its direction)."""
    noise = np.array([0.01, 1.0])
    info = np.diag([1 / 0.01**2, 0.0])
    err_filter, _, f = _run(noise, info, frames=60)
    assert err_filter[-1, 0] < 0.02
    # Joint 2 moved 0.6 rad unseen: the filter, starting at rest, cannot know it...
    assert err_filter[-1, 1] > 0.3
    # ...and says so: its standard deviation grew far beyond joint 1's.
    sd = np.sqrt(np.diag(f.P))
    assert sd[1] > 20 * sd[0], sd


def test_frames_without_a_fit_leave_the_prediction_standing() -> None:
    f = JointFilter(np.zeros(3), 0.1, accel_rad_s2=1.0, velocity0_rad_s=0.5)
    f.v = np.array([1.0, 0.0, -1.0])
    q_pred, _ = f.predict()
    f.update(q_pred, q_pred, None)
    assert np.allclose(f.q, [0.1, 0.0, -0.1])
    assert np.all(np.diag(f.P) > 0)


def test_smoothing_over_the_whole_sequence_beats_the_filter() -> None:
    noise = np.array([0.02, 0.02])
    _, _, f = _run(noise, np.diag(1 / noise**2))
    q_true = np.array([0.6, -0.3]) * np.arange(1, 121)[:, None] / 30
    q_filtered = np.array([h[2][:2] for h in f.history])
    q_smoothed = f.smoothed()
    assert q_smoothed.shape == q_true.shape
    err_f = np.abs(q_filtered - q_true).mean()
    err_s = np.abs(q_smoothed - q_true).mean()
    assert err_s < 0.7 * err_f, (err_s, err_f)
    # The last frame has nothing after it: smoothing leaves it as filtered.
    np.testing.assert_allclose(q_smoothed[-1], q_filtered[-1])
