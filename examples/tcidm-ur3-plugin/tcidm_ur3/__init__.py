"""Universal Robots UR3 embodiment plugin (entry point `ur3`), an example out-of-tree plugin."""

from __future__ import annotations

from collections.abc import Callable

from tcidm_core.config import EmbodimentConfig
from tcidm_core.embodiment import Embodiment
from tcidm_core.hookspecs import hookimpl
from tcidm_core.mount import BaseMount
from tcidm_core.registry import EmbodimentEntry
from tcidm_core.resources import package_file

CONFIG_PATH = package_file(__name__, "ur3.toml")
"""The default embodiment config, shipped inside the package (package data)."""


def _build(config: EmbodimentConfig) -> Embodiment:
    from tcidm_ur3.robot import UR3  # deferred: `tcidm plugins` need not build models

    return UR3(config)


@hookimpl
def tcidm_register_embodiments(register: Callable[[EmbodimentEntry], None]) -> None:
    register(
        EmbodimentEntry(
            name="ur3",
            factory=_build,
            config_path=CONFIG_PATH,
            description="Universal Robots UR3 with a rigid tool on the flange (mink or placo IK)",
            tables={"mount": BaseMount},  # optional [mount]: base position (m) and yaw (deg)
        )
    )
