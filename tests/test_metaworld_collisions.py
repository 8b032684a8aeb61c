"""The Meta-World bench's collision check: one short episode's rows, Meta-World's own table, the
Sawyer's frame-0 silhouette and the goal marker are not obstacles."""

from __future__ import annotations

import numpy as np
import pytest

from tcidm_core.metaworld import INSTALL, available

pytestmark = pytest.mark.skipif(
    not available(), reason=f"metaworld is not installed; install it with: {INSTALL}"
)


@pytest.fixture(scope="module")
def episode(tmp_path_factory):  # type: ignore[no-untyped-def]
    """pick-place-v3 seed 0 at 240 x 240: the oracle, the paper variant and the Franka's oracle."""
    from tcidm_core.metaworld.bench import EpisodeSpec, run_episode

    out = tmp_path_factory.mktemp("mw") / "ep"
    methods = ("oracle", "paper", "franka_oracle")
    row = run_episode(EpisodeSpec("pick-place-v3", 0, "corner", "f0", str(out), methods, 240, 240))
    assert "error" not in row, row.get("traceback")
    return row, out


def test_an_episode_records_every_executed_plans_collisions(episode) -> None:  # type: ignore[no-untyped-def]
    from tcidm_core.metaworld.report import format_table

    row, _ = episode
    for method in ("oracle", "paper", "franka_oracle"):
        c = row[f"{method}_collisions"]
        assert c["waypoints"] > 10 and set(c) >= {"colliding", "worst", "allowed", "ms"}
    # The true plan grasps the block and touches nothing else: the arm seen in frame 0 (its
    # visual meshes do not collide) and the goal marker (a site) are not obstacles.
    assert row["oracle_collisions"]["colliding"] == 0
    assert row["oracle_collisions"]["allowed"]["<effector> / grasped_object"] > 0
    assert 0 < row["collision_s"] < 0.3 * row["wall_s"]
    table = format_table([row], ("expert", "oracle", "paper", "franka_oracle"))
    assert "collision wp (oracle / paper / franka_oracle) |" in table.splitlines()[0]
    assert "| 0 / " in table.splitlines()[2]


def test_a_hand_driven_into_meta_worlds_table_is_flagged(episode) -> None:  # type: ignore[no-untyped-def]
    """At x = 0 the core's table (x from 0.1 m) is absent: the check uses Meta-World's."""
    from tcidm_core.effector import GripperState
    from tcidm_core.metaworld.collisions import check_plan, episode_scene
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.registry import load_registry
    from tcidm_core.tool_plan import ToolPlan

    _, out = episode
    robot = load_registry().create("sawyer_metaworld")
    bundle = load_bundle(out / "bundle")
    scene = episode_scene("pick-place-v3", 0, robot, bundle)
    T = np.repeat(robot.fk(robot.home_q)["gripper"][None], 21, axis=0)
    T[:, 2, 3] = np.linspace(0.15, -0.03, 21)
    T[:, 1, 3] = 0.5  # away from the block
    opened = GripperState.from_metres(np.full(21, 0.088), 0.088)
    plan = ToolPlan.single("gripper", np.arange(21) / 20.0, T, opened)
    summary = check_plan(robot, robot.solve(plan, q0=robot.home_q), plan, scene)
    assert summary is not None and summary["colliding"] > 0
    assert "table" in summary["worst"]["bodies"] and summary["worst"]["waypoint"] == 20
