"""Two Universal Robots UR5 arms (example-robot-data `ur5_robot.urdf`), a mallet on each flange.

One URDF is composed from two prefixed copies of the UR5 (`left/...`, `right/...`), each arm's
`base_link` fixed in the world at its `[mount]` pose; the MJCF (`mjspec_from_urdf`) and placo use
that same URDF, so both IK backends see the same kinematics. Each `tool0` (z out of the flange)
carries an authored mallet (`mallet.py`); the TCP (`left/tcp`, `right/tcp`: a site in the MJCF, a
link in the URDF) is the centre of the mallet head, with tool0's axes (docs/design.md §7: +z points out
of the tool, +y is the flange's y axis).

Limits (`kinematic_limits`; accelerations in `[limits]` of the TOML): the UR5 datasheet (Universal Robots, UR5 technical specifications): every joint
+-360 deg and 180 deg/s. Position: +-2 pi as in the URDF, except the elbow, which the URDF
restricts to +-pi (narrower, kept: it stops the forearm folding into the upper arm). Velocity:
pi rad/s for every joint (the URDF's 3.15 / 3.2 rad/s are slightly above the datasheet). Torque
ratings 150 N m (base, shoulder, elbow) and 28 N m (wrists), as the URDF's `effort`.
"""

from __future__ import annotations

import copy
from functools import cached_property
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import yourdfpy

from tcidm_core.arm_model import add_position_servos
from tcidm_core.embodiment import Arm, Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.ik.base import ArmLimits, IKBackend
from tcidm_core.mount import T_world_base
from tcidm_core.schema import parse_table
from tcidm_core.sim.xylophone import Xylophone, add_xylophone, load_xylophone
from tcidm_core.urdf import cached_urdf_file, example_robot_data_dir, load_urdf, mjspec_from_urdf
from tcidm_plugins.ur5_dual_mallets import DualMount, mallet

URDF = Path("ur_description") / "urdf" / "ur5_robot.urdf"
"""Relative to example-robot-data's `robots` folder."""
ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
ARMS = ("left", "right")
FLANGE = "tool0"
HOME_Q = {
    "left": np.array([-0.2995, -1.5649, 1.5781, -1.5840, -1.5707, -1.8703]),
    "right": np.array([-0.1392, -1.5649, 1.5780, -1.5840, -1.5709, 1.4316]),
}
"""Per arm (rad): elbow up, the mallet pointing down, its head 0.2 m above the table at
(0.36, +-0.12) m for the default mounting, tool x axis along world -y (an IK solution)."""
VELOCITY_RAD_S = np.pi
"""UR5 datasheet: 180 deg/s on every joint."""
ELBOW_RANGE_RAD = np.pi
KP = np.array([60000.0, 60000.0, 30000.0, 9000.0, 9000.0, 9000.0])
"""Position-servo stiffness per joint (N m / rad); the servos are critically damped."""
EFFORT_NM = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
"""UR5 joint torque ratings (N m), as the URDF's `effort`."""
ARMATURE = 0.1
"""Reflected rotor inertia per joint (kg m^2)."""
MODEL_KEYS = {
    "xylophone_pos_m",
    "collision_avoidance",
    "collision_min_distance_m",
    "collision_detection_distance_m",
}


def _prefixed(urdf: yourdfpy.URDF, prefix: str, T_world_base: np.ndarray) -> list[Any]:
    """Links and joints of `urdf` renamed with `prefix`, its root `world` link replaced by a fixed
    joint from the common `world` to `prefix + base_link` at `T_world_base`."""
    robot = copy.deepcopy(urdf.robot)
    links = [lk for lk in robot.links if lk.name != "world"]
    for link in links:
        link.name = prefix + link.name
    joints = []
    for joint in robot.joints:
        if joint.parent == "world":
            joint.origin = T_world_base @ (joint.origin if joint.origin is not None else np.eye(4))
            joint.child = prefix + joint.child
        else:
            joint.parent, joint.child = prefix + joint.parent, prefix + joint.child
        joint.name = prefix + joint.name
        joints.append(joint)
    return [links, joints]


class DualUR5Mallets(Embodiment):
    """Arms `left` and `right`; tools `left_mallet`, `right_mallet` by default (`[tools]`)."""

    @property
    def arms(self) -> tuple[Arm, ...]:
        return tuple(
            Arm(
                name=arm,
                joint_names=tuple(f"{arm}/{j}" for j in ARM_JOINTS),
                tcp_site=f"{arm}/tcp",
                tcp_link=f"{arm}/tcp",
            )
            for arm in ARMS
        )

    # ---------------------------------------------------------------- configuration
    def _check_table(self, name: str, valid: set[str]) -> dict[str, Any]:
        table = self.config.table(name)
        unknown = sorted(set(table) - valid)
        if unknown:
            raise ConfigError(f"[{name}]: unknown key(s) {unknown}; valid keys: {sorted(valid)}")
        return table

    def T_world_base(self, arm: str) -> np.ndarray:
        """Mounting of `arm`'s `base_link` in the world frame, from `[mount]` (4x4, m)."""
        mount = parse_table(DualMount, self.config.table("mount"), "[mount]")
        return T_world_base(mount.base(arm))

    @cached_property
    def xylophone(self) -> Xylophone:
        """The instrument of the workcell, at `[model].xylophone_pos_m`."""
        model = self._check_table("model", MODEL_KEYS)
        return load_xylophone(model.get("xylophone_pos_m", [0.42, 0.0, 0.0]))

    @property
    def collision_avoidance(self) -> dict[str, float] | None:
        """`[model]` collision settings for the mink IK, None when off."""
        model = self._check_table("model", MODEL_KEYS)
        if not model.get("collision_avoidance", False):
            return None
        return {
            "min_distance_m": float(model.get("collision_min_distance_m", 0.03)),
            "detection_distance_m": float(model.get("collision_detection_distance_m", 0.08)),
        }

    # ---------------------------------------------------------------- kinematic description
    def _urdf(self) -> yourdfpy.URDF:
        arm = load_urdf(example_robot_data_dir() / URDF)
        links: list[Any] = [yourdfpy.Link(name="world")]
        joints: list[Any] = []
        for name in ARMS:
            arm_links, arm_joints = _prefixed(arm, f"{name}/", self.T_world_base(name))
            links += arm_links
            joints += arm_joints
            links.append(yourdfpy.Link(name=f"{name}/tcp"))
            joints.append(
                yourdfpy.Joint(
                    name=f"{name}/tcp_joint",
                    type="fixed",
                    parent=f"{name}/{FLANGE}",
                    child=f"{name}/tcp",
                    origin=mallet.T_flange_tcp(),
                )
            )
        robot = yourdfpy.Robot(name="ur5_dual_mallets", links=links, joints=joints)
        return yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)

    def urdf_path(self) -> Path:
        return cached_urdf_file(self._urdf(), "ur5_dual_mallets")

    def kinematic_limits(self) -> ArmLimits:
        """UR5 datasheet ranges and velocities (see the module docstring)."""
        lower, upper = [], []
        for _ in ARMS:
            for joint in ARM_JOINTS:
                r = ELBOW_RANGE_RAD if joint == "elbow_joint" else 2 * np.pi
                lower.append(-r)
                upper.append(r)
        n = len(lower)
        return ArmLimits(
            self.joint_names, np.array(lower), np.array(upper), np.full(n, VELOCITY_RAD_S)
        )

    def robot_spec(self) -> mujoco.MjSpec:
        spec = mjspec_from_urdf(self._urdf())
        spec.modelname = "ur5_dual_mallets"
        for arm in ARMS:
            spec.body(f"{arm}/tcp").add_site(
                name=f"{arm}/tcp", size=[0.004, 0.004, 0.004], rgba=[1, 0, 0, 0.6], group=4
            )
            mallet.add_mallet(spec, spec.body(f"{arm}/{FLANGE}"), f"{arm}/")
            # base_link is welded to the world, so MuJoCo does not filter it as shoulder_link's
            # parent: their meshes touch and would brake the shoulder pan joint.
            spec.add_exclude(bodyname1=f"{arm}/base_link", bodyname2=f"{arm}/shoulder_link")
        # The UR controller compensates gravity; so do these position servos.
        home = np.concatenate([HOME_Q[arm] for arm in ARMS])
        add_position_servos(
            spec, self.joint_names, home, np.tile(KP, 2), np.tile(EFFORT_NM, 2), armature=ARMATURE
        )
        return spec

    def ik_spec(self) -> mujoco.MjSpec:
        """The robot and the xylophone's (static) frame, for collision avoidance."""
        spec = self.robot_spec()
        add_xylophone(spec, self.xylophone, bars=False)
        return spec

    def tool_body(self, tool: str) -> str:
        arm = self.arm_for(tool)
        # The last arm link moves rigidly with the TCP: more silhouette to track than the mallet.
        return f"{arm.name}/wrist_3_link"

    def collision_pairs(self) -> list[tuple[list[int], list[int]]]:
        """Geom groups (ids in `ik_model`) mink keeps apart: mallet-mallet, mallet-other arm,
        wrist-wrist, and the arms and mallet handles against the xylophone frame."""
        model = self.ik_model

        def geoms(arm: str, bodies: tuple[str, ...]) -> list[int]:
            ids = {model.body(f"{arm}/{b}").id for b in bodies}
            return [
                i
                for i in range(model.ngeom)
                if int(model.geom_bodyid[i]) in ids
                and (model.geom_contype[i] or model.geom_conaffinity[i])
            ]

        wrist = ("forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")
        tool = ("tool0", "mallet")
        frame = [model.geom(name).id for name in self.xylophone.frame_geoms()]
        heads = {model.geom(f"{arm}/mallet_head").id for arm in ARMS}
        left_tool, right_tool = geoms("left", tool), geoms("right", tool)
        left_arm, right_arm = geoms("left", wrist), geoms("right", wrist)
        return [
            (left_tool, right_tool + right_arm),
            (right_tool, left_arm),
            (left_arm, right_arm),
            (left_arm + right_arm, frame),
            ([g for g in left_tool + right_tool if g not in heads], frame),
        ]

    @cached_property
    def ik_backend(self) -> IKBackend:
        collision = self.collision_avoidance
        if self.config.ik.backend != "mink" or collision is None:
            return super().ik_backend
        from tcidm_core.ik.mink_backend import MinkIK

        return MinkIK(
            self.ik_model,
            self.joint_names,
            [a.tcp_site for a in self.arms],
            self.config.ik,
            self.limits,
            self.home_q,
            collision_pairs=self.collision_pairs(),
            collision_min_distance_m=collision["min_distance_m"],
            collision_detection_distance_m=collision["detection_distance_m"],
        )

    @property
    def mallet_head_radius_m(self) -> float:
        return mallet.HEAD_RADIUS_M
