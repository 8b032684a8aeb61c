"""Frame-0 metric depth of a robot scene, rendered by MuJoCo, and one-frame plan bundles of it,
for the collision-check and dry-run tests."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.sim.scene import Box, compose_scene

CAMERA = PinholeCamera.look_at(
    320, 240, 55.0, np.array([1.55, 0.45, 0.95]), np.array([0.3, 0.0, 0.25])
)
"""320 x 240, looking at the table in front of the robot from its front left (base frame, m)."""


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


def write_bundle(folder: Path, embodiment: Embodiment, boxes: Sequence[Box]) -> Path:
    """A one-frame plan bundle (docs/design.md §2): frame, metric depth of frame 0, meta.json."""
    (folder / "frames").mkdir(parents=True)
    q0 = embodiment.home_q
    depth0 = render_depth0(embodiment, q0, boxes, CAMERA)
    frame = np.full((CAMERA.height, CAMERA.width, 3), 128, dtype=np.uint8)
    cv2.imwrite(str(folder / "frames" / "000000.png"), frame)
    np.save(folder / "depth0.npy", depth0)
    meta = {
        "fps": 30.0,
        "camera": {
            "width": CAMERA.width,
            "height": CAMERA.height,
            "K": CAMERA.K.tolist(),
            "T_base_camera": CAMERA.T_base_camera.tolist(),
        },
        "embodiment": embodiment.name,
        "joint_names": list(embodiment.joint_names),
        "q0": q0.tolist(),
        "T_base_tcp0": embodiment.fk(q0)["gripper"].tolist(),
        "effector0": {"aperture": 1.0},
    }
    (folder / "meta.json").write_text(json.dumps(meta))
    return folder
