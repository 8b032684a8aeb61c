"""Two UR5 arms with a mallet each, for the xylophone (entry point `ur5_dual_mallets`)."""

from __future__ import annotations

from collections.abc import Callable

from tcidm_core.config import EmbodimentConfig
from tcidm_core.embodiment import Embodiment
from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.resources import package_file

CONFIG_PATH = package_file(__name__, "ur5_dual_mallets.toml")
FRANKA_CONFIG_PATH = package_file(__name__, "franka_mallet.toml")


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
        )
    )
    register(
        EmbodimentEntry(
            name="franka_mallet",
            factory=_build_franka,
            config_path=FRANKA_CONFIG_PATH,
            description="Franka Panda with a xylophone mallet (plan robot for cross-embodiment)",
        )
    )
