"""Offscreen MuJoCo rendering to MP4 (set `MUJOCO_GL=egl` on a headless machine)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from tcidm_core.config import SimSettings
from tcidm_core.errors import TcidmError
from tcidm_core.video import Mp4Writer


class VideoWriter:
    """Renders camera `camera` of `model` at each `add(data)` into an H.264 MP4 file."""

    def __init__(
        self, path: Path, model: mujoco.MjModel, sim: SimSettings, camera: str, fps: float
    ) -> None:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise TcidmError(f"no camera {camera!r} in the scene; cameras: {names}")
        self.path = Path(path)
        self.camera = camera
        self.renderer = mujoco.Renderer(model, height=sim.video_height, width=sim.video_width)
        self.writer = Mp4Writer(self.path, fps)

    def add(self, data: mujoco.MjData) -> np.ndarray:
        self.renderer.update_scene(data, camera=self.camera)
        rgb = self.renderer.render()
        self.writer.write_rgb(rgb)
        return rgb

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
