"""Model test in the manner of MuJoCo Menagerie's: every registered embodiment's simulated and IK
models, and the scenes the project builds (the pick-and-place demo, the xylophone, the hand
tasks), compile, step 1 s from the keyframe `home` with no MuJoCo warning, and `home` lies
within the joint ranges (and its commands within the actuators' control ranges).

Scenes drop keyframes (free-jointed objects change the state size): they start from the robot's
`home` copied by joint and actuator name, as a replay does.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from tcidm_core.demos.hand_tasks import TASKS, add_task_objects, hand_task_scene
from tcidm_core.demos.pick_place import PickPlaceTask, pick_place_scene
from tcidm_core.demos.xylophone import xylophone_scene
from tcidm_core.demos.xylophone_chain import xylophone_of
from tcidm_core.embodiment import Embodiment
from tcidm_core.hands.human_mjcf import human_hand_spec
from tcidm_core.registry import load_registry
from tcidm_core.sim.scene import compose_scene
from tcidm_core.sim.xylophone import Xylophone

REGISTRY = load_registry()
EMBODIMENTS = sorted(REGISTRY.embodiments)
HANDS = [n for n in EMBODIMENTS if REGISTRY.create(n).config.effector_head == "hand"]
RANGE_TOL = 1e-9
HINGE_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
FREE, BALL = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
SIM_S = 1.0


VARIANTS = [*EMBODIMENTS, *(f"{hand}:mount.base=float" for hand in HANDS)]
"""Each embodiment in its default config, and each hand floating (the hand-only tests')."""


def _robot(name: str) -> Embodiment:
    """`NAME` or `NAME:KEY=VALUE,...` (config overrides)."""
    name, _, overrides = name.partition(":")
    return REGISTRY.create(name, overrides=[o for o in overrides.split(",") if o])


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    """MuJoCo's warning counters that are not zero, by name (`mjtWarning`)."""
    return {
        mujoco.mjtWarning(i).name: int(data.warning[i].number)
        for i in range(len(data.warning))
        if data.warning[i].number
    }


def _step(model: mujoco.MjModel, data: mujoco.MjData, seconds: float = SIM_S) -> None:
    """Step `seconds` of simulated time; no warning, and the state stays finite."""
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
    assert _warnings(data) == {}, f"MuJoCo warnings after {seconds:g} s: {_warnings(data)}"
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


def _home_outside(model: mujoco.MjModel) -> list[str]:
    """Joints whose `home` position, and actuators whose `home` command, are out of range."""
    key = model.key("home")
    bad = []
    for j in range(model.njnt):
        if not model.jnt_limited[j] or int(model.jnt_type[j]) not in HINGE_SLIDE:
            continue
        q = key.qpos[model.jnt_qposadr[j]]
        lo, hi = model.jnt_range[j]
        if not lo - RANGE_TOL <= q <= hi + RANGE_TOL:
            bad.append(f"joint {model.joint(j).name} = {q:.4g} not in [{lo:.4g}, {hi:.4g}]")
    for a in range(model.nu):
        if not model.actuator_ctrllimited[a]:
            continue
        u = key.ctrl[a]
        lo, hi = model.actuator_ctrlrange[a]
        if not lo - RANGE_TOL <= u <= hi + RANGE_TOL:
            bad.append(f"actuator {model.actuator(a).name} = {u:.4g} not in [{lo:.4g}, {hi:.4g}]")
    return bad


def _checked_joints(model: mujoco.MjModel) -> int:
    return sum(
        bool(model.jnt_limited[j]) and int(model.jnt_type[j]) in HINGE_SLIDE
        for j in range(model.njnt)
    )


def _start_at_home(robot: Embodiment, scene: mujoco.MjModel) -> mujoco.MjData:
    """Scene data at the robot's `home` (joint positions and commands copied by name)."""
    own = robot.robot_spec().compile()
    key = own.key("home")
    data = mujoco.MjData(scene)
    for j in range(own.njnt):
        if int(own.jnt_type[j]) == FREE:
            continue
        width = 4 if int(own.jnt_type[j]) == BALL else 1
        src, dst = own.jnt_qposadr[j], scene.joint(own.joint(j).name).qposadr[0]
        data.qpos[dst : dst + width] = key.qpos[src : src + width]
    for a in range(own.nu):
        data.ctrl[scene.actuator(own.actuator(a).name).id] = key.ctrl[a]
    if own.nmocap:
        for b in range(own.nbody):
            mocap = own.body_mocapid[b]
            if mocap >= 0:
                dst = scene.body_mocapid[scene.body(own.body(b).name).id]
                data.mocap_pos[dst] = key.mpos[mocap]
                data.mocap_quat[dst] = key.mquat[mocap]
    mujoco.mj_forward(scene, data)
    return data


def test_every_built_in_embodiment_is_tested() -> None:
    built_in = {"franka_2f85", "franka_mallet", "ur5_dual_mallets", "sawyer_metaworld"}
    assert built_in | {"inspire_rh56", "brainco_revo2"} <= set(EMBODIMENTS)
    assert set(HANDS) >= {"inspire_rh56", "brainco_revo2"}


@pytest.mark.parametrize("name", VARIANTS)
def test_the_robot_model_compiles_holds_home_in_range_and_steps_1s_clean(name: str) -> None:
    robot = _robot(name)
    model = robot.robot_spec().compile()
    assert _home_outside(model) == []
    assert _checked_joints(model) > 0
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    _step(model, data)


@pytest.mark.parametrize("name", VARIANTS)
def test_the_ik_model_compiles_with_home_in_range(name: str) -> None:
    robot = _robot(name)
    model = robot.ik_model
    assert _home_outside(model) == []
    robot.check_q(robot.home_q, "home")  # the URDF's / datasheet's ranges too
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    assert _warnings(data) == {}


def test_the_pick_and_place_demo_scene_steps_1s_clean() -> None:
    robot = _robot("franka_2f85")
    model = pick_place_scene(robot, PickPlaceTask()).compile()
    data = _start_at_home(robot, model)
    cube_z = data.body("cube").xpos[2]
    _step(model, data)
    assert abs(data.body("cube").xpos[2] - cube_z) < 2e-3  # the cube rests on the table


def test_the_xylophone_scene_steps_1s_clean() -> None:
    robot = _robot("ur5_dual_mallets")
    xylo: Xylophone = xylophone_of(robot)
    model = xylophone_scene(robot, xylo).compile()
    data = _start_at_home(robot, model)
    bars = [b for b in range(model.nbody) if model.body(b).name.startswith("xylophone/bar_")]
    z0 = data.xpos[bars, 2].copy()
    _step(model, data)
    assert len(bars) == len(xylo.bars)
    assert np.abs(data.xpos[bars, 2] - z0).max() < 2e-3  # the bars hang still on their springs


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("name", HANDS)
def test_the_hand_task_scenes_step_1s_clean(name: str, task: str) -> None:
    robot = _robot(name)
    model = hand_task_scene(robot, task).compile()
    data = _start_at_home(robot, model)
    _step(model, data)


@pytest.mark.parametrize("task", TASKS)
def test_the_human_hand_plan_scenes_compile(task: str) -> None:
    spec = compose_scene(human_hand_spec(), cameras=())
    add_task_objects(spec, task)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert _warnings(data) == {}


def test_the_checks_catch_a_home_out_of_range_and_an_unstable_model(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working dir
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    body = spec.worldbody.add_body(name="link")
    body.add_joint(name="hinge", range=[0.0, 1.0], limited=mujoco.mjtLimited.mjLIMITED_TRUE)
    body.add_geom(size=[0.05, 0, 0])
    spec.add_key(name="home", qpos=[2.0])
    model = spec.compile()
    assert _home_outside(model) == ["joint hinge = 2 not in [0, 1]"]
    data = mujoco.MjData(model)
    data.qvel[0] = np.nan  # what an unstable model reaches: MuJoCo warns and resets
    with pytest.raises(AssertionError, match="BADQVEL"):
        _step(model, data, seconds=0.01)
