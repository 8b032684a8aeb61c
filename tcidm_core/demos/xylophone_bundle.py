"""A plan bundle (docs/design.md §2) of a scripted xylophone performance, rendered in MuJoCo.

The embodiment's own model plays the expert `JointPlan` in the xylophone scene (`play`, real
physics, so the bars really move); a replay observer renders camera `render` at every waypoint:
RGB into `video.mp4`, frame 0's z-depth into `depth0.npy`, and (with `relative_depth`) an affine
relative depth per frame (`RelativeDepth`, the stand-in for a video-depth model). `meta.json`
holds q0 and the frame-0 TCP pose of every tool (keyed by tool name); `ground_truth.npz` the
rendered TCP poses (for measuring perception only). Reuses the pick-and-place bundle's parts:
`open_renderer`, `scene_option`, `tool_mask`, `RelativeDepth`, `staged_output`, and the bundle
writer (`tcidm_core.bundle_writer`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from tcidm_core.bundle_writer import BundleMeta, BundleWriter
from tcidm_core.camera import PinholeCamera
from tcidm_core.demos.xylophone import Performance, play, xylophone_scene
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.outdir import staged_output
from tcidm_core.render.relative_depth import RelativeDepth
from tcidm_core.render.scene import CAMERA
from tcidm_core.render.tool import tool_geom_ids
from tcidm_core.render.visibility import open_renderer, scene_option, tool_mask
from tcidm_core.sim.xylophone import Xylophone

MIN_TOOL_PX_FRAME0 = 30
FAR_M = 4.0


@dataclass(frozen=True)
class XyloRenderOptions:
    """Image size (px), the relative-depth corruption (see `RenderOptions`), seed."""

    width: int = 640
    height: int = 480
    relative_depth: bool = True
    flicker: float = 0.005
    drift: float = 0.03
    blur_px: float = 1.5
    noise: float = 0.002
    seed: int = 0


def default_camera(width: int, height: int, xylo: Xylophone) -> PinholeCamera:
    """In front of the xylophone, above it, looking at the mallets' playing height."""
    centre = xylo.pos_m + [-0.06, 0.0, 0.22]
    return PinholeCamera.look_at(width, height, 45.0, centre + [0.62, 0.0, 0.36], centre)


class _Recorder:
    """Replay observer: renders the bundle camera and records TCP poses and q per waypoint."""

    def __init__(
        self,
        embodiment: Embodiment,
        plan: JointPlan,
        options: XyloRenderOptions,
        stage: Path,
        camera: PinholeCamera,
    ) -> None:
        self.embodiment = embodiment
        self.options = options
        n = plan.n_waypoints
        self.tools = list(embodiment.config.tools)
        self.T = {t: np.zeros((n, 4, 4)) for t in self.tools}
        self.q = np.zeros((n, len(plan.joint_names)))
        self.joint_names = plan.joint_names
        self.fps = 1.0 / float(np.median(np.diff(plan.times)))
        rng = np.random.default_rng(options.seed)
        self.relative = (
            RelativeDepth.sample(
                rng, n, options.flicker, options.drift, options.blur_px, options.noise, FAR_M
            )
            if options.relative_depth
            else None
        )
        self.depth0: np.ndarray | None = None
        self.renderer: mujoco.Renderer | None = None
        self.writer = BundleWriter(stage, self.fps, camera)

    def _open(self, model: mujoco.MjModel) -> None:
        opt = self.options
        self.renderer = open_renderer(model, opt.width, opt.height)
        self.option = scene_option()
        self.sites = {t: model.site(self.embodiment.arm_for(t).tcp_site).id for t in self.tools}
        self.tool_geoms = np.concatenate(
            [tool_geom_ids(model, self.embodiment, t) for t in self.tools]
        )
        self.qadr = np.array([model.joint(j).qposadr[0] for j in self.joint_names])

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData, k: int) -> None:
        if self.renderer is None:
            self._open(model)
        assert self.renderer is not None
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        for tool, sid in self.sites.items():
            self.T[tool][k, :3, :3] = data.site_xmat[sid].reshape(3, 3)
            self.T[tool][k, :3, 3] = data.site_xpos[sid]
            self.T[tool][k, 3, 3] = 1.0
        self.q[k] = data.qpos[self.qadr]
        r = self.renderer
        r.update_scene(data, camera=CAMERA, scene_option=self.option)
        rgb = r.render()
        r.enable_depth_rendering()
        depth = r.render().copy()
        r.disable_depth_rendering()
        depth[depth >= FAR_M] = 0.0
        if k == 0:
            self.depth0 = depth.astype(np.float32)
            r.enable_segmentation_rendering()
            px = int(tool_mask(r.render(), self.tool_geoms).sum())
            r.disable_segmentation_rendering()
            if px < MIN_TOOL_PX_FRAME0:
                raise TcidmError(f"render: the mallets cover only {px} pixels of frame 0")
        relative = self.relative.frame(k, depth) if self.relative is not None else None
        self.writer.add_frame(rgb, relative)

    def close(self) -> None:
        self.writer.close()
        if self.renderer is not None:
            self.renderer.close()


def render_xylophone_bundle(
    embodiment: Embodiment,
    xylo: Xylophone,
    expert: JointPlan,
    out_dir: Path,
    options: XyloRenderOptions,
    instruction: str,
    camera: PinholeCamera | None = None,
) -> tuple[Path, Performance]:
    """Play `expert` on `embodiment` and render it as a plan bundle into `out_dir`.

    Returns the bundle folder and what the expert played (its onsets are the video's notes)."""
    camera = camera or default_camera(options.width, options.height, xylo)
    out_dir = Path(out_dir)
    with staged_output(out_dir) as stage:
        recorder = _Recorder(embodiment, expert, options, stage, camera)
        spec = xylophone_scene(embodiment, xylo)
        spec.visual.quality.shadowsize = 1024 if options.height <= 300 else 2048
        camera.add_to_spec(spec, CAMERA)
        try:
            performance = play(embodiment, xylo, expert, observers=[recorder], spec=spec)
        finally:
            recorder.close()
        frames = recorder.writer.frames
        if recorder.depth0 is None or frames != expert.n_waypoints:
            raise TcidmError(f"render: recorded {frames} of {expert.n_waypoints} frames")
        meta = BundleMeta(
            instruction=instruction,
            embodiment=embodiment.name,
            joint_names=expert.joint_names,
            q0=recorder.q[0],
            T_base_tcp0={t: T[0] for t, T in recorder.T.items()},
            effector0={t: {} for t in recorder.tools},
        )
        recorder.writer.finish(recorder.depth0, meta)
        gt = {f"T_base_tcp/{t}": T for t, T in recorder.T.items()}
        np.savez(stage / "ground_truth.npz", **gt)  # type: ignore[arg-type]
    return out_dir, performance
