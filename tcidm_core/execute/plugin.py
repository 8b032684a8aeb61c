"""Plugin `mujoco_executor`: registers the in-tree MuJoCo dry-run executor (`mujoco`).

It loads through the `tcidm` entry-point group like any plugin's executor (`franky` or
`ur_rtde` executors are added the same way, out of tree: docs/plugins.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import ComponentEntry

if TYPE_CHECKING:
    from tcidm_core.embodiment import Embodiment
    from tcidm_core.execute.base import Executor, ExecutorOptions


def mujoco_executor(embodiment: Embodiment, options: ExecutorOptions) -> Executor:
    from tcidm_core.execute.mujoco_executor import MujocoExecutor

    return MujocoExecutor(embodiment, options)


@hookimpl
def tcidm_register_executors(register: Callable[[ComponentEntry], None]) -> None:
    register(
        ComponentEntry(
            "mujoco",
            mujoco_executor,
            "the plugin's MJCF in MuJoCo at the controller's rate (any embodiment): limits, "
            "tracking, contacts",
        )
    )
