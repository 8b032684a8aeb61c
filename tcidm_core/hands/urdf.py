"""URDF of a robot hand, written from its compiled MJCF (the same model facts, no second source).

One URDF link per MuJoCo body (named as the body), one fixed link per site (named as the site,
e.g. the fingertips and `tcp`), one `revolute` / `prismatic` joint per MuJoCo hinge / slide
(named as the joint: origin, axis and range as compiled), and a `<mimic>` per joint coupling
(`follower = a0 + a1 * leader`, rad). A link's frame is its body's frame moved to the joint
anchor (`jnt_pos`), so every joint sits at its child link's origin as URDF wants. Inertials are
the body's compiled mass and principal inertia. No geometry, and `effort` / `velocity` are 0
(not modelled): the file is for kinematics (`tcidm_core.hands.dexretarget`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from tcidm_core.errors import ConfigError
from tcidm_core.hands.robot_hand import RobotHand

_JOINT_TYPES = {
    int(mujoco.mjtJoint.mjJNT_HINGE): "revolute",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "prismatic",
}


def _transform(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=np.float64))
    T[:3, :3] = mat.reshape(3, 3)
    T[:3, 3] = pos
    return T


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = np.arctan2(-R[2, 0], np.hypot(R[2, 1], R[2, 2]))
    if np.hypot(R[2, 1], R[2, 2]) < 1e-9:  # gimbal lock: put all of the yaw into roll
        return np.array([np.arctan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def _num(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _origin(parent: ET.Element, T: np.ndarray) -> None:
    ET.SubElement(parent, "origin", xyz=_num(T[:3, 3]), rpy=_num(rpy_from_matrix(T[:3, :3])))


def _body_joint(model: mujoco.MjModel, body: int) -> int | None:
    """The body's one hinge or slide joint, or None for a welded body."""
    n = int(model.body_jntnum[body])
    if n == 0:
        return None
    j = int(model.body_jntadr[body])
    name = model.body(body).name
    if n > 1 or int(model.jnt_type[j]) not in _JOINT_TYPES:
        raise ConfigError(f"URDF export: body {name!r} needs one hinge or slide joint, has {n}")
    if model.qpos0[model.jnt_qposadr[j]] != 0.0:
        raise ConfigError(f"URDF export: joint {model.joint(j).name!r} has a nonzero ref")
    return j


def hand_urdf(hand: RobotHand) -> str:
    """The URDF text of `hand` (its base body is the root link)."""
    m = hand.model
    roots = [b for b in range(1, m.nbody) if m.body_parentid[b] == 0]
    if len(roots) != 1:
        names = [m.body(b).name for b in roots]
        raise ConfigError(f"URDF export: {hand.name} needs one body under the world, has {names}")
    robot = ET.Element("robot", name=hand.name)
    anchor: dict[int, np.ndarray] = {}  # body -> its link frame in the body frame
    for b in range(1, m.nbody):
        j = _body_joint(m, b)
        anchor[b] = _translation(m.jnt_pos[j]) if j is not None else np.eye(4)
        link = ET.SubElement(robot, "link", name=m.body(b).name)
        inertial = ET.SubElement(link, "inertial")
        _origin(inertial, np.linalg.inv(anchor[b]) @ _transform(m.body_ipos[b], m.body_iquat[b]))
        ET.SubElement(inertial, "mass", value=repr(float(m.body_mass[b])))
        i = m.body_inertia[b]
        ET.SubElement(inertial, "inertia", ixx=repr(float(i[0])), iyy=repr(float(i[1])),
                      izz=repr(float(i[2])), ixy="0", ixz="0", iyz="0")  # fmt: skip
        if b == roots[0]:
            continue
        parent = int(m.body_parentid[b])
        T = np.linalg.inv(anchor[parent]) @ _transform(m.body_pos[b], m.body_quat[b]) @ anchor[b]
        kind = "fixed" if j is None else _JOINT_TYPES[int(m.jnt_type[j])]
        name = m.body(b).name if j is None else m.joint(j).name
        joint = ET.SubElement(robot, "joint", name=name, type=kind)
        _origin(joint, T)
        ET.SubElement(joint, "parent", link=m.body(parent).name)
        ET.SubElement(joint, "child", link=m.body(b).name)
        if j is not None:
            ET.SubElement(joint, "axis", xyz=_num(m.jnt_axis[j]))
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi)
            ET.SubElement(joint, "limit", lower=repr(float(lo)), upper=repr(float(hi)),
                          effort="0", velocity="0")  # fmt: skip
    followers = {c.follower for c in hand.couplings}
    for c in hand.couplings:
        if c.leader in followers:
            raise ConfigError(f"URDF export: {c.follower!r} follows a coupled joint {c.leader!r}")
        follower = robot.find(f"joint[@name='{c.follower}']")
        assert follower is not None  # every coupled joint is a body's joint, written above
        ET.SubElement(
            follower,
            "mimic",
            joint=c.leader,
            multiplier=repr(float(c.a1)),
            offset=repr(float(c.a0)),
        )
    for s in range(m.nsite):
        name, body = m.site(s).name, int(m.site_bodyid[s])
        if body == 0:
            raise ConfigError(f"URDF export: site {name!r} is on the world body, not the hand")
        if m.body(body).name == name or robot.find(f"joint[@name='{name}']") is not None:
            raise ConfigError(f"URDF export: site {name!r} has a body's or joint's name")
        ET.SubElement(robot, "link", name=name)
        joint = ET.SubElement(robot, "joint", name=f"{name}_fixed", type="fixed")
        _origin(joint, np.linalg.inv(anchor[body]) @ _transform(m.site_pos[s], m.site_quat[s]))
        ET.SubElement(joint, "parent", link=m.body(body).name)
        ET.SubElement(joint, "child", link=name)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def write_hand_urdf(hand: RobotHand, path: Path) -> Path:
    """Write `hand_urdf(hand)` to `path` (folders made as needed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(hand_urdf(hand))
    return path
