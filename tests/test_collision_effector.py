"""The effector posed at each waypoint's commands for the collision check: a 2F-85 closing on an
obstacle at the plan's aperture, a closed one clear of walls its open fingers touch, a hand's
fingers curled at their commands above the table."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tcidm_core.collision.check import check_joint_plan
from tcidm_core.collision.effector_pose import effector_poses
from tcidm_core.collision.frame0 import Frame0Scene
from tcidm_core.collision.obstacles import Boxes
from tcidm_core.collision.settings import CollisionSettings
from tcidm_core.demos.hand_tasks import start_configuration
from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import JointMismatchError
from tcidm_core.registry import load_registry
from tcidm_core.tool_plan import ToolPlan

STROKE_M = 0.085
TCP_M = np.array([0.5, 0.0, 0.15])


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def closing_plan(franka: Embodiment, n: int = 31) -> ToolPlan:
    """The gripper held top-down at `TCP_M`, its aperture 85 mm -> 0 over the middle third."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.diag([1.0, -1.0, -1.0]), TCP_M
    aperture = np.interp(np.arange(n), [0, n // 3, 2 * n // 3, n], [STROKE_M, STROKE_M, 0, 0])
    gripper = GripperState.from_metres(aperture, STROKE_M)
    return ToolPlan.single(
        "gripper", np.arange(n) / 30.0, np.repeat(T[None], n, 0), gripper, fps=30.0
    )


def post(half_m: tuple[float, float, float]) -> Frame0Scene:
    """One obstacle box centred on the TCP: what a gripper closes on."""
    boxes = Boxes(TCP_M[None].copy(), np.array([half_m]))
    return Frame0Scene(boxes, Boxes.empty(), {"source": "a seeded post"})


def test_the_fingers_follow_the_plans_aperture(franka: Embodiment) -> None:
    jp = franka.solve(closing_plan(franka))
    poses = effector_poses(franka, jp)
    assert poses is not None and "gripper/left_driver_joint" in poses.joint_names
    driver = poses.qpos[:, poses.joint_names.index("gripper/left_driver_joint")]
    np.testing.assert_allclose(driver[:8], 0.0, atol=2e-3)  # open: the plan's 85 mm
    np.testing.assert_allclose(driver[-8:], 0.8, atol=2e-2)  # closed
    assert np.all(np.diff(driver) >= -1e-3)


def test_a_2f85_closing_on_a_post_is_flagged_where_the_home_opening_misses_it(
    franka: Embodiment,
) -> None:
    jp = franka.solve(closing_plan(franka))
    scene = post((0.01, 0.01, 0.01))  # 2 cm wide between pads 85 mm apart
    at_plan = check_joint_plan(franka, jp, scene, CollisionSettings())
    at_home = check_joint_plan(franka, jp, scene, CollisionSettings(effector_at_plan=False))
    assert at_home.collisions == ()
    hits = at_plan.colliding_waypoints
    assert hits and hits == list(range(hits[0], jp.n_waypoints)) and 10 < hits[0] < 21
    fingers = {b for c in at_plan.collisions for _, b in c.pairs}
    assert fingers == {"gripper/left_finger", "gripper/right_finger"}, fingers
    assert all(a == "frame0_scene" for c in at_plan.collisions for a, _ in c.pairs)


def test_and_the_reverse_an_open_finger_in_a_wall_beside_a_closed_gripper(
    franka: Embodiment,
) -> None:
    plan = closing_plan(franka)
    closed = ToolPlan.single(
        "gripper",
        plan.times,
        plan.tools[0].T_base_tcp,
        GripperState.from_metres(np.zeros(plan.n_frames), STROKE_M),
        fps=30.0,
    )
    jp = franka.solve(closed)
    # Boxes 39-51 mm either side of the TCP along the closing axis (world y here), at the pads'
    # height: the open pads are 42.5 mm out, the closed ones meet at the TCP.
    side = np.array([0.0, 0.045, 0.014])
    wall = Frame0Scene(
        Boxes(np.array([TCP_M + side, TCP_M - side * [1, 1, -1]]), np.full((2, 3), 0.006)),
        Boxes.empty(),
        {"source": "two seeded walls"},
    )  # fmt: skip
    assert check_joint_plan(franka, jp, wall, CollisionSettings()).collisions == ()
    home = check_joint_plan(franka, jp, wall, CollisionSettings(effector_at_plan=False))
    assert home.colliding_waypoints == list(range(jp.n_waypoints))


def test_a_hands_fingers_curled_at_their_commands_clear_the_table_the_open_ones_go_into() -> None:
    hand = load_registry().create("inspire_rh56")
    R = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]).T  # fingers down
    n = 31
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, :3, :3], poses[:, :3, 3] = R, [0.52, 0.0, 0.0]
    poses[:, 2, 3] = np.linspace(0.24, 0.06, n)  # the palm centre lowered to 6 cm
    plan = ToolPlan.single("hand", np.arange(n) / 30.0, poses)
    jp = hand.solve(plan, q0=start_configuration(hand, plan))
    fingers = [f"hand/{f}" for f in ("index", "middle", "ring", "pinky")]
    model = hand.robot_spec().compile()
    ctrl = jp.ctrl.copy()
    for name in fingers:  # curled: the top of each finger actuator's range (rad)
        ctrl[:, jp.actuator_names.index(name)] = model.actuator(name).ctrlrange[1]
    fist = replace(jp, ctrl=ctrl)
    poses_at = effector_poses(hand, fist)
    assert poses_at is not None
    proximal = [poses_at.joint_names.index(f"{f}_proximal") for f in fingers]
    np.testing.assert_allclose(poses_at.qpos[:, proximal], 1.47, atol=0.02)
    assert check_joint_plan(hand, jp).colliding_waypoints[0] > 10  # open fingers: the table
    assert check_joint_plan(hand, fist).collisions == ()
    home = check_joint_plan(hand, fist, settings=CollisionSettings(effector_at_plan=False))
    assert home.colliding_waypoints == check_joint_plan(hand, jp).colliding_waypoints


def test_an_effector_actuator_the_robot_lacks_is_one_line(franka: Embodiment) -> None:
    jp = franka.solve(closing_plan(franka))
    names = (*jp.actuator_names[:-1], "gripper/thumb")
    with pytest.raises(JointMismatchError, match=r"\['gripper/thumb'\] are not franka_2f85's"):
        effector_poses(franka, replace(jp, actuator_names=names))
