"""The collision check on the xylophone and hand demos' plans: the xylophone workcell, the
allow-list (mallet heads in bars, an effector on its object) and what stays flagged."""

from __future__ import annotations

import numpy as np
import pytest
from demo_plans import DEMOS

from tcidm_core.collision.allow import GRASP, MALLET_STRIKES
from tcidm_core.collision.check import check_joint_plan
from tcidm_core.demos.hand_tasks import start_configuration
from tcidm_core.demos.xylophone import HEAD_DOWN
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.registry import load_registry
from tcidm_core.sim.xylophone import xylophone_workcell
from tcidm_core.tool_plan import ToolPlan, ToolTrack


def pairs_of(report) -> set[tuple[str, str]]:  # type: ignore[no-untyped-def]
    return {pair for c in report.collisions for pair in c.pairs}


@pytest.fixture(scope="module")
def yellow() -> tuple[Embodiment, JointPlan]:
    return DEMOS["xylophone_yellow"](load_registry())


def test_mallet_heads_in_the_bars_are_allowed_and_nothing_else(
    yellow: tuple[Embodiment, JointPlan],
) -> None:
    robot, plan = yellow
    workcell = xylophone_workcell(robot.xylophone)  # type: ignore[attr-defined]
    report = check_joint_plan(robot, plan, workcell=workcell, allowed=(GRASP, MALLET_STRIKES))
    assert report.collisions == ()
    struck = report.allowed[MALLET_STRIKES]
    assert 2 <= len(struck) <= 8 and abs(plan.times[struck[0]] - 1.2) < 0.1  # the E5 strike
    # Without the rule the same strike is flagged: the check sees the bar.
    strict = check_joint_plan(robot, plan, workcell=workcell, allowed=(GRASP,))
    assert pairs_of(strict) == {("left/mallet", "xylophone/bar_E5")}
    assert strict.colliding_waypoints == list(struck)


def test_the_two_ur5_arms_driven_into_each_other_are_flagged_in_the_xylophone_path(
    yellow: tuple[Embodiment, JointPlan],
) -> None:
    robot = load_registry().create(
        "ur5_dual_mallets", overrides=["model.collision_avoidance=false"]
    )
    n = 31
    start = robot.fk(robot.home_q)
    meet = np.eye(4)
    meet[:3, :3], meet[:3, 3] = HEAD_DOWN, [0.40, 0.0, 0.25]  # both mallet heads at one point
    s = np.linspace(0.0, 1.0, n)[:, None]
    tracks = []
    for tool in ("left_mallet", "right_mallet"):
        poses = np.repeat(meet[None], n, axis=0)
        poses[:, :3, 3] = (1 - s) * start[tool][:3, 3] + s * meet[:3, 3]
        tracks.append(ToolTrack(tool, poses, np.ones(n, dtype=bool), np.zeros(n)))
    plan = robot.solve(ToolPlan(fps=30.0, times=np.arange(n) / 30.0, tools=tuple(tracks)))
    report = check_joint_plan(
        robot,
        plan,
        workcell=xylophone_workcell(robot.xylophone),  # type: ignore[attr-defined]
        allowed=(GRASP, MALLET_STRIKES),
    )
    pairs = pairs_of(report)
    assert ("left/mallet", "right/mallet") in pairs, pairs
    assert all(a.split("/")[0] != b.split("/")[0] for a, b in pairs), pairs  # arm against arm
    assert report.colliding_waypoints[-1] == n - 1 and 0 not in report.colliding_waypoints


def test_hand_fingers_driven_into_the_table_are_flagged() -> None:
    robot = load_registry().create("inspire_rh56")
    R = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]).T  # fingers down
    n = 31
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, :3, :3] = R
    poses[:, :3, 3] = [0.52, 0.0, 0.0]
    poses[:, 2, 3] = np.linspace(0.24, 0.06, n)  # the palm centre lowered to 6 cm
    plan = ToolPlan.single("hand", np.arange(n) / 30.0, poses)
    jp = robot.solve(plan, q0=start_configuration(robot, plan))  # placed as the demo places it
    assert jp.reachable.all()
    report = check_joint_plan(robot, jp)
    pairs = pairs_of(report)
    assert pairs and all(b == "table" and a.startswith("hand/") for a, b in pairs), pairs
    assert {a.split("/")[1].split("_")[0] for a, _ in pairs} >= {"index", "middle", "ring"}
    hits = report.colliding_waypoints
    assert hits == list(range(hits[0], n)) and hits[0] > 10
    assert report.grasp_contacts == ()  # the table is no object to grasp
