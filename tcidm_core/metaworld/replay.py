"""A `ToolPlan` through an embodiment into Meta-World: IK, then the tracking controller.

The plan is solved by the embodiment (mink IK with limits, from the bundle's `q0`), the executed
TCP positions are the forward kinematics of the joint plan (so joint limits and unreachable
targets act as on a real arm), and the gripper follows the embodiment's binary command.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.metaworld.execute import Execution, execute_positions
from tcidm_core.tool_plan import ToolPlan


@runtime_checkable
class GripCommand(Protocol):
    def grip_closed(self, aperture: np.ndarray) -> np.ndarray:
        """Per frame: whether the gripper is commanded closed, from normalised apertures."""
        ...


@dataclass(frozen=True)
class Replay:
    execution: Execution
    unreachable: int
    """Waypoints whose IK residual exceeded the `[ik]` tolerances."""
    joint_plan: JointPlan | None = None
    """The executed joint plan (its forward kinematics are the TCP targets)."""


def replay_plan(
    embodiment: Embodiment,
    task: str,
    seed: int,
    plan: ToolPlan,
    q0: np.ndarray,
    T_hand_tcp: np.ndarray,
    max_steps: int = 500,
    **controller: float,
) -> Replay:
    """Solve `plan` on `embodiment` from `q0`, execute it in Meta-World's `task` / `seed`
    (`controller`: `gain`, `lead_s` of `execute_positions`)."""
    joint_plan = embodiment.solve(plan, q0=q0)
    tool = plan.tools[0]
    p = np.stack([embodiment.fk(q)[tool.name][:3, 3] for q in joint_plan.q])
    if tool.effector.type == "gripper" and isinstance(embodiment, GripCommand):
        closed = np.asarray(embodiment.grip_closed(tool.effector.aperture), dtype=bool)
    else:
        closed = np.zeros(plan.n_frames, dtype=bool)
    execution = execute_positions(  # at the joint plan's times: retimed within the limits
        task, seed, joint_plan.times, p, closed, T_hand_tcp, max_steps, **controller
    )
    return Replay(execution, int((~joint_plan.reachable).sum()), joint_plan)
