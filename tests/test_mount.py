"""Base placement (`tcidm_core.mount`): the `[mount]` schema, `T_world_base`, `place_body`, and
the UR5 pair's per-arm mounting built on them; an effector on a flange (`FlangeMount`)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tcidm_core.errors import ConfigError
from tcidm_core.mount import (
    BaseMount,
    FlangeMount,
    T_world_base,
    UnknownBodyError,
    place_body,
)
from tcidm_core.registry import load_registry


def test_identity_by_default() -> None:
    mount = BaseMount.from_table({})
    assert mount == BaseMount(pos_m=(0.0, 0.0, 0.0), yaw_deg=0.0)
    np.testing.assert_array_equal(T_world_base(mount), np.eye(4))


def test_pose_from_position_and_yaw() -> None:
    mount = BaseMount.from_table({"pos_m": [0.5, -0.2, 0.1], "yaw_deg": 90})
    assert mount.yaw_deg == 90.0 and isinstance(mount.yaw_deg, float)
    T = T_world_base(mount)
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_array_equal(T[:3, 3], [0.5, -0.2, 0.1])
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    # the base's x axis points along world +y; a base point (1, 0, 0) lands at pos + (0, 1, 0)
    np.testing.assert_allclose(T @ [1.0, 0.0, 0.0, 1.0], [0.5, 0.8, 0.1, 1.0], atol=1e-15)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, mount.quat_wxyz)
    np.testing.assert_allclose(R.reshape(3, 3), T[:3, :3], atol=1e-15)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"pos": [0, 0, 0]}, "[mount]: unknown key(s) ['pos']; valid keys: ['pos_m', 'yaw_deg']"),
        ({"yaw": 10}, "[mount]: unknown key(s) ['yaw']; valid keys: ['pos_m', 'yaw_deg']"),
        ({"yaw_deg": "90"}, "[mount].yaw_deg: expected a finite number in [-360.0, 360.0], got '90'"),
        ({"yaw_deg": 400.0}, "[mount].yaw_deg: expected a finite number in [-360.0, 360.0], got 400.0"),
        ({"pos_m": [0, 0]}, "[mount].pos_m: expected an array of 3 numbers in [-100.0, 100.0], got [0, 0]"),
        ({"pos_m": [400, 0, 0]}, "[mount].pos_m: expected an array of 3 numbers in [-100.0, 100.0], got [400, 0, 0]"),
    ],
)  # fmt: skip
def test_a_wrong_key_or_value_is_one_line_naming_it(table: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        BaseMount.from_table(table)
    assert str(info.value) == message


def _two_body_spec() -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    base = spec.worldbody.add_body(name="base_link", pos=[1.0, 2.0, 3.0])
    base.add_geom(size=[0.05, 0.05, 0.05])
    base.add_body(name="link1", pos=[0.2, 0.0, 0.0]).add_geom(size=[0.05, 0.05, 0.05])
    return spec


def test_place_body_sets_the_root_pose_and_moves_its_children() -> None:
    spec = _two_body_spec()
    mount = BaseMount(pos_m=(0.3, 0.4, 0.0), yaw_deg=-90.0)
    assert place_body(spec, "base_link", mount).name == "base_link"
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    T = T_world_base(mount)
    np.testing.assert_allclose(data.body("base_link").xpos, T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(data.body("base_link").xmat.reshape(3, 3), T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(data.body("link1").xpos, (T @ [0.2, 0, 0, 1])[:3], atol=1e-12)


def test_place_body_names_the_valid_bodies_of_an_unknown_one() -> None:
    with pytest.raises(UnknownBodyError) as info:
        place_body(_two_body_spec(), "base", BaseMount())
    assert (
        str(info.value) == "place_body: no body 'base' in the model; valid: ['base_link', 'link1']"
    )


def test_ur5_mounting_defaults_and_keys_are_unchanged() -> None:
    """The UR5 pair's `[mount]` keeps its keys and defaults: the TOML's values, the same bases."""
    registry = load_registry()
    robot = registry.create("ur5_dual_mallets")
    model = robot.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    for arm, pos, yaw in (("left", [0.40, 0.62, 0.0], -90.0), ("right", [0.40, -0.62, 0.0], 90.0)):
        c, s = np.cos(np.deg2rad(yaw)), np.sin(np.deg2rad(yaw))
        T = np.array([[c, -s, 0, pos[0]], [s, c, 0, pos[1]], [0, 0, 1, pos[2]], [0, 0, 0, 1]])
        np.testing.assert_array_equal(robot.T_world_base(arm), T)  # bit for bit
        body = data.body(f"{arm}/base_link")
        np.testing.assert_allclose(body.xpos, pos, atol=1e-12)
        np.testing.assert_allclose(body.xmat.reshape(3, 3), T[:3, :3], atol=1e-12)
    # the same model without a [mount] table: the dataclass defaults are the TOML's values
    bare = registry.create("ur5_dual_mallets", overrides=["mount={}"])
    assert bare.robot_spec().to_xml() == robot.robot_spec().to_xml()
    moved = registry.create("ur5_dual_mallets", overrides=["mount.right_yaw_deg=0"])
    np.testing.assert_allclose(moved.T_world_base("right")[:3, :3], np.eye(3), atol=1e-15)
    with pytest.raises(ConfigError, match=r"\[mount\].left_yaw_deg: expected a finite number"):
        registry.create("ur5_dual_mallets", overrides=["mount.left_yaw_deg='east'"])


def test_flange_mount_turns_then_lifts_the_effector() -> None:
    mount = FlangeMount.from_table({"yaw_deg": 90, "offset_m": 0.01})
    T = mount.T_flange_mount
    # the effector's x along the flange's y; its origin 1 cm up the flange's z
    np.testing.assert_allclose(T @ [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.01, 1.0], atol=1e-15)
    np.testing.assert_array_equal(FlangeMount.from_table({}).T_flange_mount, np.eye(4))
    with pytest.raises(ConfigError, match=r"\[mount\].offset_m: .*\[0.0, 0.2\], got 0.5"):
        FlangeMount.from_table({"offset_m": 0.5})
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['yaw'\]; valid keys: \['offset_m'"):
        FlangeMount.from_table({"yaw": 10})


def test_plugins_mount_their_effectors_on_the_shared_flange_mount() -> None:
    """franka_2f85 and the hands declare subclasses with their own default yaw; the flange-to-TCP
    transform of each robot follows its `[mount]`."""
    registry = load_registry()
    for name, default_yaw in (("franka_2f85", -45.0), ("inspire_rh56", -90.0)):
        table = registry.embodiments[name].tables["mount"]
        assert issubclass(table, FlangeMount) and table.from_table({}).yaw_deg == default_yaw
        robot = registry.create(name, overrides=["mount.yaw_deg=10", "mount.offset_m=0.02"])
        expected = FlangeMount(yaw_deg=10.0, offset_m=0.02).T_flange_mount
        np.testing.assert_allclose(robot.T_flange_mount, expected, atol=1e-15)
