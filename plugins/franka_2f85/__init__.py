"""Franka Emika Panda + Robotiq 2F-85 embodiment plugin (entry point `franka_2f85`)."""

from __future__ import annotations

from collections.abc import Callable

from tcidm_core.config import EmbodimentConfig
from tcidm_core.embodiment import Embodiment
from tcidm_core.heads.config import GripCommandTable
from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.resources import package_file
from tcidm_plugins.franka_2f85.mount import FrankaMount

CONFIG_PATH = package_file(__name__, "franka_2f85.toml")


def _build(config: EmbodimentConfig) -> Embodiment:
    from tcidm_plugins.franka_2f85.robot import FrankaRobotiq

    return FrankaRobotiq(config)


@hookimpl
def tcidm_register_embodiments(register: Callable[[EmbodimentEntry], None]) -> None:
    register(
        EmbodimentEntry(
            name="franka_2f85",
            factory=_build,
            config_path=CONFIG_PATH,
            description="Franka Emika Panda with a Robotiq 2F-85 gripper (mink or placo IK)",
            tables={"mount": FrankaMount, "effector": GripCommandTable},
        )
    )
