"""The dual-UR5 mallet plugin: kinematics against pinocchio, limits, bimanual IK, collisions."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from tcidm_core import ToolPlan
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.motion import wobble_trajectory
from tcidm_core.registry import load_registry
from tcidm_core.tool_plan import ToolTrack
from tcidm_plugins.ur5_dual_mallets import mallet

TOOLS = ("left_mallet", "right_mallet")


@pytest.fixture(scope="module")
def ur5s() -> Embodiment:
    return load_registry().create("ur5_dual_mallets")


def _plan(times: np.ndarray, poses: dict[str, np.ndarray]) -> ToolPlan:
    tracks = tuple(
        ToolTrack(name, T, np.ones(len(times), bool), np.zeros(len(times)))
        for name, T in poses.items()
    )
    return ToolPlan(fps=30.0, times=times, tools=tracks)


def test_sim_tcps_match_pinocchio_on_the_same_urdf(ur5s: Embodiment) -> None:
    model = ur5s.robot_spec().compile()
    data = mujoco.MjData(model)
    pin_model = pin.buildModelFromUrdf(str(ur5s.urdf_path()))
    pin_data = pin_model.createData()
    qadr = [model.joint(j).qposadr[0] for j in ur5s.joint_names]
    lim = ur5s.limits
    rng = np.random.default_rng(2)
    for _ in range(30):
        q = rng.uniform(lim.lower, lim.upper)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        pin_q = np.zeros(pin_model.nq)
        for i, name in enumerate(ur5s.joint_names):
            pin_q[pin_model.joints[pin_model.getJointId(name)].idx_q] = q[i]
        pin.framesForwardKinematics(pin_model, pin_data, pin_q)
        for site in ("left/tcp", "right/tcp"):
            oMf = pin_data.oMf[pin_model.getFrameId(site)]
            sid = model.site(site).id
            np.testing.assert_allclose(data.site_xpos[sid], oMf.translation, atol=1e-6)
            np.testing.assert_allclose(data.site_xmat[sid].reshape(3, 3), oMf.rotation, atol=1e-6)


def test_tcp_is_the_mallet_head_centre_with_z_out_of_the_tool(ur5s: Embodiment) -> None:
    model = ur5s.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    for arm in ("left", "right"):
        tcp = model.site(f"{arm}/tcp").id
        head = model.geom(f"{arm}/mallet_head").id
        np.testing.assert_allclose(data.site_xpos[tcp], data.geom_xpos[head], atol=1e-9)
        flange = data.xpos[model.body(f"{arm}/tool0").id]
        z = data.site_xmat[tcp].reshape(3, 3)[:, 2]
        np.testing.assert_allclose(
            data.site_xpos[tcp] - flange, mallet.TOOL_LENGTH_M * z, atol=1e-9
        )
    assert data.ncon == 0  # home: no contact (base/shoulder meshes are excluded)


def test_published_ur5_limits_are_used(ur5s: Embodiment) -> None:
    lim = ur5s.limits
    np.testing.assert_allclose(lim.velocity, np.pi)
    assert lim.upper[ur5s.joint_names.index("left/shoulder_pan_joint")] == pytest.approx(2 * np.pi)
    assert lim.upper[ur5s.joint_names.index("right/elbow_joint")] == pytest.approx(np.pi)
    model = ur5s.robot_spec().compile()
    for i, name in enumerate(ur5s.joint_names):
        np.testing.assert_allclose(model.joint(name).range, [lim.lower[i], lim.upper[i]])


def test_mounting_and_tool_assignment_come_from_the_config() -> None:
    registry = load_registry()
    moved = registry.create("ur5_dual_mallets", overrides=["mount.left_pos_m=[0.0, 0.5, 0.1]"])
    model = moved.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xpos[model.body("left/base_link").id], [0.0, 0.5, 0.1])
    swapped = registry.create(
        "ur5_dual_mallets", overrides=["tools.left_mallet='right'", "tools.right_mallet='left'"]
    )
    assert swapped.arm_for("left_mallet").name == "right"
    with pytest.raises(ConfigError, match="valid keys"):
        registry.create("ur5_dual_mallets", overrides=["mount.left_height=1"]).robot_spec()


@pytest.mark.parametrize("backend", ["mink", "placo"])
def test_bimanual_ik_tracks_two_independent_trajectories_within_limits(backend: str) -> None:
    robot = load_registry().create("ur5_dual_mallets", overrides=[f"ik.backend={backend}"])
    T0 = robot.fk(robot.home_q)
    times, left = wobble_trajectory(T0["left_mallet"], 150, fps=30.0, radius_m=0.08)
    # The right mallet: another amplitude and period (3.3 s, then it holds its start pose).
    _, right = wobble_trajectory(T0["right_mallet"], 100, fps=30.0, radius_m=0.05, angle_rad=-0.3)
    right = np.concatenate([right, np.repeat(right[-1:], 50, axis=0)])
    offset = (left[:, :3, 3] - T0["left_mallet"][:3, 3]) - (
        right[:, :3, 3] - T0["right_mallet"][:3, 3]
    )
    assert np.linalg.norm(offset, axis=1).max() > 0.05  # the two paths really differ
    jp = robot.solve(_plan(times, {"left_mallet": left, "right_mallet": right}), q0=robot.home_q)
    assert jp.reachable.all(), np.flatnonzero(~jp.reachable)
    assert jp.ik_pos_err_m.max() < 1e-3
    assert np.rad2deg(jp.ik_rot_err_rad.max()) < 0.5
    lim = robot.limits
    assert np.all(jp.q >= lim.lower) and np.all(jp.q <= lim.upper)
    speed = np.abs(np.diff(jp.q, axis=0)) / np.diff(times)[:, None]
    assert np.all(speed <= lim.velocity)


def _crossing_plan(robot: Embodiment) -> ToolPlan:
    """Both mallets swap places at the same height in 2 s, then hold (min-jerk)."""
    from tcidm_core.motion import Keyframe, sample_keyframes

    T0 = robot.fk(robot.home_q)
    poses = {}
    for tool, other in (("left_mallet", "right_mallet"), ("right_mallet", "left_mallet")):
        goal = T0[tool].copy()
        goal[:3, 3] = T0[other][:3, 3]
        times, poses[tool], _ = sample_keyframes(
            [Keyframe(0.0, T0[tool]), Keyframe(2.0, goal), Keyframe(2.5, goal)], 30.0
        )
    return _plan(times, poses)


def _min_tool_distance_m(robot: Embodiment, q: np.ndarray) -> float:
    """Closest approach of the two mallets (all their geoms) and of each mallet to the other arm."""
    model = robot.ik_model
    data = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in robot.joint_names]
    pairs = robot.collision_pairs()[:2]  # type: ignore[attr-defined]
    ids = [(g1, g2) for g1, g2 in pairs]
    assert all(g1 and g2 for g1, g2 in ids)
    best = np.inf
    for qk in q:
        data.qpos[qadr] = qk
        mujoco.mj_kinematics(model, data)
        for g1, g2 in ids:
            for a in g1:
                for b in g2:
                    best = min(best, mujoco.mj_geomDistance(model, data, a, b, 0.5, None))
    return float(best)


def test_collision_avoidance_keeps_the_mallets_apart_when_their_targets_cross() -> None:
    registry = load_registry()
    guarded = registry.create("ur5_dual_mallets")
    plan = _crossing_plan(guarded)
    jp = guarded.solve(plan, q0=guarded.home_q)
    assert _min_tool_distance_m(guarded, jp.q) > 0.002
    assert not jp.reachable[30:45].all()  # they cannot both pass: reported, not forced
    lim = guarded.limits
    assert np.all(np.abs(np.diff(jp.q, axis=0)) / np.diff(jp.times)[:, None] <= lim.velocity)
    # Without the limit the same plan drives the mallets through each other.
    free = registry.create("ur5_dual_mallets", overrides=["model.collision_avoidance=false"])
    assert _min_tool_distance_m(free, free.solve(plan, q0=free.home_q).q) < 0.0
