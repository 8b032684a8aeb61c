"""The benches' collision check: per-episode summaries, frame-0 columns carved where the camera
sees through them, and one short pick-place bench episode with its results.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from depth_render import CAMERA, render_depth0
from test_collision import all_pairs, straight_plan

from tcidm_core.collision.check import check_for_report, check_joint_plan
from tcidm_core.collision.frame0 import carved_columns, frame0_scene
from tcidm_core.collision.obstacles import Boxes, columns, transformed
from tcidm_core.collision.settings import CollisionSettings
from tcidm_core.collision.summary import bench_summary, wp_cell
from tcidm_core.embodiment import Embodiment
from tcidm_core.registry import load_registry
from tcidm_core.sim.scene import Box


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def test_a_seeded_colliding_plan_is_counted_with_its_worst_pair(franka: Embodiment) -> None:
    jp = franka.solve(straight_plan([0.5, 0.0, 0.2], [0.5, 0.0, -0.02]))
    summary = bench_summary(check_for_report(franka, jp))
    assert summary is not None and summary["waypoints"] == 31
    assert 3 <= summary["colliding"] <= 10 and summary["first"] > 20  # the touch down to the end
    worst = summary["worst"]
    assert worst["waypoint"] == 30 and 20 < worst["depth_mm"] < 35  # ~27 mm deep at the end
    assert "table" in worst["bodies"] and worst["bodies"][0].startswith("gripper/")
    assert wp_cell([summary]) == f"{summary['colliding']}/31"
    assert wp_cell([summary, {**summary, "colliding": 0}]) == f"{summary['colliding']}/62"
    clear = bench_summary(
        check_for_report(franka, franka.solve(straight_plan([0.5, 0, 0.3], [0.5, 0.1, 0.3])))
    )
    assert clear is not None and clear["colliding"] == 0 and clear["worst"] is None
    assert wp_cell([clear]) == "0" and wp_cell([None]) == "-"
    assert bench_summary(None) is None


def test_another_table_is_checked_instead_of_the_cores(franka: Embodiment) -> None:
    jp = franka.solve(straight_plan([0.5, 0.0, 0.2], [0.5, 0.0, -0.02]))
    far = Boxes(np.array([[3.0, 0.0, -0.375]]), np.array([[0.2, 0.2, 0.375]]))
    assert check_joint_plan(franka, jp, table=far).collisions == ()
    quarter = np.array([[0.0, -1, 0, 1.0], [1, 0, 0, 2.0], [0, 0, 1, 0], [0, 0, 0, 1]])
    moved = transformed(Boxes(np.array([[1.0, 0, 0]]), np.array([[0.3, 0.1, 0.2]])), quarter)
    np.testing.assert_allclose(moved.centres_m, [[1.0, 3.0, 0.0]])
    np.testing.assert_allclose(moved.half_m, [[0.1, 0.3, 0.2]])


def test_the_space_seen_under_an_overhang_is_free_and_a_hidden_one_is_solid(
    franka: Embodiment,
) -> None:
    """A slab 0.2-0.24 m above the table: the camera sees the table under it, so no column
    fills that space (the 2.5-D columns would); a plan through the slab is flagged."""
    slab = Box("slab", (0.06, 0.06, 0.02), (0.45, 0.0, 0.22))
    q0 = franka.home_q
    depth0 = render_depth0(franka, q0, [slab], CAMERA)
    settings = CollisionSettings()
    scene = frame0_scene(franka, q0, depth0, CAMERA, None, settings)
    bottom = scene.obstacles.centres_m[:, 2] - scene.obstacles.half_m[:, 2]
    assert len(scene.obstacles) > 10 and bottom.min() > 0.1  # no column down to the table
    boxes = scene.obstacles

    def inside(p: list[float]) -> bool:
        return bool((np.abs(boxes.centres_m - p) <= boxes.half_m + 1e-9).all(axis=1).any())

    assert inside([0.45, 0.0, 0.22]) and not inside([0.45, 0.0, 0.1])
    assert not inside([0.45, 0.0, 0.01])  # the bottom voxels too: the table is seen there
    slab_only = straight_plan([0.45, -0.25, 0.22], [0.45, 0.25, 0.22])
    hits = check_joint_plan(franka, franka.solve(slab_only), scene, settings)
    assert hits.collisions and {a for a, _ in all_pairs(hits)} == {"frame0_scene"}
    # A camera that sees nothing (no valid depth) carves nothing: the 2.5-D columns.
    cells = np.array([[20, 0, 10], [20, 0, 11], [21, 0, 3]])
    blind = carved_columns(cells, 0.02, np.zeros((CAMERA.height, CAMERA.width)), CAMERA)
    solid = columns(cells, 0.02)
    order = np.lexsort(blind.centres_m.T), np.lexsort(solid.centres_m.T)
    np.testing.assert_allclose(blind.centres_m[order[0]], solid.centres_m[order[1]])
    np.testing.assert_allclose(blind.half_m[order[0]], solid.half_m[order[1]])


def test_a_short_pick_place_bench_episode_records_each_plans_collisions(tmp_path: Path) -> None:
    from tcidm_core.bench.pick_place import HEADS, run

    robot = load_registry().create("franka_2f85", overrides=["effector.source=geometric"])
    results = tmp_path / "out" / "results.json"
    table = run(robot, 1, 160, 120, tmp_path / "cache", results=results, duration_s=3.0)
    rows = json.loads(results.read_text())
    assert [r["head"] for r in rows] == list(HEADS) and {r["seed"] for r in rows} == {1000}
    for r in rows:
        c = r["collisions"]
        assert c["waypoints"] >= 60 and c["colliding"] >= 0 and c["ms"] > 0
        assert set(c) >= {"colliding", "waypoints", "worst", "allowed"}
    # The clip ends on the descent, before the gripper closes: every head's plan is the same
    # perceived TCP, open, so the same check; the cube is not yet known as the grasped object.
    assert len({json.dumps(r["collisions"]["worst"]) for r in rows}) == 1
    assert len({r["collisions"]["colliding"] for r in rows}) == 1
    assert "collision wp  |" in table and "collision check:" in table
