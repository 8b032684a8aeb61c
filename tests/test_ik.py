"""IK backends (mink on MJCF, placo on URDF) behind one interface, checked against oracles.

Forward kinematics is checked against pinocchio on the URDF file; joint limits are re-read from the
URDF with xml.etree, independently of `ArmLimits`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from ik_robots import ArmIKRobot

from tcidm_core.bench.ik import bench_ik, format_table
from tcidm_core.errors import IKError
from tcidm_core.ik.base import ArmLimits, IKBackend, IKSettings, pose_errors, solve_trajectory
from tcidm_core.ik.mink_backend import MinkIK
from tcidm_core.ik.placo_backend import PlacoIK
from tcidm_core.motion import Keyframe, sample_keyframes, wobble_trajectory
from tcidm_core.urdf import load_urdf, mjspec_from_urdf

FPS = 30.0
BACKENDS = ("mink", "placo")
SETTINGS = IKSettings()


def make_backend(
    kind: str,
    robot: ArmIKRobot,
    settings: IKSettings = SETTINGS,
    frames: tuple[str, ...] | None = None,
    joint_names: tuple[str, ...] | None = None,
    model: mujoco.MjModel | None = None,
) -> IKBackend:
    frames = frames or (robot.tcp_frame,)
    joint_names = joint_names or robot.joint_names
    limits = ArmLimits(joint_names, robot.limits.lower, robot.limits.upper, robot.limits.velocity)
    if kind == "mink":
        return MinkIK(model or robot.model, joint_names, frames, settings, limits, robot.q_home)
    return PlacoIK(robot.urdf_path, joint_names, frames, settings, limits, robot.q_home)


@dataclass(frozen=True)
class UrdfLimits:
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray


def urdf_limits(path: Path, joint_names: tuple[str, ...]) -> UrdfLimits:
    """Joint limits parsed straight from the URDF text (not through ArmLimits or yourdfpy)."""
    joints = {j.get("name"): j for j in ET.parse(path).getroot().iter("joint")}
    rows = []
    for name in joint_names:
        limit = joints[name].find("limit")
        assert limit is not None, f"URDF joint {name} has no <limit>"
        rows.append([float(limit.get(key, "nan")) for key in ("lower", "upper", "velocity")])
    table = np.array(rows)
    return UrdfLimits(lower=table[:, 0], upper=table[:, 1], velocity=table[:, 2])


def assert_within_urdf_limits(q: np.ndarray, times_s: np.ndarray, limits: UrdfLimits) -> None:
    assert np.all(q >= limits.lower - 1e-9), "a joint went below its URDF lower limit"
    assert np.all(q <= limits.upper + 1e-9), "a joint went above its URDF upper limit"
    step = np.abs(np.diff(q, axis=0))
    max_step = limits.velocity[None, :] * np.diff(times_s)[:, None]
    assert np.all(step <= max_step + 1e-12), (
        f"velocity limit violated: worst step {np.max(step / max_step):.6f} x v_max dt"
    )


def urdf_origin_xyz(path: Path, joint: str) -> np.ndarray:
    node = next(j for j in ET.parse(path).getroot().iter("joint") if j.get("name") == joint)
    origin = node.find("origin")
    xyz = origin.get("xyz", "0 0 0") if origin is not None else "0 0 0"
    return np.array([float(v) for v in xyz.split()])


def chain_joints(path: Path, tip_link: str) -> list[str]:
    """Names of the joints from the URDF root to `tip_link`, root first."""
    parent_joint = {
        j.find("child").get("link"): j  # type: ignore[union-attr]
        for j in ET.parse(path).getroot().iter("joint")
    }
    names: list[str] = []
    link = tip_link
    while link in parent_joint:
        joint = parent_joint[link]
        names.append(str(joint.get("name")))
        link = str(joint.find("parent").get("link"))  # type: ignore[union-attr]
    return names[::-1]


def random_configurations(robot: ArmIKRobot, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.limits.lower, robot.limits.upper, size=(n, len(robot.joint_names)))


# -- forward kinematics ------------------------------------------------------------------------


@pytest.mark.parametrize("kind", BACKENDS)
def test_fk_matches_pinocchio_oracle_on_the_urdf(panda_ik: ArmIKRobot, kind: str) -> None:
    backend = make_backend(kind, panda_ik)
    model = pin.buildModelFromUrdf(str(panda_ik.urdf_path))
    data = model.createData()
    idx_q = [model.joints[model.getJointId(name)].idx_q for name in panda_ik.joint_names]
    tcp_id = model.getFrameId(panda_ik.tcp_frame)
    assert tcp_id < model.nframes, "pinocchio does not see the tcp link"
    positions = []
    for q in random_configurations(panda_ik, 60):
        q_pin = pin.neutral(model)
        q_pin[idx_q] = q
        pin.framesForwardKinematics(model, data, q_pin)
        T_oracle = data.oMf[tcp_id].homogeneous
        T_backend = backend.fk(q)[panda_ik.tcp_frame]
        dp, dr = pose_errors(T_oracle, T_backend)
        assert dp < 1e-6 and dr < 1e-6, f"{kind} FK differs from pinocchio: {dp} m, {dr} rad"
        positions.append(T_oracle[:3, 3])
    assert np.ptp(np.array(positions), axis=0).min() > 0.3, "configurations barely differ"


# -- tracking ----------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", BACKENDS)
def test_smooth_6dof_trajectory_is_tracked_within_tolerance(
    panda_ik: ArmIKRobot, kind: str
) -> None:
    backend = make_backend(kind, panda_ik)
    T_start = backend.fk(panda_ik.q_home)[panda_ik.tcp_frame]
    times, T = wobble_trajectory(T_start, n=150, fps=FPS)
    sol = solve_trajectory(
        backend, {panda_ik.tcp_frame: T}, times, panda_ik.limits, SETTINGS, q0=panda_ik.q_home
    )
    assert sol.q.shape == (150, 7)
    assert np.max(np.abs(sol.q - panda_ik.q_home)) > 0.1, "the arm hardly moved"
    assert sol.reachable.all()
    assert sol.pos_err_m.max() <= 1e-3
    assert np.rad2deg(sol.rot_err_rad.max()) <= 0.1
    assert not sol.velocity_clamped.any()


@pytest.mark.parametrize("kind", BACKENDS)
def test_free_start_converges_to_the_first_waypoint(panda_ik: ArmIKRobot, kind: str) -> None:
    backend = make_backend(kind, panda_ik)
    q_far = panda_ik.q_home + np.array([0.4, 0.3, -0.3, 0.4, 0.3, -0.3, 0.4])
    T_start = backend.fk(q_far)[panda_ik.tcp_frame]
    times, T = wobble_trajectory(T_start, n=60, fps=FPS)
    sol = solve_trajectory(
        backend,
        {panda_ik.tcp_frame: T},
        times,
        panda_ik.limits,
        SETTINGS,
        q0=None,
        q_home=panda_ik.q_home,
    )
    assert np.max(np.abs(sol.q[0] - panda_ik.q_home)) > 0.2, "no free jump to the first waypoint"
    assert sol.reachable.all()
    assert_within_urdf_limits(
        sol.q[1:], times[1:], urdf_limits(panda_ik.urdf_path, panda_ik.joint_names)
    )


@pytest.mark.parametrize("kind", BACKENDS)
def test_two_frames_are_solved_in_one_qp(panda_ik: ArmIKRobot, kind: str) -> None:
    # Second frame: the link moved by the 4th arm joint (the elbow), a site of the same pose in MJCF.
    elbow = next(
        str(j.find("child").get("link"))  # type: ignore[union-attr]
        for j in ET.parse(panda_ik.urdf_path).getroot().iter("joint")
        if j.get("name") == panda_ik.joint_names[3]
    )
    spec = mjspec_from_urdf(load_urdf(panda_ik.urdf_path))
    spec.body(panda_ik.tcp_frame).add_site(name=panda_ik.tcp_frame)
    spec.body(elbow).add_site(name=elbow)
    frames = (panda_ik.tcp_frame, elbow)
    backend = make_backend(kind, panda_ik, frames=frames, model=spec.compile())
    # Consistent targets for both frames: FK of a smooth joint motion the arm can follow.
    times = np.arange(90) / FPS
    wave = np.sin(2 * np.pi * times / times[-1])[:, None] * np.array(
        [0.3, 0.2, 0.3, 0.3, 0.3, 0.2, 0.3]
    )
    q_ref = panda_ik.q_home + wave
    poses = [backend.fk(q) for q in q_ref]
    targets = {frame: np.array([p[frame] for p in poses]) for frame in frames}
    sol = solve_trajectory(backend, targets, times, panda_ik.limits, SETTINGS, q0=panda_ik.q_home)
    assert sol.reachable.all(), f"worst error {sol.pos_err_m.max() * 1e3:.3f} mm over both frames"
    # The elbow target pins the redundancy, so the joints follow the reference closely.
    assert np.max(np.abs(sol.q - q_ref)) < 0.02


# -- limits and unreachable targets ------------------------------------------------------------


@pytest.mark.parametrize("kind", BACKENDS)
def test_unreachable_waypoints_are_flagged_and_limits_hold(panda_ik: ArmIKRobot, kind: str) -> None:
    backend = make_backend(kind, panda_ik)
    path = panda_ik.urdf_path
    T_start = backend.fk(panda_ik.q_home)[panda_ik.tcp_frame]
    T_far = T_start.copy()
    T_far[:3, 3] = [1.5 * np.cos(0.3), 1.5 * np.sin(0.3), T_start[2, 3]]  # 1.5+ m from the base
    keyframes = [Keyframe(0.0, T_start), Keyframe(2.0, T_far), Keyframe(3.0, T_far)]
    times, T, _ = sample_keyframes(keyframes, FPS)
    sol = solve_trajectory(
        backend, {panda_ik.tcp_frame: T}, times, panda_ik.limits, SETTINGS, q0=panda_ik.q_home
    )

    # Reach bound from the URDF: the tool is at most the summed link offsets from the first joint.
    chain = chain_joints(path, panda_ik.tcp_frame)
    shoulder = urdf_origin_xyz(path, chain[0])
    reach_m = sum(float(np.linalg.norm(urdf_origin_xyz(path, j))) for j in chain[1:])
    distance_m = np.linalg.norm(T[:, :3, 3] - shoulder, axis=1)
    far = distance_m > reach_m + 0.05
    assert far.sum() >= 20, "the test trajectory does not leave the workspace"
    assert not sol.reachable[far].any()
    assert np.all(sol.pos_err_m[far] >= distance_m[far] - reach_m)
    assert sol.reachable[:5].all(), "the start of the path is reachable and must be flagged so"
    assert_within_urdf_limits(sol.q, times, urdf_limits(path, panda_ik.joint_names))
    # With the target parked out of reach, the arm settles instead of chattering.
    speed = np.abs(np.diff(sol.q[-15:], axis=0)) / np.diff(times[-15:])[:, None]
    assert np.all(speed <= 0.05 * panda_ik.limits.velocity)


@pytest.mark.parametrize("kind", BACKENDS)
def test_jump_target_keeps_velocity_limits_and_is_flagged(panda_ik: ArmIKRobot, kind: str) -> None:
    backend = make_backend(kind, panda_ik)
    n, k_jump = 60, 10
    times = np.arange(n) / FPS
    T = np.repeat(backend.fk(panda_ik.q_home)[panda_ik.tcp_frame][None], n, axis=0)
    T[k_jump:, 1, 3] += 0.3  # 0.3 m in one frame: about 9 m/s
    sol = solve_trajectory(
        backend, {panda_ik.tcp_frame: T}, times, panda_ik.limits, SETTINGS, q0=panda_ik.q_home
    )
    limits = urdf_limits(panda_ik.urdf_path, panda_ik.joint_names)
    assert_within_urdf_limits(sol.q, times, limits)
    step_ratio = np.abs(np.diff(sol.q, axis=0)) / (limits.velocity * np.diff(times)[:, None])
    assert step_ratio.max() > 0.9, "the jump did not drive any joint to its velocity limit"
    assert not sol.velocity_clamped.any(), "the backend itself must honour the velocity limit"
    assert sol.reachable[:k_jump].all()
    assert not sol.reachable[k_jump]
    assert sol.pos_err_m[k_jump] > 0.1
    assert sol.reachable[-15:].all(), "the arm did not catch up with the (reachable) target"


# -- set-up errors -----------------------------------------------------------------------------


@pytest.mark.parametrize("kind", BACKENDS)
def test_unknown_joint_name_raises_ikerror_listing_valid_names(
    panda_ik: ArmIKRobot, kind: str
) -> None:
    bad = (*panda_ik.joint_names[:-1], "no_such_joint")
    with pytest.raises(IKError) as info:
        make_backend(kind, panda_ik, joint_names=bad)
    message = str(info.value)
    assert "no_such_joint" in message
    assert all(name in message for name in panda_ik.joint_names)


@pytest.mark.parametrize("kind", BACKENDS)
def test_unknown_frame_name_raises_ikerror_listing_valid_names(
    panda_ik: ArmIKRobot, kind: str
) -> None:
    with pytest.raises(IKError) as info:
        make_backend(kind, panda_ik, frames=("no_such_frame",))
    message = str(info.value)
    assert "no_such_frame" in message
    assert panda_ik.tcp_frame in message


@pytest.mark.parametrize("kind", BACKENDS)
def test_target_for_unknown_frame_raises_ikerror(panda_ik: ArmIKRobot, kind: str) -> None:
    backend = make_backend(kind, panda_ik)
    times = np.arange(3) / FPS
    T = np.repeat(np.eye(4)[None], 3, axis=0)
    with pytest.raises(IKError, match=panda_ik.tcp_frame):
        solve_trajectory(backend, {"no_such_frame": T}, times, panda_ik.limits, SETTINGS)


# -- benchmark ---------------------------------------------------------------------------------


def test_bench_ik_reports_every_backend_in_an_aligned_table(panda_ik: ArmIKRobot) -> None:
    backends = {kind: make_backend(kind, panda_ik) for kind in BACKENDS}
    T_start = backends["mink"].fk(panda_ik.q_home)[panda_ik.tcp_frame]
    times, T = wobble_trajectory(T_start, n=40, fps=FPS)
    rows = bench_ik(
        backends,
        panda_ik.limits,
        SETTINGS,
        times,
        {panda_ik.tcp_frame: T},
        panda_ik.q_home,
        repeats=2,
    )
    assert [row["backend"] for row in rows] == list(BACKENDS)
    for row in rows:
        assert row["waypoints"] == 40 and row["reachable_frac"] == 1.0
        assert row["waypoints_per_s"] == pytest.approx(1e6 / row["us_per_waypoint"])
        assert 0.0 <= row["pos_err_mean_mm"] <= row["pos_err_max_mm"] <= 1.0
    lines = format_table(rows).splitlines()
    assert len(lines) == 2 + len(BACKENDS)
    assert lines[0].split()[0] == "backend" and lines[2].startswith("mink")
    assert len({len(line) for line in lines}) == 1, "columns are not aligned"
