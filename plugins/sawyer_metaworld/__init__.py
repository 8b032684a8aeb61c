"""Meta-World's Sawyer embodiment plugin (entry point `sawyer_metaworld`; needs `metaworld`)."""

from __future__ import annotations

from collections.abc import Callable

from tcidm_core.config import EmbodimentConfig
from tcidm_core.embodiment import Embodiment
from tcidm_core.heads.config import BinaryGripTable
from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.resources import package_file

CONFIG_PATH = package_file(__name__, "sawyer_metaworld.toml")


def _build(config: EmbodimentConfig) -> Embodiment:
    from tcidm_core.metaworld import require

    require()
    from tcidm_plugins.sawyer_metaworld.robot import SawyerMetaWorld

    return SawyerMetaWorld(config)


@hookimpl
def tcidm_register_embodiments(register: Callable[[EmbodimentEntry], None]) -> None:
    register(
        EmbodimentEntry(
            name="sawyer_metaworld",
            factory=_build,
            config_path=CONFIG_PATH,
            description="Meta-World's Sawyer (mocap-driven, two-finger gripper; needs metaworld)",
            tables={"effector": BinaryGripTable},
        )
    )
