"""Plugin `ik_backends`: registers the in-tree IK backends `mink` and `placo`.

They load through the `tcidm` entry-point group like a third-party plugin's backend
(`tcidm_register_ik_backends`, docs/plugins.md); `[ik] backend = NAME` picks one by name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import IKBackendEntry

if TYPE_CHECKING:
    from tcidm_core.embodiment import Embodiment
    from tcidm_core.ik.base import IKBackend


def mink_backend(embodiment: Embodiment) -> IKBackend:
    """mink (daqp) on the embodiment's arm-only MJCF (`ik_model`), one TCP site per arm."""
    from tcidm_core.ik.mink_backend import MinkIK

    return MinkIK(
        embodiment.ik_model,
        embodiment.joint_names,
        [a.tcp_site for a in embodiment.arms],
        embodiment.config.ik,
        embodiment.limits,
        embodiment.home_q,
    )


def placo_backend(embodiment: Embodiment) -> IKBackend:
    """placo on the embodiment's URDF (`urdf_path()`), one TCP link per arm."""
    from tcidm_core.ik.placo_backend import PlacoIK

    return PlacoIK(
        embodiment.urdf_path(),
        embodiment.joint_names,
        [a.tcp_link for a in embodiment.arms],
        embodiment.config.ik,
        embodiment.limits,
        embodiment.home_q,
    )


@hookimpl
def tcidm_register_ik_backends(register: Callable[[IKBackendEntry], None]) -> None:
    register(IKBackendEntry("mink", mink_backend, "QP IK (daqp) on the MJCF", frames="site"))
    register(IKBackendEntry("placo", placo_backend, "QP IK on the URDF", frames="link"))
