"""Fingertip targets for a robot hand from human keypoints (the retargeting objective).

Vector objective per finger: the robot's root -> tip vector should equal the human's root -> tip
vector (thumb CMC or finger MCP -> fingertip, wrist frame) scaled by the ratio of the robot's
chain length to the human's. Scale-free across hand sizes, reachable open and closed.
"""

from __future__ import annotations

import numpy as np

from tcidm_core.errors import ShapeError
from tcidm_core.hands import human
from tcidm_core.hands.robot_hand import RobotHand


def tip_targets(hand: RobotHand, kp_wrist: np.ndarray) -> np.ndarray:
    """(N, 21, 3) right-hand keypoints (wrist frame, m) -> (N, 5, 3) robot tip targets (base, m)."""
    kp = np.asarray(kp_wrist, dtype=np.float64)
    if kp.ndim == 2:
        kp = kp[None]
    if kp.shape[1:] != (human.N_KEYPOINTS, 3):
        raise ShapeError(f"hand keypoints: expected (N, 21, 3), got {kp.shape}")
    vec = kp[:, human.TIP_IDS] - kp[:, human.ROOT_IDS]
    scale = hand.chain_lengths[None] / np.maximum(human.chain_lengths(kp), 1e-6)
    return hand.root_positions[None] + scale[..., None] * vec


def tip_errors_m(hand: RobotHand, ctrl: np.ndarray, kp_wrist: np.ndarray) -> np.ndarray:
    """(N, 5) distance between the robot fingertips at `ctrl` and their targets (m)."""
    return np.linalg.norm(hand.tip_positions(ctrl) - tip_targets(hand, kp_wrist), axis=-1)
