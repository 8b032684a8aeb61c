"""The JointPlans of the demos, made quickly from their scripted or stored ToolPlans.

`tcidm demo --scripted` (the scripted pick-and-place), `tcidm demo` (the ToolPlan perceived from
the seed-0 plan video, stored in tests/data), `tcidm demo xylophone` (the yellow bar, the twinkle
melody, and the Franka with a mallet that `--plan-embodiment franka_mallet` films) and
`tcidm hand-demo` (the ball and cloth wrist paths on the Inspire and BrainCo hands), each solved
by its embodiment as the demo solves it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tcidm_core.demos.hand_tasks import hand_task, scripted_motion, start_configuration
from tcidm_core.demos.melody import Note, load_melody
from tcidm_core.demos.pick_place import PickPlaceTask, pick_place_plan
from tcidm_core.demos.xylophone import strike_plan
from tcidm_core.demos.xylophone_chain import head_radius_of, xylophone_of
from tcidm_core.demos.xylophone_cli import YELLOW_KEY
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.registry import Registry
from tcidm_core.tool_plan import ToolPlan

DATA = Path(__file__).parent / "data"
MELODY = Path(__file__).parent.parent / "examples" / "melodies" / "twinkle.txt"

DemoPlan = tuple[Embodiment, JointPlan]


def _pick_place(registry: Registry) -> DemoPlan:
    robot = registry.create("franka_2f85")
    return robot, robot.solve(pick_place_plan(robot, PickPlaceTask()))


def _perceived(registry: Registry) -> DemoPlan:
    robot = registry.create("franka_2f85")
    plan = ToolPlan.load(DATA / "perceived_demo_seed0.tool_plan.json")
    q0 = np.array(json.loads((DATA / "perceived_demo_seed0.q0.json").read_text()))
    return robot, robot.solve(plan, q0=q0)


def _strike(name: str, notes: Callable[[Embodiment], tuple[Note, ...]]) -> Callable[..., DemoPlan]:
    def make(registry: Registry) -> DemoPlan:
        robot = registry.create(name)
        xylo = xylophone_of(robot)
        return robot, robot.solve(strike_plan(robot, xylo, notes(robot), head_radius_of(robot)))

    return make


def _twinkle(robot: Embodiment) -> tuple[Note, ...]:
    return load_melody(MELODY, xylophone_of(robot).notes).notes


def _franka_yellow(robot: Embodiment) -> tuple[Note, ...]:
    tool = next(iter(robot.config.tools))
    return tuple(Note(n.time_s, n.note, tool) for n in YELLOW_KEY)


def _hand(name: str, task: str) -> Callable[[Registry], DemoPlan]:
    def make(registry: Registry) -> DemoPlan:
        robot = registry.create(name)
        times, T, _ = scripted_motion(hand_task(task))
        plan = ToolPlan.single(next(iter(robot.config.tools)), times, T)
        return robot, robot.solve(plan, q0=start_configuration(robot, plan))

    return make


DEMOS: dict[str, Callable[[Registry], DemoPlan]] = {
    "pick_place_scripted": _pick_place,
    "pick_place_perceived": _perceived,
    "xylophone_yellow": _strike("ur5_dual_mallets", lambda robot: YELLOW_KEY),
    "xylophone_twinkle": _strike("ur5_dual_mallets", _twinkle),
    "xylophone_franka_mallet": _strike("franka_mallet", _franka_yellow),
    "hand_ball_inspire": _hand("inspire_rh56", "ball"),
    "hand_cloth_brainco": _hand("brainco_revo2", "cloth"),
}
