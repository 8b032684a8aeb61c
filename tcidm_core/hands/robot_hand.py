"""A robot hand described by its MJCF: actuators, fingertip sites and joint couplings.

`RobotHandSpec` is what a plugin states about its hand; `RobotHand` compiles the MJCF once and
reads everything else from it by name (joint ranges, the driving joint of each actuator, and the
joint-equality couplings `follower = a0 + a1 * leader`).

Commands: a hand's *closure* is the normalised actuator command in [0, 1] (0 = the driving joint
at its lower limit, open; 1 = upper limit, closed); `ctrl` is the MuJoCo position target (rad);
`native` is the vendor's command unit (`radians`, or Inspire's 0-1000 with 1000 = open).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from tcidm_core.errors import ConfigError, JointMismatchError
from tcidm_core.mujoco_errors import mujoco_errors

FINGERS = ("thumb", "index", "middle", "ring", "pinky")
"""Finger order used by every hand array here (as in the MediaPipe keypoints)."""
NativeUnits = Literal["radians", "permille_open_high"]


@dataclass(frozen=True)
class RobotHandSpec:
    """What a plugin states about its hand; the rest is read from the MJCF by name.

    `actuators` in the vendor's command order; `tip_sites` and `root_bodies` per finger in
    `FINGERS` order (root: the body whose origin is the finger's first joint, fixed in the palm).
    """

    name: str
    mjcf_path: Path
    actuators: tuple[str, ...]
    tip_sites: tuple[str, ...]
    root_bodies: tuple[str, ...]
    native_units: NativeUnits = "radians"
    base_body: str = "base"
    tcp_site: str = "tcp"


@dataclass(frozen=True)
class Coupling:
    """`follower = a0 + a1 * leader` (rad), a joint equality of the MJCF."""

    follower: str
    leader: str
    a0: float
    a1: float


class RobotHand:
    """The compiled hand (fixed base at the world origin) and its command maps."""

    def __init__(self, spec: RobotHandSpec) -> None:
        self.spec = spec
        if not spec.mjcf_path.is_file():
            raise ConfigError(f"{spec.name}: hand model not found: {spec.mjcf_path}")
        with mujoco_errors(f"hand {spec.name!r}: {spec.mjcf_path}"):
            self.model = mujoco.MjModel.from_xml_path(str(spec.mjcf_path))
        m = self.model
        try:
            self.actuator_ids = np.array([m.actuator(a).id for a in spec.actuators])
            self.tip_site_ids = np.array([m.site(s).id for s in spec.tip_sites])
            self.root_body_ids = np.array([m.body(b).id for b in spec.root_bodies])
        except KeyError as exc:
            raise JointMismatchError(f"{spec.name}: the hand MJCF has no element {exc}") from None
        if len(spec.tip_sites) != len(FINGERS) or len(spec.root_bodies) != len(FINGERS):
            raise JointMismatchError(f"{spec.name}: give one tip site and root body per {FINGERS}")
        self.driving_joints = tuple(m.joint(m.actuator_trnid[i, 0]).name for i in self.actuator_ids)
        self.ctrl_range = m.actuator_ctrlrange[self.actuator_ids].copy()

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def n_actuators(self) -> int:
        return len(self.spec.actuators)

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.model.joint(j).name for j in range(self.model.njnt))

    @cached_property
    def couplings(self) -> tuple[Coupling, ...]:
        m = self.model
        out = []
        for e in range(m.neq):
            if m.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT:
                continue
            a = m.eq_data[e, :5]
            if np.any(np.abs(a[2:]) > 0):
                raise JointMismatchError(f"{self.name}: coupling {m.equality(e).name} not linear")
            out.append(
                Coupling(m.joint(m.eq_obj1id[e]).name, m.joint(m.eq_obj2id[e]).name, a[0], a[1])
            )
        return tuple(out)

    # ---------------------------------------------------------------- command maps
    def ctrl_from_closure(self, closure: np.ndarray) -> np.ndarray:
        """(..., 6) closure in [0, 1] -> actuator ctrl (rad), clipped to the ctrl range."""
        c = np.clip(np.asarray(closure, dtype=np.float64), 0.0, 1.0)
        lo, hi = self.ctrl_range[:, 0], self.ctrl_range[:, 1]
        return lo + c * (hi - lo)

    def closure_from_ctrl(self, ctrl: np.ndarray) -> np.ndarray:
        lo, hi = self.ctrl_range[:, 0], self.ctrl_range[:, 1]
        return np.clip((np.asarray(ctrl, dtype=np.float64) - lo) / (hi - lo), 0.0, 1.0)

    def native_from_ctrl(self, ctrl: np.ndarray) -> np.ndarray:
        """Vendor commands: radians, or 0-1000 with 1000 = open (Inspire)."""
        if self.spec.native_units == "permille_open_high":
            return np.rint(1000.0 * (1.0 - self.closure_from_ctrl(ctrl)))
        return np.clip(
            np.asarray(ctrl, dtype=np.float64), self.ctrl_range[:, 0], self.ctrl_range[:, 1]
        )

    def ctrl_from_native(self, native: np.ndarray) -> np.ndarray:
        n = np.asarray(native, dtype=np.float64)
        if self.spec.native_units == "permille_open_high":
            if np.any(n < 0) or np.any(n > 1000):
                raise ConfigError(f"{self.name}: commands must lie in 0..1000, got {n}")
            return self.ctrl_from_closure(1.0 - n / 1000.0)
        return self.ctrl_from_closure(self.closure_from_ctrl(n))

    def qpos_from_ctrl(self, ctrl: np.ndarray) -> np.ndarray:
        """Full joint vector (nq,) with driving joints at `ctrl` and couplings applied."""
        m = self.model
        q = m.qpos0.copy()
        for i, joint in enumerate(self.driving_joints):
            q[m.joint(joint).qposadr[0]] = ctrl[i]
        for c in self.couplings:
            q[m.joint(c.follower).qposadr[0]] = c.a0 + c.a1 * q[m.joint(c.leader).qposadr[0]]
        return q

    # ---------------------------------------------------------------- kinematics
    @cached_property
    def root_positions(self) -> np.ndarray:
        """(5, 3) finger root positions in the base frame (fixed in the palm), m."""
        data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, data)
        return data.xpos[self.root_body_ids].copy()

    @cached_property
    def chain_lengths(self) -> np.ndarray:
        """(5,) root -> tip distance with the hand open (ctrl at the lower limits), m."""
        tips = self.tip_positions(self.ctrl_range[:, 0][None])[0]
        return np.linalg.norm(tips - self.root_positions, axis=1)

    def tip_positions(self, ctrl: np.ndarray) -> np.ndarray:
        """(N, 6) ctrl -> (N, 5, 3) fingertip site positions in the base frame (exact coupling)."""
        ctrl = np.atleast_2d(ctrl)
        data = mujoco.MjData(self.model)
        out = np.empty((ctrl.shape[0], len(FINGERS), 3))
        for k, c in enumerate(ctrl):
            data.qpos[:] = self.qpos_from_ctrl(c)
            mujoco.mj_kinematics(self.model, data)
            out[k] = data.site_xpos[self.tip_site_ids]
        return out

    @cached_property
    def T_base_tcp(self) -> np.ndarray:
        """4x4 pose of the palm `tcp` site in the hand's `base` body frame (m)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, data)
        base = self.model.body(self.spec.base_body).id
        site = self.model.site(self.spec.tcp_site).id
        R = data.xmat[base].reshape(3, 3)
        T = np.eye(4)
        T[:3, :3] = R.T @ data.site_xmat[site].reshape(3, 3)
        T[:3, 3] = R.T @ (data.site_xpos[site] - data.xpos[base])
        return T
