"""The hands' URDFs written from their MJCFs, and dex-retargeting on them."""

from __future__ import annotations

import io
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from tcidm_core.errors import ConfigError
from tcidm_core.hands.bench import open_close_sequences
from tcidm_core.hands.dexretarget import INSTALL, DexRetargeter, dex_retargeting_available
from tcidm_core.hands.optimisation import OptimisationRetargeter
from tcidm_core.hands.robot_hand import RobotHand
from tcidm_core.hands.targets import tip_errors_m
from tcidm_core.hands.urdf import hand_urdf, rpy_from_matrix
from tcidm_plugins.brainco_revo2 import HAND as BRAINCO
from tcidm_plugins.inspire_rh56 import HAND as INSPIRE

HANDS = {"inspire_rh56": INSPIRE, "brainco_revo2": BRAINCO}


@pytest.mark.parametrize("name", HANDS)
def test_urdf_limits_couplings_and_fingertips_equal_the_mjcf(name: str) -> None:
    hand = RobotHand(HANDS[name])
    m = hand.model
    text = hand_urdf(hand)
    urdf = yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)
    # The free joints are the actuators' driving joints; the rest follow them as <mimic>.
    assert set(urdf.actuated_joint_names) == set(hand.driving_joints)
    for j in range(m.njnt):
        joint = urdf.joint_map[m.joint(j).name]
        np.testing.assert_allclose([joint.limit.lower, joint.limit.upper], m.jnt_range[j])
    mimics = {n: (j.mimic.joint, j.mimic.multiplier, j.mimic.offset)
              for n, j in urdf.joint_map.items() if j.mimic is not None}  # fmt: skip
    assert mimics == {c.follower: (c.leader, c.a1, c.a0) for c in hand.couplings}
    # pinocchio (what dex-retargeting runs on) reads the same tree with every joint free.
    model = pin.buildModelFromXML(text)
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(4):
        ctrl = hand.ctrl_from_closure(rng.uniform(size=hand.n_actuators))
        tips = hand.tip_positions(ctrl)[0]
        urdf.update_cfg([ctrl[hand.driving_joints.index(n)] for n in urdf.actuated_joint_names])
        fk = np.array([urdf.get_transform(s)[:3, 3] for s in hand.spec.tip_sites])
        np.testing.assert_allclose(fk, tips, atol=1e-6)
        qpos = hand.qpos_from_ctrl(ctrl)
        q = np.zeros(model.nq)
        for j in range(m.njnt):
            q[model.joints[model.getJointId(m.joint(j).name)].idx_q] = qpos[m.jnt_qposadr[j]]
        pin.framesForwardKinematics(model, data, q)
        fk = np.array([data.oMf[model.getFrameId(s)].translation for s in hand.spec.tip_sites])
        np.testing.assert_allclose(fk, tips, atol=1e-6)


def test_rpy_round_trips_including_gimbal_lock() -> None:
    rng = np.random.default_rng(3)
    for R in [*(pin.exp3(rng.normal(size=3)) for _ in range(20)), pin.rpy.rpyToMatrix(0.3, np.pi / 2, 0.4)]:  # fmt: skip
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(*rpy_from_matrix(R)), R, atol=1e-9)


def test_urdf_refuses_a_body_with_two_joints(tmp_path) -> None:  # type: ignore[no-untyped-def]
    xml = tmp_path / "h.xml"
    text = INSPIRE.mjcf_path.read_text()
    xml.write_text(
        text.replace('<joint name="thumb_yaw"', '<joint name="extra"/><joint name="thumb_yaw"', 1)
    )
    with pytest.raises(ConfigError, match="thumb_base.*one hinge or slide joint, has 2"):
        hand_urdf(RobotHand(replace(INSPIRE, mjcf_path=xml)))


@pytest.mark.skipif(not dex_retargeting_available(), reason=f"dex-retargeting: {INSTALL}")
@pytest.mark.parametrize("optimiser", ["vector", "dexpilot"])
def test_dex_retargeting_reaches_the_fingertip_targets(optimiser: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    hand = RobotHand(INSPIRE)
    seq = open_close_sequences(1, frames=40)[0]
    before = set(Path(tempfile.gettempdir()).glob("dex_retargeting-*"))
    ctrl = DexRetargeter(hand, optimiser, tmp_path)(seq)  # type: ignore[arg-type]
    assert set(Path(tempfile.gettempdir()).glob("dex_retargeting-*")) == before  # nothing left
    assert ctrl.shape == (40, 6)
    assert np.all(ctrl >= hand.ctrl_range[:, 0]) and np.all(ctrl <= hand.ctrl_range[:, 1])
    err = tip_errors_m(hand, ctrl, seq).mean()
    ref = tip_errors_m(hand, OptimisationRetargeter(hand)(seq), seq).mean()
    assert err < ref + 0.002, (err, ref)  # within 2 mm of the project's QP on the same targets
    # It follows the motion: the closed frames (mid-sequence) command more than the open ones.
    closure = hand.closure_from_ctrl(ctrl)[:, :4].mean(axis=1)
    assert closure[15:25].max() > closure[[0, -1]].max() + 0.5
