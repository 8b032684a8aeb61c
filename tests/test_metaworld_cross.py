"""Cross-embodiment on Meta-World: the Franka + 2F-85 in a task scene with the Sawyer removed."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tcidm_core.metaworld import INSTALL, available

pytestmark = pytest.mark.skipif(
    not available(), reason=f"metaworld is not installed; install it with: {INSTALL}"
)


@pytest.fixture(scope="module")
def franka():  # type: ignore[no-untyped-def]
    from tcidm_core.registry import load_registry

    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def reach_plan(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Oracle ToolPlan of reach-v3 seed 0: the Sawyer's true TCP at the video's frames."""
    from tcidm_core.effector import GripperState
    from tcidm_core.metaworld.film import FilmOptions, film_expert
    from tcidm_core.registry import load_registry
    from tcidm_core.render.ground_truth import GroundTruth
    from tcidm_core.tool_plan import ToolPlan

    sawyer = load_registry().create("sawyer_metaworld")
    out = tmp_path_factory.mktemp("reach") / "gt"
    assert film_expert(sawyer, "reach-v3", 0, out, FilmOptions(video=False)).success
    truth = GroundTruth.load(out)
    stroke = sawyer.gripper_stroke_m("gripper")
    aperture = GripperState.from_metres(np.clip(truth.aperture_m, 0.0, stroke), stroke)
    return ToolPlan.single("gripper", truth.times, truth.T_base_tcp, aperture)


def test_sawyer_is_gone_objects_goal_and_reset_state_are_kept(franka) -> None:  # type: ignore[no-untyped-def]
    from tcidm_core.metaworld.cross import PREFIX, T_world_base, cross_scene
    from tcidm_core.metaworld.env import make_env

    ref = make_env("drawer-close-v3", 3)
    ref.reset()
    scene = cross_scene("drawer-close-v3", 3, franka, franka.home_q)
    model, data, env = scene.model, scene.data, scene.env
    names = [model.joint(j).name for j in range(model.njnt)]
    assert not any(n.startswith(("right_j", "r_close", "l_close")) for n in names)
    for body in ("base", "mocap", "right_l0", "right_hand", "pedestal"):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body) == -1
    assert model.nmocap == 0
    assert all(model.eq_type[i] != mujoco.mjtEq.mjEQ_WELD for i in range(model.neq))
    assert {n for n in names if n.startswith(PREFIX)} >= {PREFIX + j for j in franka.joint_names}
    # The reset's drawer position (qpos[9] in Meta-World's model), the goal and the drawer body.
    np.testing.assert_allclose(data.joint("goal_slidey").qpos, ref.data.joint("goal_slidey").qpos)
    assert abs(float(ref.data.joint("goal_slidey").qpos[0])) > 0.05  # the reset moved it
    np.testing.assert_allclose(model.body("drawer").pos, ref.model.body("drawer").pos)
    np.testing.assert_allclose(env._get_pos_objects(), ref._get_pos_objects(), atol=1e-9)
    np.testing.assert_allclose(model.site("goal").pos, ref.model.site("goal").pos)
    # Meta-World's hand names sit on the 2F-85: tcp_center between the pads, next to the TCP.
    pads = [data.site(PREFIX + f"gripper/{s}_pad").xpos for s in ("right", "left")]
    np.testing.assert_allclose(env.tcp_center, (pads[0] + pads[1]) / 2, atol=1e-9)
    assert np.linalg.norm(env.tcp_center - scene.tcp_world("gripper")) < 0.02
    np.testing.assert_allclose(
        data.body(PREFIX + "panda_link0").xpos, T_world_base()[:3, 3], atol=1e-9
    )
    ref.close()
    env.close()


def test_oracle_reach_on_the_franka_succeeds_by_meta_worlds_check(franka, reach_plan) -> None:  # type: ignore[no-untyped-def]
    from tcidm_core.metaworld.cross_replay import execute_cross

    ex = execute_cross(franka, "reach-v3", 0, reach_plan)
    assert ex.success and ex.success_step is not None and ex.success_step < 150
    assert ex.unreachable == 0
    assert float(ex.tcp_err_m.mean()) < 0.01


def test_a_plan_that_stays_at_the_start_does_not_reach(franka, reach_plan) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    from tcidm_core.metaworld.cross_replay import execute_cross

    tool = reach_plan.tools[0]
    still = np.repeat(tool.T_base_tcp[:1], reach_plan.n_frames, axis=0)
    plan = replace(reach_plan, tools=(replace(tool, T_base_tcp=still),))
    ex = execute_cross(franka, "reach-v3", 0, plan, max_steps=120)
    assert not ex.success and ex.steps == 120


def test_plan_frames_and_bad_input(franka, reach_plan) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    from tcidm_core.errors import ConfigError
    from tcidm_core.metaworld.cross import T_world_base, gripper_of
    from tcidm_core.metaworld.cross_replay import execute_cross, plan_in_base
    from tcidm_core.registry import load_registry

    T = T_world_base(np.array([0.1, 0.2, 0.0]), 0.3)
    moved = plan_in_base(reach_plan, T)
    np.testing.assert_allclose(T @ moved.tools[0].T_base_tcp, reach_plan.tools[0].T_base_tcp)
    two = replace(reach_plan, tools=(reach_plan.tools[0], replace(reach_plan.tools[0], name="b")))
    with pytest.raises(ConfigError, match="one gripper tool"):
        execute_cross(franka, "reach-v3", 0, two)
    with pytest.raises(ConfigError, match="no hand mapping"):
        gripper_of(load_registry().create("sawyer_metaworld"))


def test_bench_knows_the_franka_methods(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tcidm_core.errors import ConfigError
    from tcidm_core.metaworld.bench import episode_specs, format_table

    specs = episode_specs(["reach-v3"], [0], ["corner"], "f0", tmp_path, ("franka_oracle",))
    assert specs[0].methods == ("franka_oracle",)
    with pytest.raises(ConfigError, match="franka_sawyer"):
        episode_specs(["reach-v3"], [0], ["corner"], "f0", tmp_path, ("franka_sawyer",))
    row = {"task": "reach-v3", "seed": 0, "level": "easy", "oracle": True, "franka_oracle": False}
    table = format_table([row], ("oracle", "franka_oracle"))
    assert "| reach-v3 | easy | 1/1 | 0/1 |" in table
