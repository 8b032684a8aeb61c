"""How much of the tool a camera sees, from MuJoCo segmentation renders.

`ToolView` renders the segmentation of camera `render` twice: the full scene (visible tool pixels)
and the tool alone (its unoccluded silhouette), by moving every other geom to a hidden group for
the second render. Their ratio is the visible fraction. Used to draw cameras that keep the tool in
view and occluders that hide part of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tcidm_core.errors import TcidmError
from tcidm_core.render.scene import CAMERA
from tcidm_core.render.tool import VISIBLE_GROUPS

HIDDEN_GROUP = 5


@dataclass(frozen=True)
class Visibility:
    """Tool pixels at one configuration: visible, unoccluded, and the unoccluded bounding box."""

    visible_px: int
    silhouette_px: int
    bbox: tuple[int, int, int, int] | None
    """(u_min, v_min, u_max, v_max) of the unoccluded silhouette, pixels; None if empty."""

    @property
    def fraction(self) -> float:
        return self.visible_px / self.silhouette_px if self.silhouette_px else 0.0

    def inside(self, width: int, height: int, margin_px: int) -> bool:
        """The whole silhouette lies at least `margin_px` inside the image."""
        if self.bbox is None:
            return False
        u0, v0, u1, v1 = self.bbox
        return (
            u0 >= margin_px
            and v0 >= margin_px
            and u1 < width - margin_px
            and v1 < height - margin_px
        )


def tool_mask(segmentation: np.ndarray, tool_geoms: np.ndarray) -> np.ndarray:
    """Boolean H x W mask of the pixels whose nearest surface is one of `tool_geoms`.

    `segmentation` is MuJoCo's segmentation render (H x W x 2: object id, object type).
    """
    is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    return is_geom & np.isin(segmentation[..., 0], tool_geoms)


def scene_option() -> mujoco.MjvOption:
    """What the bundle camera shows: geoms of groups 0-2, no sites (no TCP marker in the video)."""
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0
    return option


class ToolView:
    """Segmentation renders of camera `render` of `model` at a reduced resolution."""

    def __init__(
        self, model: mujoco.MjModel, tool_geoms: np.ndarray, width: int, height: int
    ) -> None:
        self.model = model
        self.tool_geoms = tool_geoms
        self.width, self.height = width, height
        self.data = mujoco.MjData(model)
        self.renderer = open_renderer(model, width, height)
        self.renderer.enable_segmentation_rendering()
        self.option = scene_option()
        others = np.setdiff1d(np.arange(model.ngeom), tool_geoms)
        self._others = others[model.geom_group[others] < VISIBLE_GROUPS]

    def close(self) -> None:
        self.renderer.close()

    def set_camera(self, pos: np.ndarray, quat_wxyz: np.ndarray, fovy_deg: float) -> None:
        cam = self.model.camera(CAMERA).id
        self.model.cam_pos[cam] = pos
        self.model.cam_quat[cam] = quat_wxyz
        self.model.cam_fovy[cam] = fovy_deg

    def set_capsule(self, name: str, p0: np.ndarray, p1: np.ndarray, radius: float) -> None:
        """Move the world capsule geom `name` to the axis p0 -> p1 (base frame, m)."""
        g = self.model.geom(name).id
        axis = np.asarray(p1, float) - np.asarray(p0, float)
        half = 0.5 * float(np.linalg.norm(axis))
        quat = np.zeros(4)
        mujoco.mju_quatZ2Vec(quat, axis / (2 * half))
        self.model.geom_pos[g] = 0.5 * (np.asarray(p0) + np.asarray(p1))
        self.model.geom_quat[g] = quat
        self.model.geom_size[g] = [radius, half, 0.0]
        self.model.geom_rbound[g] = half + radius

    def set_qpos(self, qpos_adr: np.ndarray, values: np.ndarray) -> None:
        """Pose the model: `values` at the qpos addresses `qpos_adr`, `qpos0` elsewhere."""
        data = self.data
        data.qpos[:] = self.model.qpos0
        data.qpos[qpos_adr] = values
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        mujoco.mj_camlight(self.model, data)

    def measure(self) -> Visibility:
        """Visibility of the tool in the current pose (`set_qpos`) and camera."""
        visible = self._tool_mask()
        saved = self.model.geom_group[self._others].copy()
        self.model.geom_group[self._others] = HIDDEN_GROUP
        try:
            alone = self._tool_mask()
        finally:
            self.model.geom_group[self._others] = saved
        vs, us = np.nonzero(alone)
        bbox = (int(us.min()), int(vs.min()), int(us.max()), int(vs.max())) if us.size else None
        return Visibility(int(visible.sum()), int(alone.sum()), bbox)

    def _tool_mask(self) -> np.ndarray:
        self.renderer.update_scene(self.data, camera=CAMERA, scene_option=self.option)
        return tool_mask(self.renderer.render(), self.tool_geoms)


def open_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A `mujoco.Renderer`, with a TcidmError that names `MUJOCO_GL` when no GL context opens."""
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # GL back ends raise assorted errors
        raise TcidmError(
            f"cannot open an offscreen MuJoCo renderer ({type(exc).__name__}: {exc}); on a "
            "headless machine set MUJOCO_GL=egl (or osmesa)"
        ) from exc
