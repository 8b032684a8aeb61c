"""What a hand retargeter is. Retargeters are registered by name (`tcidm_register_retargeters`;
the built-in `learned` and `optimisation` in `tcidm_core/hands/plugin.py`) and picked by a hand
plugin's `[effector] retargeter = NAME` through `Registry.retargeter`."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from tcidm_core.hands.robot_hand import RobotHand


class Retargeter(Protocol):
    kind: str
    hand: RobotHand

    def __call__(self, kp_wrist: np.ndarray, warm_start: bool = True) -> np.ndarray: ...
