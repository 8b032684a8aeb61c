"""`[mount]` of franka_2f85: where the 2F-85 sits on the Panda's flange."""

from __future__ import annotations

from dataclasses import dataclass

from tcidm_core.mount import FlangeMount, yaw_field


@dataclass(frozen=True)
class FrankaMount(FlangeMount):
    """`[mount]`: the 2F-85 on the flange (`panda_link8`): yaw about its z (deg), plate (m)."""

    yaw_deg: float = yaw_field(-45.0)
