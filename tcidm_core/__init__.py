"""tcidm core: plan video -> tool trajectory (`ToolPlan`) -> embodiment plugin -> `JointPlan`."""

import os as _os
import sys as _sys

if _sys.platform.startswith("linux") and not (
    _os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")
):
    # Offscreen rendering without a display: MuJoCo's EGL backend (it reads MUJOCO_GL when it is
    # first imported), unless the user chose one. Ray and process-pool workers import this too.
    _os.environ.setdefault("MUJOCO_GL", "egl")

from tcidm_core.effector import GripperState, HandState, NoEffector
from tcidm_core.errors import TcidmError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.tool_plan import ToolPlan, ToolTrack

__version__ = "0.1.0"

__all__ = [
    "GripperState",
    "HandState",
    "JointPlan",
    "NoEffector",
    "TcidmError",
    "ToolPlan",
    "ToolTrack",
    "__version__",
]
