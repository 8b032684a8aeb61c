"""Plugin `retargeters`: registers the in-tree hand retargeters `learned` and `optimisation`.

They load through the `tcidm` entry-point group like a third-party plugin's retargeter
(`tcidm_register_retargeters`, docs/hands.md); a hand plugin's `[effector] retargeter = NAME`
picks one by name.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from tcidm_core.errors import ConfigError
from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import ComponentEntry

if TYPE_CHECKING:
    from tcidm_core.hands.retarget import Retargeter
    from tcidm_core.hands.robot_hand import RobotHand


def optimisation_retargeter(hand: RobotHand, weights: Path | None = None) -> Retargeter:
    """QP IK through mink on the hand's own MJCF (needs no weights)."""
    from tcidm_core.hands.optimisation import OptimisationRetargeter

    return OptimisationRetargeter(hand)


def learned_retargeter(hand: RobotHand, weights: Path | None = None) -> Retargeter:
    """The MLP trained on the optimisation retargeter, from the hand plugin's `weights`."""
    from tcidm_core.hands.learned import LearnedRetargeter

    if weights is None:
        raise ConfigError(f"{hand.name}: no learned retargeter weights are shipped")
    return LearnedRetargeter(hand, weights)


@hookimpl
def tcidm_register_retargeters(register: Callable[[ComponentEntry], None]) -> None:
    register(
        ComponentEntry("learned", learned_retargeter, "MLP, keypoints -> commands (safetensors)")
    )
    register(
        ComponentEntry("optimisation", optimisation_retargeter, "QP IK (mink) on the hand MJCF")
    )
