"""The Inspire RH56 and BrainCo Revo2 plugins: models, couplings in sim, command ranges, config."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tcidm_core.errors import ConfigError, TcidmError
from tcidm_core.registry import load_registry
from tcidm_plugins.dexhand import HAND_PREFIX, DexHandEmbodiment

HANDS = ("inspire_rh56", "brainco_revo2")


def make(name: str, *overrides: str) -> DexHandEmbodiment:
    emb = load_registry().create(name, overrides=list(overrides))
    assert isinstance(emb, DexHandEmbodiment)
    return emb


@pytest.mark.parametrize(("name", "n_joints"), [("inspire_rh56", 12), ("brainco_revo2", 11)])
def test_hand_models_have_the_published_structure(name: str, n_joints: int) -> None:
    hand = make(name, "mount.base=float").hand
    m = hand.model
    assert m.njnt == n_joints and m.nu == 6
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0
    for site in ("tcp", *hand.spec.tip_sites):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site) >= 0
    assert all(m.dof_armature > 0)
    # Hand geoms never collide with each other (finger roots inside the palm), only the world.
    assert set(m.geom_contype) == {2} and set(m.geom_conaffinity) == {1}


def test_inspire_couplings_ranges_and_command_order_are_the_published_ones() -> None:
    hand = make("inspire_rh56", "mount.base=float").hand
    assert hand.spec.actuators == (
        "pinky",
        "ring",
        "middle",
        "index",
        "thumb_bend",
        "thumb_rotation",
    )
    assert hand.driving_joints[-2:] == ("thumb_pitch", "thumb_yaw")
    np.testing.assert_allclose(hand.ctrl_range[:4], [[0.0, 1.47]] * 4)
    np.testing.assert_allclose(hand.ctrl_range[4:], [[0.0, 0.6], [0.0, 1.308]])
    coeffs = {c.follower: (c.a0, c.a1) for c in hand.couplings}
    for finger in ("index", "middle", "ring", "pinky"):
        assert coeffs[f"{finger}_intermediate"] == pytest.approx((-0.04545, 1.06399))
    assert coeffs["thumb_intermediate"] == pytest.approx((0.0, 1.334))
    assert coeffs["thumb_distal"] == pytest.approx((0.0, 0.667))


def test_revo2_couplings_and_ranges_are_the_published_ones() -> None:
    hand = make("brainco_revo2", "mount.base=float").hand
    ranges = dict(zip(hand.driving_joints, hand.ctrl_range.tolist()))
    assert ranges["thumb_metacarpal"] == pytest.approx([0.0, 1.57])
    assert ranges["thumb_proximal"] == pytest.approx([0.0, 1.08])
    for finger in ("index", "middle", "ring", "pinky"):
        assert ranges[f"{finger}_proximal"] == pytest.approx([0.0, 1.41])
    coeffs = {c.follower: (c.leader, c.a1) for c in hand.couplings}
    assert coeffs["thumb_distal"] == ("thumb_proximal", pytest.approx(1.0945))
    assert {f"{f}_distal" for f in ("index", "middle", "ring", "pinky")} <= set(coeffs)


def _coupling_error_under_load(emb: DexHandEmbodiment) -> tuple[float, float, np.ndarray]:
    """Drive random, full and zero commands, closing on a fixed bar in front of the palm; the
    worst coupling error over every step (rad), the peak joint speed and the final tracking."""
    spec = emb.robot_spec()
    T = emb.fk(np.zeros(len(emb.joint_names)) if emb.floating else emb.home_q)["hand"]
    bar = spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.012, 0.05, 0], pos=T[:3, 3] + 0.06 * T[:3, 2]
    )
    bar.quat = [0.7071068, 0.0, 0.7071068, 0.0]
    mat = np.zeros(9)
    quat = np.zeros(4)
    R = T[:3, :3] @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]])  # cylinder axis along tcp x
    mat[:] = R.reshape(-1)
    mujoco.mju_mat2Quat(quat, mat)
    bar.quat = quat
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    hand = emb.hand
    ids = [m.actuator(a).id for a in emb.hand_actuators]
    adr = {j: m.joint(HAND_PREFIX + j).qposadr[0] for j in hand.joint_names}
    rng = np.random.default_rng(0)
    worst = peak = 0.0
    touching = 0
    target = np.zeros(6)
    for target in (rng.uniform(size=6), np.ones(6), rng.uniform(size=6), np.zeros(6)):
        d.ctrl[ids] = hand.ctrl_from_closure(target)
        for _ in range(400):
            mujoco.mj_step(m, d)
            for c in hand.couplings:
                err = d.qpos[adr[c.follower]] - (c.a0 + c.a1 * d.qpos[adr[c.leader]])
                worst = max(worst, abs(err))
            peak = max(peak, float(np.abs(d.qvel).max()))
            touching = max(touching, int(d.ncon))
    assert touching > 0, "the fingers never touched the bar"
    final = np.array([d.qpos[adr[j]] for j in hand.driving_joints]) - hand.ctrl_from_closure(target)
    return worst, peak, final


@pytest.mark.parametrize("name", HANDS)
@pytest.mark.parametrize("base", ["float", "franka"])
def test_coupled_joints_follow_within_0_02_rad_in_sim_and_the_sim_is_stable(
    name: str, base: str
) -> None:
    worst, peak, final = _coupling_error_under_load(make(name, f"mount.base={base}"))
    assert worst < 0.02
    assert np.isfinite(peak) and peak < 50.0
    np.testing.assert_allclose(final, 0.0, atol=0.01)


def test_inspire_commands_stay_in_0_1000_and_bad_commands_are_rejected() -> None:
    hand = make("inspire_rh56", "mount.base=float").hand
    rng = np.random.default_rng(0)
    ctrl = rng.uniform(-1.0, 3.0, size=(200, 6))  # includes out-of-range ctrl
    native = hand.native_from_ctrl(ctrl)
    assert native.min() >= 0 and native.max() <= 1000
    np.testing.assert_allclose(hand.native_from_ctrl(hand.ctrl_range[:, 0]), 1000)  # open
    np.testing.assert_allclose(hand.native_from_ctrl(hand.ctrl_range[:, 1]), 0)  # closed
    back = hand.ctrl_from_native(hand.native_from_ctrl(hand.ctrl_from_closure(rng.uniform(size=6))))
    assert np.all(back >= hand.ctrl_range[:, 0]) and np.all(back <= hand.ctrl_range[:, 1])
    with pytest.raises(ConfigError, match="0..1000"):
        hand.ctrl_from_native(np.array([0, 0, 0, 0, 0, 1200]))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "effector.retargeter=neural",
            r"\[effector\]\.retargeter.*valid: \['learned', 'optimisation'\]",
        ),
        ("effector.head=gripper", r"\[effector\]\.head.*valid: \['hand'\]"),
        ("mount.base=table", r"\[mount\]\.base.*valid: \['franka', 'float'\]"),
        ("effector.speed=2", r"\[effector\]: unknown key"),
    ],
)
def test_bad_hand_config_names_the_key_and_the_valid_values(override: str, message: str) -> None:
    with pytest.raises(TcidmError, match=message):
        make("inspire_rh56", override)


def test_mounted_hand_tcp_is_the_palm_centre_site_on_the_panda() -> None:
    emb = make("brainco_revo2")
    model = emb.robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    T_ik = emb.fk(emb.home_q)["hand"]
    for site in ("tcp", HAND_PREFIX + "tcp"):
        sid = model.site(site).id
        np.testing.assert_allclose(data.site_xpos[sid], T_ik[:3, 3], atol=1e-6)
        np.testing.assert_allclose(data.site_xmat[sid].reshape(3, 3), T_ik[:3, :3], atol=1e-6)
