"""The core's effector-attachment recipe (`attach_effector`, `set_home`) on a two-joint arm."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tcidm_core.arm_model import add_position_servos, attach_effector, set_home
from tcidm_core.errors import JointMismatchError
from tcidm_plugins.franka_2f85 import gripper

ARM_XML = """
<mujoco>
  <worldbody>
    <body name="link1">
      <joint name="j1" axis="0 0 1" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>
      <body name="link2" pos="0 0 0.3">
        <joint name="j2" axis="0 1 0" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <site name="mount" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _arm() -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_string(ARM_XML)
    add_position_servos(
        spec, ["j1", "j2"], np.array([0.3, -0.4]), np.full(2, 500.0), np.full(2, 50)
    )
    return spec


def test_attached_gripper_gets_gravity_compensation_and_one_home_for_the_whole_robot() -> None:
    spec = _arm()
    hand = mujoco.MjSpec.from_file(str(gripper.MJCF_PATH))
    assert len(spec.keys) == 1  # the arm's own home, which knows nothing of the fingers
    attach_effector(spec, hand, spec.site("mount"), "gripper/")
    assert len(spec.keys) == 0 and all(b.gravcomp == 1.0 for b in spec.bodies)
    opening = gripper.ctrl_from_aperture(gripper.STROKE_M)
    set_home(spec, {"j1": 0.3, "j2": -0.4}, {"j1": 0.3, "j2": -0.4, "gripper/fingers": opening})
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    assert data.qpos[model.joint("j1").qposadr[0]] == pytest.approx(0.3)
    assert data.qpos[model.joint("j2").qposadr[0]] == pytest.approx(-0.4)
    assert data.ctrl[model.actuator("gripper/fingers").id] == pytest.approx(opening)


def test_home_with_a_misspelt_joint_names_the_valid_ones() -> None:
    spec = _arm()
    with pytest.raises(
        JointMismatchError, match=r"unknown joint\(s\) \['j3'\]; valid: \['j1', 'j2'\]"
    ):
        set_home(spec, {"j3": 0.0}, {})
