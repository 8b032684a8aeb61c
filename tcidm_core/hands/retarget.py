"""Retargeter selection by config: `[effector] retargeter = "learned" | "optimisation"`."""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from tcidm_core.errors import ConfigError
from tcidm_core.hands.robot_hand import RobotHand

RETARGETERS = ("learned", "optimisation")


class Retargeter(Protocol):
    kind: str
    hand: RobotHand

    def __call__(self, kp_wrist: np.ndarray, warm_start: bool = True) -> np.ndarray: ...


def make_retargeter(hand: RobotHand, kind: str, weights: Path | None = None) -> Retargeter:
    """Build the retargeter named `kind` for `hand`; `weights` for the learned one."""
    if kind == "optimisation":
        from tcidm_core.hands.optimisation import OptimisationRetargeter

        return OptimisationRetargeter(hand)
    if kind == "learned":
        from tcidm_core.hands.learned import LearnedRetargeter

        if weights is None:
            raise ConfigError(f"{hand.name}: no learned retargeter weights are shipped")
        return LearnedRetargeter(hand, weights)
    raise ConfigError(
        f"[effector].retargeter: {kind!r} is not a retargeter; valid: {list(RETARGETERS)}"
    )
