"""Input checks at their boundaries: the FK tolerance of a bundle's T_base_tcp0, numbers that are
not numbers, and what the fuzz suite's loaders accept (tests/test_fuzz_inputs.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import BundleError, JointMismatchError, ShapeError, UnknownToolError
from tcidm_core.ik.base import pose_errors
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import FK_TOLERANCE, initial_poses
from tcidm_core.registry import load_registry
from tcidm_core.render import RenderOptions, render_bundle
from tcidm_core.validate import as_array, finite_number


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def bundle_dir(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    options = RenderOptions(seed=0, width=128, height=96, max_frames=2)
    return render_bundle(franka, tmp_path_factory.mktemp("checks") / "bundle", options)


def _with_tcp0(bundle_dir: Path, tmp_path: Path, T: np.ndarray) -> Path:
    folder = tmp_path / "b"
    shutil.copytree(bundle_dir, folder)
    meta = json.loads((folder / "meta.json").read_text())
    meta["T_base_tcp0"] = T.tolist()
    (folder / "meta.json").write_text(json.dumps(meta))
    return folder


def test_a_rendered_bundle_agrees_with_its_forward_kinematics(
    franka: Embodiment, bundle_dir: Path
) -> None:
    bundle = load_bundle(bundle_dir)
    assert bundle.q0 is not None
    d_m, d_rad = pose_errors(bundle.T_base_tcp0[""], franka.fk(bundle.q0)["gripper"])
    assert d_m < 1e-6 and np.degrees(d_rad) < 1e-4  # far inside the 5 mm / 3 deg tolerance


@pytest.mark.parametrize(
    ("offset_mm", "turn_deg", "refused"),
    [(4.0, 0.0, False), (6.0, 0.0, True), (0.0, 2.5, False), (0.0, 3.5, True)],
)
def test_t_base_tcp0_is_held_to_5_mm_and_3_deg_of_the_fk_of_q0(
    franka: Embodiment,
    bundle_dir: Path,
    tmp_path: Path,
    offset_mm: float,
    turn_deg: float,
    refused: bool,
) -> None:
    assert FK_TOLERANCE == (0.005, 3.0)
    T = np.array(json.loads((bundle_dir / "meta.json").read_text())["T_base_tcp0"])
    T[0, 3] += offset_mm * 1e-3
    a = np.deg2rad(turn_deg)
    T[:3, :3] = T[:3, :3] @ np.array(
        [[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]
    )
    bundle = load_bundle(_with_tcp0(bundle_dir, tmp_path, T))
    if refused:
        with pytest.raises(BundleError, match="from the forward kinematics of q0"):
            initial_poses(bundle, franka)
    else:
        np.testing.assert_allclose(initial_poses(bundle, franka)["gripper"], T)


def test_t_base_tcp0_for_a_tool_the_robot_lacks_is_refused(
    franka: Embodiment, bundle_dir: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "b"
    shutil.copytree(bundle_dir, folder)
    meta = json.loads((folder / "meta.json").read_text())
    meta["effector0"] = {"left_mallet": {}}
    (folder / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(UnknownToolError, match=r"effector0: unknown tool\(s\) \['left_mallet'\]"):
        initial_poses(load_bundle(folder), franka)


@pytest.mark.parametrize(
    ("value", "got"),
    [
        (["0.5", "1"], "got strings"),
        ([True, False], "got booleans"),
        ([1.0, None], "got values of type NoneType, float"),
        ([[1.0, 2.0], [3.0]], "ragged"),
        ([1j], "got complex numbers"),
        ([10**400], "integers too large for a float"),
        ({"x": 1}, "got values of type dict"),
    ],
)
def test_numbers_that_are_not_numbers_are_refused_not_converted(value: object, got: str) -> None:
    with pytest.raises(ShapeError, match=got):
        as_array(value, (None,), "q0")
    np.testing.assert_array_equal(as_array([1, 2.5], (2,), "q0"), [1.0, 2.5])


def test_finite_number_takes_ints_and_floats_only() -> None:
    assert finite_number(3) and finite_number(-2.5)
    assert not any(map(finite_number, [True, "3", None, float("nan"), float("inf"), 10**400]))


def test_replay_refuses_a_joint_plan_outside_the_joint_ranges(franka: Embodiment) -> None:
    n = 3

    def plan(q: np.ndarray) -> JointPlan:
        return JointPlan(
            times=np.arange(n) / 30.0,
            q=q,
            joint_names=franka.joint_names,
            ctrl=q,
            actuator_names=franka.arm_actuator_names,
            ik_pos_err_m=np.zeros(n),
            ik_rot_err_rad=np.zeros(n),
            reachable=np.ones(n, bool),
        )

    q = np.repeat(franka.home_q[None], n, axis=0)
    franka.check_joint_plan(plan(q))  # home is within range
    q[1, 0] = 3.5
    with pytest.raises(JointMismatchError, match=r"waypoint 1 .*panda_joint1 = 3.5"):
        franka.check_joint_plan(plan(q))
