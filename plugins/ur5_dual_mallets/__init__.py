"""Two UR5 arms with a mallet each, for the xylophone (entry point `ur5_dual_mallets`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from tcidm_core.config import EmbodimentConfig
from tcidm_core.embodiment import Embodiment
from tcidm_core.hookspecs import hookimpl
from tcidm_core.mount import BaseMount, position_field, yaw_field
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.resources import package_file

CONFIG_PATH = package_file(__name__, "ur5_dual_mallets.toml")
FRANKA_CONFIG_PATH = package_file(__name__, "franka_mallet.toml")
XYZ = {"length": 3}


@dataclass(frozen=True)
class DualMount:
    """`[mount]`: each arm's `base_link` in the world (table top z = 0): position (m), yaw (deg).

    By default the arms stand at the two ends of the xylophone, facing each other across it: each
    reaches its half of the bars from its own side, so the wrists never meet above the middle bars.
    """

    left_pos_m: tuple[float, ...] = position_field((0.40, 0.62, 0.0))
    left_yaw_deg: float = yaw_field(-90.0)
    right_pos_m: tuple[float, ...] = position_field((0.40, -0.62, 0.0))
    right_yaw_deg: float = yaw_field(90.0)

    def base(self, arm: str) -> BaseMount:
        """The placement of arm `left` or `right`."""
        return BaseMount(getattr(self, f"{arm}_pos_m"), getattr(self, f"{arm}_yaw_deg"))


@dataclass(frozen=True)
class XylophoneModel:
    """`[model]` of the mallet robots: where the xylophone stands (m, world frame)."""

    xylophone_pos_m: tuple[float, ...] = field(default=(0.42, 0.0, 0.0), metadata=XYZ)


@dataclass(frozen=True)
class DualModel(XylophoneModel):
    """`[model]` of the UR5 pair: plus mink's collision avoidance between arms, mallets and frame."""

    collision_avoidance: bool = False
    collision_min_distance_m: float = field(default=0.03, metadata={"min": 0.0})
    collision_detection_distance_m: float = field(default=0.08, metadata={"min": 0.0})


def _build(config: EmbodimentConfig) -> Embodiment:
    from tcidm_plugins.ur5_dual_mallets.robot import DualUR5Mallets

    return DualUR5Mallets(config)


def _build_franka(config: EmbodimentConfig) -> Embodiment:
    from tcidm_plugins.ur5_dual_mallets.franka_mallet import FrankaMallet

    return FrankaMallet(config)


@hookimpl
def tcidm_register_embodiments(register: Callable[[EmbodimentEntry], None]) -> None:
    register(
        EmbodimentEntry(
            name="ur5_dual_mallets",
            factory=_build,
            config_path=CONFIG_PATH,
            description="Two UR5 arms, each with a xylophone mallet (bimanual mink or placo IK)",
            tables={"mount": DualMount, "model": DualModel},
        )
    )
    register(
        EmbodimentEntry(
            name="franka_mallet",
            factory=_build_franka,
            config_path=FRANKA_CONFIG_PATH,
            description="Franka Panda with a xylophone mallet (plan robot for cross-embodiment)",
            tables={"model": XylophoneModel},
        )
    )
