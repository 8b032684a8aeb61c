"""Meta-World's two-finger gripper: pad opening (m) <-> finger actuator targets.

Each finger is a slide joint along the hand's y axis (`xyz_base.xml`): `r_close` (right claw at
y = -0.05 m, range 0..0.04 m) and `l_close` (left claw at y = +0.05 m, range -0.03..0 m); each pad
is 3 mm thick on a 3 mm offset towards the other, so the pads' inner faces are
0.088 + l_close - r_close m apart. Meta-World commands an effort e as targets (e, -e) of position
servos (kp 400): e >= 1 closes with full force, e <= 0 opens fully. Here a target opening maps to
targets inside the ranges (both fingers symmetric while the left one can follow).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

OPEN_M = 0.088
"""Pad-to-pad opening with both fingers at 0 (m)."""
R_MAX_M, L_MIN_M = 0.04, -0.03
"""Finger joint ranges (m): r_close 0..0.04, l_close -0.03..0."""
STROKE_M = OPEN_M
CLOSED_M = OPEN_M + L_MIN_M - R_MAX_M
"""Smallest opening the ranges allow (0.018 m)."""
PAD_GEOMS = ("rightpad_geom", "leftpad_geom")
PAD_HALF_THICKNESS_M = 0.003


def ctrl_from_aperture(
    aperture_m: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Targets (r_close, l_close) in metres of slide that open the pads `aperture_m` apart."""
    a = np.clip(np.asarray(aperture_m, dtype=np.float64), CLOSED_M, OPEN_M)
    travel = OPEN_M - a  # both fingers together
    left = -np.minimum(travel / 2.0, -L_MIN_M)
    right = travel + left  # OPEN + l - r = a
    return right, left


def aperture_from_ctrl(r_close: ArrayLike, l_close: ArrayLike) -> NDArray[np.float64]:
    """Pad opening (m) at finger positions (m), clipped to the joint ranges."""
    r = np.clip(np.asarray(r_close, dtype=np.float64), 0.0, R_MAX_M)
    left = np.clip(np.asarray(l_close, dtype=np.float64), L_MIN_M, 0.0)
    return OPEN_M + left - r


def opening_m(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Distance (m) between the pads' inner faces along the hand's y axis (after mj_forward);
    works in Meta-World's environment models and in `sawyer_spec`."""
    y = data.xmat[model.body("hand").id].reshape(3, 3)[:, 1]
    right, left = (data.geom_xpos[model.geom(g).id] for g in PAD_GEOMS)
    return float(np.dot(left - right, y) - 2.0 * PAD_HALF_THICKNESS_M)
