"""The Franka + 2F-85 plugin: kinematics against pinocchio, limits, and behaviour in MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from tcidm_core.demos.pick_place import PickPlaceTask, pick_place_plan, run_pick_place
from tcidm_core.embodiment import Embodiment
from tcidm_core.registry import load_registry
from tcidm_plugins.franka_2f85 import gripper


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def test_sim_tcp_matches_pinocchio_on_the_same_urdf(franka: Embodiment) -> None:
    model = franka.robot_spec().compile()
    data = mujoco.MjData(model)
    pin_model = pin.buildModelFromUrdf(str(franka.urdf_path()))
    pin_data = pin_model.createData()
    frame = pin_model.getFrameId("tcp")
    qadr = [model.joint(j).qposadr[0] for j in franka.joint_names]
    lim = franka.limits
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(lim.lower, lim.upper)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        pin_q = np.zeros(pin_model.nq)
        for i, name in enumerate(franka.joint_names):
            pin_q[pin_model.joints[pin_model.getJointId(name)].idx_q] = q[i]
        pin.framesForwardKinematics(pin_model, pin_data, pin_q)
        oMf = pin_data.oMf[frame]
        for site in ("tcp", "gripper/tcp"):
            sid = model.site(site).id
            np.testing.assert_allclose(data.site_xpos[sid], oMf.translation, atol=1e-6)
            np.testing.assert_allclose(data.site_xmat[sid].reshape(3, 3), oMf.rotation, atol=1e-6)


def test_published_panda_limits_are_used(franka: Embodiment) -> None:
    lim = franka.limits
    np.testing.assert_allclose(lim.velocity, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(lim.lower[[3, 5]], [-3.0718, -0.0175])
    np.testing.assert_allclose(lim.upper[[3, 5]], [-0.0698, 3.7525])
    model = franka.robot_spec().compile()
    for i, name in enumerate(franka.joint_names):
        np.testing.assert_allclose(model.joint(name).range, [lim.lower[i], lim.upper[i]])


def test_tcp_frame_follows_the_design_convention(franka: Embodiment) -> None:
    """+z approaches out of the tool; +y is the direction in which the pads close."""
    model = franka.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R = data.site_xmat[model.site("tcp").id].reshape(3, 3)
    flange = data.xmat[model.body("panda_link8").id].reshape(3, 3)
    assert R[:, 2] @ flange[:, 2] > 0.999
    left = data.site_xpos[model.site("gripper/left_pad").id]
    right = data.site_xpos[model.site("gripper/right_pad").id]
    closing = (right - left) / np.linalg.norm(right - left)
    assert abs(abs(closing @ R[:, 1]) - 1.0) < 1e-6


@pytest.fixture(scope="module")
def pick_place(franka: Embodiment):  # type: ignore[no-untyped-def]
    return run_pick_place(franka, PickPlaceTask())


def test_pick_and_place_puts_the_cube_on_the_target(pick_place) -> None:  # type: ignore[no-untyped-def]
    assert pick_place.lifted_m > 0.10
    assert pick_place.final_error_m < 0.02
    assert pick_place.success


def test_grasped_cube_does_not_slip_during_two_seconds_of_transport(pick_place) -> None:  # type: ignore[no-untyped-def]
    """From lift-off to the start of the descent (2.9 s) the cube stays put in the gripper."""
    times = pick_place.joint_plan.times
    window = (times >= 4.6) & (times <= 7.2)
    assert times[window][-1] - times[window][0] >= 2.0
    T = pick_place.replay.tcp_achieved["gripper"][window]
    cube = pick_place.replay.body_pos["cube"][window]
    p_tcp_cube = np.einsum("nji,nj->ni", T[:, :3, :3], cube - T[:, :3, 3])
    slip = np.linalg.norm(p_tcp_cube - p_tcp_cube[0], axis=1).max()
    assert slip < 0.01, f"cube slipped {slip * 1e3:.1f} mm in the gripper"


def test_simulated_finger_opening_matches_the_commanded_aperture(pick_place) -> None:  # type: ignore[no-untyped-def]
    """While the gripper is free (no cube between the pads) opening = command within 3 mm."""
    plan = pick_place.tool_plan.tool("gripper").effector
    measured = pick_place.replay.effector_measured["gripper"]
    times = pick_place.joint_plan.times
    steady = np.abs(np.gradient(plan.aperture_m, times)) < 1e-6
    free = steady & ((times < 3.4) | (times > 9.6))
    assert free.sum() > 30
    err = np.abs(measured[free] - plan.aperture_m[free])
    assert err.max() < 0.003


def test_replay_tracks_the_joint_plan_closely(pick_place) -> None:  # type: ignore[no-untyped-def]
    summary = pick_place.replay.summary()
    assert summary["tracking_pos_err_mm"]["mean"] < 3.0
    assert summary["tracking_rot_err_deg"]["max"] < 1.0
    assert pick_place.replay.realtime_factor > 1.0


def test_aperture_command_is_calibrated_over_the_stroke(franka: Embodiment) -> None:
    """The embodiment's aperture -> ctrl map reproduces each aperture in sim within 3 mm."""
    model = franka.robot_spec().compile()
    data = mujoco.MjData(model)
    key = model.key("home").id
    act = model.actuator("gripper/fingers").id
    for aperture in np.linspace(0.0, gripper.STROKE_M, 6):
        mujoco.mj_resetDataKeyframe(model, data, key)
        data.ctrl[act] = gripper.ctrl_from_aperture(aperture)
        for _ in range(600):
            mujoco.mj_step(model, data)
        opening = gripper.finger_opening_m(model, data, prefix="gripper/")
        assert abs(opening - aperture) < 0.003, (aperture, opening)


def test_scripted_plan_starts_at_the_home_pose(franka: Embodiment) -> None:
    plan = pick_place_plan(franka, PickPlaceTask())
    T0 = franka.fk(franka.home_q)["gripper"]
    np.testing.assert_allclose(plan.tool("gripper").T_base_tcp[0], T0, atol=1e-9)


@pytest.mark.parametrize("backend", ["mink", "placo"])
def test_both_ik_backends_track_a_6dof_trajectory_on_the_franka(backend: str) -> None:
    from tcidm_core import ToolPlan
    from tcidm_core.motion import wobble_trajectory

    robot = load_registry().create("franka_2f85", overrides=[f"ik.backend={backend}"])
    times, T = wobble_trajectory(robot.fk(robot.home_q)["gripper"], 150, fps=30.0)
    jp = robot.solve(ToolPlan.single("gripper", times, T), q0=robot.home_q)
    assert jp.reachable.all()
    assert jp.ik_pos_err_m.max() < 1e-3
    assert np.rad2deg(jp.ik_rot_err_rad.max()) < 0.1
    assert jp.actuator_names[-1] == "gripper/fingers"


def test_pick_and_place_succeeds_with_the_placo_backend() -> None:
    robot = load_registry().create("franka_2f85", overrides=["ik.backend=placo"])
    outcome = run_pick_place(robot, PickPlaceTask(cube_xy=(0.55, 0.1), target_xy=(0.4, -0.2)))
    assert outcome.success, outcome.report()


def test_binary_grip_holds_through_noise_near_the_object_width_and_releases_when_open() -> None:
    from tcidm_core.effector import binary_grip
    from tcidm_core.errors import ConfigError

    # open, closing onto a cube (0.59), a noisy estimate up to 0.8 while carrying, then open
    aperture = np.r_[np.ones(5), 0.59, 0.6, 0.72, 0.8, 0.66, 0.75, 0.9, 1.0, 0.69, 1.0]
    closed = binary_grip(aperture, close_below=0.7, open_above=0.85)
    np.testing.assert_array_equal(closed, [0] * 5 + [1] * 6 + [0, 0, 1, 0])
    single_threshold = aperture < 0.7
    assert not single_threshold[7:9].any(), "a single threshold would drop the cube here"
    with pytest.raises(ConfigError, match="close_below <= open_above"):
        binary_grip(aperture, close_below=0.9, open_above=0.8)
