"""The commands an executor sends: a JointPlan sampled at the controller's rate.

`ruckig` commands are `ik.stream.stream_plan` (jerk-limited, within every limit, through every
waypoint); `linear` commands are the straight lines between waypoints at the plan's times,
sampled at the rate, from the first waypoint without a ramp: what a naive streamer sends, and
what a controller refuses wherever a waypoint turns a corner (kept to show that, and as a
seeded violation in the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tcidm_core.errors import ExportError
from tcidm_core.ik.base import ArmLimits
from tcidm_core.ik.stream import check_rate, stream_plan
from tcidm_core.joint_plan import JointPlan

INTERPOLATIONS = ("ruckig", "linear")


@dataclass(frozen=True)
class Commands:
    """Commands at `rate_hz`: sample i at `times[i] = i / rate_hz` (s); arm joint positions
    `q` (M x nq, rad, the plan's joint order); effector actuator commands `effector` (M x ne,
    actuator units) named `effector_names`; `summary` says how they were made."""

    rate_hz: float
    times: np.ndarray
    q: np.ndarray
    effector_names: tuple[str, ...]
    effector: np.ndarray
    interpolation: str
    summary: dict[str, Any] = field(default_factory=dict)


def check_interpolation(interpolation: str) -> str:
    if interpolation not in INTERPOLATIONS:
        raise ExportError(
            f"--interpolation: {interpolation!r} is not valid; valid: {list(INTERPOLATIONS)}"
        )
    return interpolation


def plan_commands(
    plan: JointPlan, limits: ArmLimits, rate_hz: float, interpolation: str = "ruckig"
) -> Commands:
    """`plan` as commands at `rate_hz` by `interpolation` (one of `INTERPOLATIONS`)."""
    rate = check_rate(rate_hz)
    if interpolation == "ruckig":
        stream = stream_plan(plan, limits, rate)
        names, effector = stream.effector_ctrl(plan)
        return Commands(
            rate, stream.times, stream.q, names, effector, interpolation, stream.summary()
        )
    check_interpolation(interpolation)
    t = plan.times - plan.times[0]
    m = int(math.ceil(t[-1] * rate - 1e-9)) + 1
    times = np.arange(m, dtype=np.float64) / rate
    index = np.interp(times, t, np.arange(plan.n_waypoints, dtype=np.float64))
    grid = np.arange(plan.n_waypoints, dtype=np.float64)
    q = np.column_stack([np.interp(index, grid, plan.q[:, j]) for j in range(plan.q.shape[1])])
    names = tuple(a for a in plan.actuator_names if a not in plan.joint_names)
    cols = [plan.actuator_names.index(a) for a in names]
    effector = (
        np.column_stack([np.interp(index, grid, plan.ctrl[:, c]) for c in cols])
        if cols
        else np.zeros((m, 0))
    )
    summary = {
        "rate_hz": rate,
        "samples": m,
        "duration_s": float(times[-1]),
        "plan_duration_s": float(t[-1]),
    }
    return Commands(rate, times, q, names, effector, interpolation, summary)
