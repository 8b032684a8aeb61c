"""The executor interface: how a plugin runs a JointPlan on a real robot (or a simulated one).

An executor takes a `JointPlan` (`joint_plan.npz`), streams it at its controller's rate
(`tcidm_core.ik.stream`, or its own interpolation) and says what that controller would refuse:

- `check(plan)`: before anything moves, the refusals the controller would raise on the commands
  it is about to receive (limits as it differentiates them, joint ranges, the start state).
  Nothing moves; a real executor may read the robot's state here.
- `execute(plan)`: run it. A real executor (`simulated = False`) must not move when `check`
  refuses, and returns what the controller refused during the run (a reflex, a tracking error);
  the MuJoCo executor runs the stream in simulation and reports the same kinds of refusal.

`tcidm dry-run` calls `check`, and `execute` only for a simulated executor. Executors are
registered by plugins through the `tcidm_register_executors` hook (`tcidm_core.hookspecs`) as a
`ComponentEntry` whose `factory(embodiment, options)` returns an `Executor`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from tcidm_core.collision.obstacles import Boxes
    from tcidm_core.joint_plan import JointPlan

KINDS = (
    "joints",
    "start",
    "position",
    "velocity",
    "acceleration",
    "jerk",
    "tracking",
    "collision",
)
"""Refusal kinds: wrong joints for the controller, a start away from the robot's state, a limit
of the commands (position range, velocity, acceleration, jerk as the controller differentiates
them), a tracking error beyond the bound, a contact."""


@dataclass(frozen=True)
class Refusal:
    """One thing a controller would refuse: `kind` (one of `KINDS`), where it first happens
    (`time_s` on the stream's clock, s; `joint` or a body pair, when it applies), the worst
    `value` against its `limit` (in the kind's unit: rad, rad/s, rad/s^2, rad/s^3, m) and over
    how many samples (`count`)."""

    kind: str
    message: str
    time_s: float = 0.0
    joint: str = ""
    value: float = 0.0
    limit: float = 0.0
    count: int = 1

    def __str__(self) -> str:
        return f"{self.kind}: {self.message}"

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "message": self.message,
            "time_s": self.time_s,
            "joint": self.joint,
            "value": self.value,
            "limit": self.limit,
            "count": self.count,
        }


@dataclass(frozen=True)
class ExecutorOptions:
    """What `tcidm dry-run` passes to an executor's factory. Lengths in m, angles in rad."""

    rate_hz: float = 1000.0
    """The controller's command rate (Hz)."""
    interpolation: str = "ruckig"
    """How the plan becomes commands: `ruckig` (`ik/stream.py`, within the limits) or `linear`
    (straight lines between waypoints sampled at the rate, as a naive streamer would)."""
    tracking_tol_m: float = 0.01
    """TCP tracking error (m) beyond which the run is refused."""
    start_tol_rad: float = 0.01
    """Largest difference (rad) between the robot's state and the plan's first waypoint."""
    obstacles: Boxes | None = None
    """Static obstacles beside the table (axis-aligned boxes, base frame, m): the scene a plan
    bundle's frame 0 shows (`collision.frame0`, `tcidm dry-run --bundle`). A simulated executor
    adds them to its scene; contacts with them are refused as `collision`."""


@dataclass
class Execution:
    """What an executor's `execute` returns: the refusals (those of `check` first) and figures
    measured during the run (`metrics`, e.g. tracking errors in m and rad, stream statistics)."""

    executor: str
    refusals: list[Refusal] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)

    @property
    def accepted(self) -> bool:
        return not self.refusals

    def to_json(self) -> dict[str, Any]:
        return {
            "executor": self.executor,
            "accepted": self.accepted,
            "refusals": [r.to_json() for r in self.refusals],
            "metrics": self.metrics,
        }


@runtime_checkable
class Executor(Protocol):
    """A controller that runs JointPlans for one embodiment (see the module docstring)."""

    name: str
    simulated: bool
    """True when `execute` moves nothing real (the MuJoCo executor): `tcidm dry-run` runs it."""

    def check(self, plan: JointPlan) -> list[Refusal]:
        """What the controller would refuse of `plan`'s commands, before anything moves."""
        ...

    def execute(self, plan: JointPlan) -> Execution:
        """Run `plan`; a real executor moves nothing when `check` refuses."""
        ...
