"""Hand keypoints through time: gaps bridged, the One-Euro filter, the per-frame confidence."""

from __future__ import annotations

import numpy as np
import pytest

from tcidm_core.effector import HandState, effector_from_json
from tcidm_core.errors import ShapeError
from tcidm_core.hands import human
from tcidm_core.perception.hands.filtering import OneEuro, bridge_gaps, one_euro

DT = 1.0 / 30.0


def _noisy_hand(n: int, closure: np.ndarray, sd_m: float, seed: int) -> tuple[np.ndarray, ...]:
    truth = human.keypoints(human.poses_from_closure(np.repeat(closure[:, None], 5, axis=1)))
    noise = np.random.default_rng(seed).normal(0.0, sd_m, truth.shape)
    return truth, truth + noise


def test_one_euro_steadies_a_still_hand_and_follows_a_closing_one() -> None:
    n = 90
    closure = np.concatenate([np.zeros(30), np.linspace(0.0, 1.0, 20), np.ones(40)])
    truth, noisy = _noisy_hand(n, closure, 0.005, seed=1)
    out = one_euro(noisy, DT, OneEuro())
    err_raw = np.linalg.norm(noisy - truth, axis=-1)
    err_out = np.linalg.norm(out - truth, axis=-1)
    # At rest (before the closure and after it has settled) the noise is cut by half or more.
    rest = np.r_[5:30, 65:90]
    assert err_out[rest].mean() < 0.5 * err_raw[rest].mean()
    jitter = lambda x: np.linalg.norm(np.diff(x, 2, axis=0), axis=-1).mean()  # noqa: E731
    assert jitter(out) < 0.25 * jitter(noisy)
    # A fist closed in 0.67 s: the fingertips lag by under 3 cm (about 0.13 s) and catch up.
    tips = human.TIP_IDS
    lag = np.linalg.norm(out[:, tips] - truth[:, tips], axis=-1)
    assert lag[30:50].max() < 0.03 and lag[60:].mean() < 0.006
    # Without noise a still hand is passed through unchanged.
    still = np.repeat(truth[:1], 10, axis=0)
    np.testing.assert_allclose(one_euro(still, DT), still)


def test_gaps_between_detections_are_bridged_not_held() -> None:
    x = np.zeros((6, 21, 3))
    x[0], x[4] = 0.0, 0.04
    x[5] = 0.05
    seen = np.array([True, False, False, False, True, True])
    out = bridge_gaps(x, seen)
    np.testing.assert_allclose(out[:, 0, 0], [0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    lead = bridge_gaps(x, np.array([False, False, False, False, True, True]))
    np.testing.assert_allclose(lead[:4], np.repeat(x[4:5], 4, axis=0))  # held before the first
    with pytest.raises(ShapeError, match="no frame has a detection"):
        bridge_gaps(x, np.zeros(6, bool))
    with pytest.raises(ShapeError, match=r"detected frames: expected \(6,\)"):
        bridge_gaps(x, np.ones(5, bool))
    with pytest.raises(ShapeError, match=r"expected \(N, K, 3\)"):
        one_euro(x[:, :, :2], DT)
    with pytest.raises(ShapeError, match="frame interval"):
        one_euro(x, 0.0)


def test_hand_confidence_is_checked_and_round_trips_through_json() -> None:
    kp = np.zeros((3, 21, 3))
    hand = HandState(kp, "right", np.array([0.9, 0.0, 1.0]))
    back = effector_from_json(hand.to_json(), "hand")
    assert isinstance(back, HandState) and back.confidence is not None
    np.testing.assert_allclose(back.confidence, [0.9, 0.0, 1.0])
    assert "confidence" not in HandState(kp, "right").to_json()  # optional: older plans load
    with pytest.raises(ShapeError, match=r"effector.confidence: expected values in \[0, 1\]"):
        HandState(kp, "right", np.array([0.5, 1.5, 0.2]))
    with pytest.raises(ShapeError, match="effector.confidence"):
        HandState(kp, "right", np.array([0.5, 0.5]))
