"""Meta-World: the MuJoCo 4 shim, the sawyer_metaworld plugin, bundles and oracle replay."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pytest

from tcidm_core.metaworld import INSTALL, available

pytestmark = pytest.mark.skipif(
    not available(), reason=f"metaworld is not installed; install it with: {INSTALL}"
)


@pytest.fixture(scope="module")
def robot():  # type: ignore[no-untyped-def]
    from tcidm_core.registry import load_registry

    return load_registry().create("sawyer_metaworld")


def test_shim_writes_the_weld_row_that_meta_world_cannot() -> None:
    from tcidm_core.metaworld.compat import ORIGINAL, WELD_RELPOSE, WELD_TORQUE_SCALE
    from tcidm_core.metaworld.env import make_env

    env = make_env("reach-v3", 0)
    weld = int(np.flatnonzero(env.model.eq_type == mujoco.mjtEq.mjEQ_WELD)[0])
    assert env.model.eq_data.shape[1] == 12  # MuJoCo 4: Meta-World's 11 values do not fit
    np.testing.assert_array_equal(env.model.eq_data[weld, :10], WELD_RELPOSE)
    assert env.model.eq_data[weld, 10] == WELD_TORQUE_SCALE
    with pytest.raises(ValueError):
        ORIGINAL["reset_mocap_welds"](env)


def test_scripted_reach_succeeds_under_the_shim(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tcidm_core.metaworld.film import FilmOptions, film_expert

    run = film_expert(robot, "reach-v3", 0, tmp_path / "gt", FilmOptions(video=False))
    assert run.success and run.success_step is not None and run.success_step < 150


def test_tcp_between_the_fingertips_z_out_y_closing(robot) -> None:  # type: ignore[no-untyped-def]
    model = robot.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    R = data.site("tcp").xmat.reshape(3, 3)
    p = data.site("tcp").xpos
    right, left = data.site("rightEndEffector").xpos, data.site("leftEndEffector").xpos
    np.testing.assert_allclose(p, (right + left) / 2, atol=1e-6)
    out = p - data.body("hand").xpos  # from the hand out along the fingers
    assert R[:, 2] @ out / np.linalg.norm(out) > 0.999
    closing = (left - right) / np.linalg.norm(left - right)
    assert abs(R[:, 1] @ closing) > 0.999
    np.testing.assert_allclose(robot.fk(robot.home_q)["gripper"][:3, 3], p, atol=1e-6)


def test_aperture_map_holds_in_simulation(robot) -> None:  # type: ignore[no-untyped-def]
    from tcidm_plugins.sawyer_metaworld import gripper

    model = robot.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for target in (0.08, 0.05, 0.03, 0.02):
        for name, value in robot.aperture_ctrl("gripper", np.array([target])).items():
            data.ctrl[model.actuator(name).id] = value[0]
        for _ in range(800):
            mujoco.mj_step(model, data)
        assert abs(gripper.opening_m(model, data) - target) < 5e-4
    r, left = gripper.ctrl_from_aperture(np.array([0.06, 0.025]))
    np.testing.assert_allclose(gripper.aperture_from_ctrl(r, left), [0.06, 0.025], atol=1e-12)


def test_bundle_from_meta_world_loads_and_its_camera_is_right(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tcidm_core.metaworld.film import FilmOptions, film_expert
    from tcidm_core.perception.bundle import load_bundle

    options = FilmOptions(camera="corner", width=240, height=240, max_steps=12, depth="rel")
    film_expert(robot, "reach-v3", 0, tmp_path / "b", options)
    bundle = load_bundle(tmp_path / "b")
    assert bundle.n_frames == 5 and bundle.embodiment == "sawyer_metaworld"
    assert bundle.relative_depth is not None and bundle.relative_depth.shape[0] == 5
    # The relative depth is the perception bench's stand-in (affine depth, 1 % drifting
    # correlated error): affine in the metric depth only up to errors of about that size.
    truth = np.load(tmp_path / "b" / "ground_truth.npz")
    d0, rel0 = bundle.depth0_m, bundle.relative_depth[0]
    ok = (d0 > 0) & (rel0 > 0)
    resid = (rel0[ok] - truth["rel_shift"][0]) / truth["rel_scale"][0] / d0[ok] - 1.0
    assert bundle.relative_kind == "depth"
    assert 0.005 < float(np.median(np.abs(resid))) < 0.05
    # K, T_base_camera and the half turn: rays cast through the bundle's camera into the same
    # scene hit where the flipped depth render says (visible geom groups 0-2).
    from tcidm_core.metaworld.env import make_env

    env = make_env("reach-v3", 0)
    mujoco.mj_forward(env.model, env.data)
    v, u = np.mgrid[10:230:20, 10:230:20]
    uv = np.column_stack([u.ravel(), v.ravel()]).astype(np.float64)
    groups = np.array([1, 1, 1, 0, 0, 0], np.uint8)
    cam = bundle.camera
    rays = cam.backproject(uv, np.ones(len(uv))) @ cam.T_base_camera[:3, :3].T  # unit z-depth
    geom = np.zeros(1, np.int32)
    z_ray = np.array(
        [
            mujoco.mj_ray(env.model, env.data, cam.T_base_camera[:3, 3], r, groups, 1, -1, geom)
            for r in rays
        ]
    )
    z_render = bundle.depth0_m[v.ravel(), u.ravel()]
    both = (z_ray > 0) & (z_render > 0)
    assert both.mean() > 0.4  # the upper part is sky (no depth)
    assert np.mean(np.abs(z_ray[both] - z_render[both]) < 0.01) > 0.95


def test_oracle_replay_of_an_easy_task_succeeds(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tcidm_core.effector import GripperState
    from tcidm_core.metaworld.film import FilmOptions, T_hand_tcp, film_expert
    from tcidm_core.metaworld.replay import replay_plan
    from tcidm_core.render.ground_truth import GroundTruth
    from tcidm_core.tool_plan import ToolPlan

    film_expert(robot, "drawer-close-v3", 0, tmp_path / "gt", FilmOptions(video=False))
    truth = GroundTruth.load(tmp_path / "gt")
    aperture = GripperState.from_metres(truth.aperture_m, robot.gripper_stroke_m("gripper"))
    plan = ToolPlan.single("gripper", truth.times, truth.T_base_tcp, aperture)
    result = replay_plan(robot, "drawer-close-v3", 0, plan, truth.q[0], T_hand_tcp(robot))
    assert result.execution.success
    assert result.execution.tcp_err_m.mean() < 0.05  # 3.6 cm measured (pushing the drawer)


def _film_and_perceive(  # type: ignore[no-untyped-def]
    robot, task: str, seed: int, camera: str, folder, overrides: list[dict[str, Any]]
) -> list[tuple[float, float, float]]:
    """Film `task` / `seed` from `camera` at 240 px (frame-0 depth) into `folder`, then perceive
    it with the plugin's `[perception]` settings updated by each of `overrides`: per override the
    TCP's mean position error (cm), mean and largest rotation error (deg)."""
    import dataclasses

    from tcidm_core.geometry import pose_errors
    from tcidm_core.metaworld.film import FilmOptions, film_expert
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.perception.settings import perception_settings
    from tcidm_core.render.ground_truth import GroundTruth

    film_expert(robot, task, seed, folder, FilmOptions(camera=camera, width=240, height=240))
    truth = GroundTruth.load(folder)
    settings = perception_settings(robot.config.table("perception"))
    errors = []
    for changes in overrides:
        run = dataclasses.replace(settings, **changes)
        plan = perceive(load_bundle(folder), robot, run).plan.tools[0]
        dp, dr = pose_errors(plan.T_base_tcp, truth.T_base_tcp)
        errors.append(
            (100 * float(dp.mean()), float(np.degrees(dr).mean()), float(np.degrees(dr).max()))
        )
    return errors


def test_the_held_orientation_keeps_the_wrist_from_the_video(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Meta-World's mocap holds the Sawyer's hand orientation and the plugin declares it
    (`[perception] hold_orientation_sd_deg`); from a push video (frame-0 depth only) the arm
    fit then places the TCP better than with a free wrist, its orientation about as well
    (2026-12-24, push-v3 seed 5 at 240 px: 0.66 cm / 3.5 deg mean held, 1.38 cm / 3.3 deg free;
    with the colour model learnt from a mask of every pixel the model touches, 0.92 / 3.6 and
    1.79 / 4.9)."""
    hold = robot.config.table("perception")["hold_orientation_sd_deg"]
    assert hold > 0
    errors = _film_and_perceive(
        robot, "push-v3", 5, "corner", tmp_path / "b", [{}, {"hold_orientation_sd_deg": 0.0}]
    )
    (held_cm, held_deg, held_max), (free_cm, free_deg, _) = errors
    assert held_cm < 1.5 and held_deg < 5.0 and held_max < 10.0, errors
    assert held_cm < 0.7 * free_cm and held_deg < 1.2 * free_deg, errors


def test_the_joint_filter_follows_the_experts_abrupt_turns(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Meta-World's experts turn abruptly (mocap targets) and the plugin declares it
    (`[perception] arm_accel_sd_rad_s2`); with the default 18 rad/s^2 the joint filter's
    prediction carries the old velocity past the reach's turn and the fit settles on a wrong
    arm (2026-12-24, reach-v3 seed 0 from corner2 at 240 px: 7.17 cm mean at 18, 1.98 cm at
    the plugin's 120)."""
    assert robot.config.table("perception")["arm_accel_sd_rad_s2"] > 18.0
    errors = _film_and_perceive(
        robot, "reach-v3", 0, "corner2", tmp_path / "b", [{}, {"arm_accel_sd_rad_s2": 18.0}]
    )
    (shipped_cm, _, _), (default_cm, _, _) = errors
    assert shipped_cm < 3.0 and shipped_cm < 0.5 * default_cm, errors


def test_the_closing_fingers_read_closed_seen_from_above(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The corner3 camera sees the thin white and cyan fingers from above, closing their stroke
    in 3-4 frames. At the plugin's 32 colour bins and 3 cm per frame for the opening the fit
    follows them (2026-12-24, window-close seed 3: 88 84 71 56 37 17 mm vs the truth's 88 83 70
    52 31 16); at 1 cm per frame it lags (88 86 77 66 61 54), and at 64 bins the fingers read as
    background and the opening stays near open (88 88 86 86 86 85)."""
    import dataclasses

    from tcidm_core.metaworld.film import FilmOptions, film_expert
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.perception.settings import perception_settings
    from tcidm_core.render.ground_truth import GroundTruth

    options = FilmOptions(camera="corner3", depth="f0", max_steps=36)
    film_expert(robot, "window-close-v3", 3, tmp_path / "b", options)
    truth = GroundTruth.load(tmp_path / "b").aperture_m
    assert truth[5] < 0.02  # the expert closes its fingers at the start
    settings = perception_settings(robot.config.table("perception"))
    assert (settings.arm_colour_bins, settings.arm_opening_sd_m) == (32, 0.03)
    close_m = 0.8 * robot.gripper_stroke_m("gripper")
    aperture = {}
    for bins, sd_m in ((32, 0.03), (32, 0.01), (64, 0.01)):
        run = dataclasses.replace(settings, arm_colour_bins=bins, arm_opening_sd_m=sd_m)
        plan = perceive(load_bundle(tmp_path / "b"), robot, run).plan.tools[0]
        aperture[bins, sd_m] = np.asarray(plan.effector.aperture_m)
    shipped = aperture[32, 0.03]
    assert np.abs(shipped - truth)[:6].max() < 0.012, shipped
    assert bool((shipped[3:] < close_m).all()), shipped
    assert np.abs(aperture[32, 0.01] - truth)[:6].max() > 0.025, aperture[32, 0.01]
    assert bool((aperture[64, 0.01] > close_m).all()), aperture[64, 0.01]


def test_the_fingers_reopen_after_the_press(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The Sawyer's fingers stop 18 mm apart (`gripper_closed_m`); the fit's finger models span
    that to the stroke. Models below it all looked alike, so a fit that slid among them had no
    way back: on button-press-wall (closed at the start, reopened at frame 17-19) the opening
    stayed at 9 mm to the end in all nine MT50 runs of 2026-12-24 (3 seeds x 3 cameras), and
    the task failed."""
    from tcidm_core.metaworld.film import FilmOptions, film_expert
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.perception.solve.tool_model import articulated_models
    from tcidm_core.render.ground_truth import GroundTruth

    levels = [m.aperture_m for m in articulated_models(robot, "gripper")]
    assert levels[0] == pytest.approx(robot.gripper_closed_m("gripper"))
    assert levels[-1] == pytest.approx(robot.gripper_stroke_m("gripper"))
    film_expert(robot, "button-press-wall-v3", 0, tmp_path / "b", FilmOptions(camera="corner"))
    truth = GroundTruth.load(tmp_path / "b").aperture_m
    plan = perceive(load_bundle(tmp_path / "b"), robot).plan.tools[0]
    closed = robot.grip_closed(np.asarray(plan.effector.aperture))
    true_closed = robot.grip_closed(truth / robot.gripper_stroke_m("gripper"))
    reopen = int(np.flatnonzero(true_closed)[-1]) + 1
    assert true_closed[5] and not true_closed[reopen:].any()  # the expert's press and release
    assert closed[5] and not closed[reopen + 2 :].any(), np.round(plan.effector.aperture, 2)
