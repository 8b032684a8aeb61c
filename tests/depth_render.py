"""Frame-0 metric depth of a robot scene, rendered by MuJoCo, for the collision-check tests."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.sim.scene import Box, compose_scene


def render_depth0(
    embodiment: Embodiment, q0: np.ndarray, boxes: Sequence[Box], camera: PinholeCamera
) -> np.ndarray:
    """z-depth (H x W, m) of `embodiment` at arm joints `q0` on the table among `boxes`."""
    spec = compose_scene(embodiment.robot_spec(), objects=boxes, cameras=())
    camera.add_to_spec(spec, "frame0")
    model = spec.compile()
    data = mujoco.MjData(model)
    for name, q in zip(embodiment.joint_names, q0, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = q
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height=camera.height, width=camera.width) as renderer:
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera="frame0")
        depth = renderer.render().astype(np.float32)
    depth[depth > 10.0] = 0.0
    return depth
