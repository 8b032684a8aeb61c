"""Robotiq 2F-85 gripper model: file path, names and the aperture <-> ctrl map.

The MJCF (`robotiq_2f85.xml`, package data of this plugin) has one actuator, `fingers`, a position servo on
the left driver (outer knuckle) joint. Its ctrl is the driver angle q in radians: 0 is fully open
(85 mm between the pads), `Q_CLOSED` = 0.8 is fully closed. Each finger is a parallelogram four-bar
whose links of length `LINK_M` make the angle 0.8 - q with the approach axis, so the pad-to-pad
opening is exactly ``2 * LINK_M * sin(0.8 - q)``; `ctrl_from_aperture` inverts that.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tcidm_core.resources import package_file

MJCF_PATH: Path = package_file("tcidm_plugins.franka_2f85", "robotiq_2f85.xml")

STROKE_M = 0.085
"""Pad-to-pad opening when fully open (m); fully closed is 0 (Robotiq 2F-85 datasheet)."""
ACTUATOR = "fingers"
TCP_SITE = "tcp"
BASE_BODY = "base"
LEFT_PAD_SITE = "left_pad"
RIGHT_PAD_SITE = "right_pad"

Q_CLOSED = 0.8
"""Driver angle (rad) at which the pads meet; also the upper end of the ctrl range."""
LINK_M = (STROKE_M / 2.0) / np.sin(Q_CLOSED)
"""Length of the driver and follower links (m), as in the MJCF (0.059245 m)."""


def aperture_from_ctrl(ctrl: ArrayLike) -> NDArray[np.float64] | float:
    """Pad-to-pad opening (m) of the linkage at driver angle `ctrl` (rad), clipped to the range."""
    q = np.clip(np.asarray(ctrl, dtype=float), 0.0, Q_CLOSED)
    aperture = 2.0 * LINK_M * np.sin(Q_CLOSED - q)
    return float(aperture) if aperture.ndim == 0 else aperture


def ctrl_from_aperture(aperture_m: ArrayLike) -> NDArray[np.float64] | float:
    """Actuator ctrl (rad) that opens the pads `aperture_m` apart (m, clipped to [0, STROKE_M]).

    Exact inverse of the linkage kinematics; the servo's steady-state error in free motion is
    below 0.1 mm (see tests/test_gripper_2f85.py). Returns a float for a scalar input.
    """
    a = np.clip(np.asarray(aperture_m, dtype=float), 0.0, STROKE_M)
    q = Q_CLOSED - np.arcsin(np.clip(a / (2.0 * LINK_M), 0.0, 1.0))
    q = np.clip(q, 0.0, Q_CLOSED)
    return float(q) if q.ndim == 0 else q


def finger_opening_m(model: mujoco.MjModel, data: mujoco.MjData, prefix: str = "") -> float:
    """Distance (m) between the two pad contact surfaces along the gripper base's y axis.

    `prefix` is the name prefix the gripper was attached with (e.g. ``"gripper/"``). Reads
    `data.site_xpos` and `data.xmat`, so call it after `mj_forward` / `mj_step`.
    """
    y_axis = data.xmat[model.body(prefix + BASE_BODY).id].reshape(3, 3)[:, 1]
    p_left = data.site_xpos[model.site(prefix + LEFT_PAD_SITE).id]
    p_right = data.site_xpos[model.site(prefix + RIGHT_PAD_SITE).id]
    return float(np.dot(p_left - p_right, y_axis))


def T_base_tcp() -> NDArray[np.float64]:
    """4x4 pose of the `tcp` site in the `base` body frame, read from the compiled model (m)."""
    model = mujoco.MjModel.from_xml_path(str(MJCF_PATH))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    base = model.body(BASE_BODY).id
    site = model.site(TCP_SITE).id
    R_world_base = data.xmat[base].reshape(3, 3)
    T = np.eye(4)
    T[:3, :3] = R_world_base.T @ data.site_xmat[site].reshape(3, 3)
    T[:3, 3] = R_world_base.T @ (data.site_xpos[site] - data.xpos[base])
    return T
