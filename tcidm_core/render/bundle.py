"""`render_bundle`: a plan bundle (docs/design.md §2) rendered from a simulated expert, with ground truth.

The video is the world model's stand-in: the embodiment's own MJCF executes a scripted
pick-and-place (IK by the embodiment, physics by `tcidm_core.sim.replay`, so the cube is really
grasped) in a scene drawn from the seed (`layout.plan_scene`). At every frame of the clip the
camera `render` (a `PinholeCamera` added with `add_to_spec`, so meta.json's K and T_base_camera
are exact) renders RGB, z-depth and segmentation.

Bundle folder (written by `tcidm_core.bundle_writer`):
- `video.mp4` RGB, mp4v, fps of the plan;
- `depth0.npy` float32 H x W metric z-depth of frame 0 (m), 0 = invalid (beyond `far_m`);
- `depth/000000.npy ...` (with `relative_depth`) relative depth per frame (`relative_depth.py`),
  affine in depth or in disparity as meta.json's `relative_kind` says ("depth" | "disparity"),
  0 = a hole (invalid);
- `meta.json` as docs/design.md §2, plus `relative_kind` with relative depth: q0 is the measured arm
  state at frame 0 (the plan's start: the robot settled at `plan.q[0]`), T_base_tcp0 the TCP pose there (plain 4x4 for one
  tool, an object keyed by tool name for several), effector0 the measured normalised aperture;
- `ground_truth.npz` for benchmarks only (`ground_truth.py`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from tcidm_core.bundle_writer import BundleMeta, BundleWriter, per_tool
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.outdir import staged_output
from tcidm_core.render.ground_truth import FILENAME as GT_FILENAME
from tcidm_core.render.ground_truth import GroundTruth
from tcidm_core.render.layout import Layout
from tcidm_core.render.options import RenderOptions
from tcidm_core.render.plan import plan_scene
from tcidm_core.render.relative_depth import RelativeDepth
from tcidm_core.render.scene import CAMERA, build_spec
from tcidm_core.render.tool import tool_geom_ids
from tcidm_core.render.visibility import open_renderer, scene_option, tool_mask
from tcidm_core.sim.replay import replay

MIN_TOOL_PX_FRAME0 = 50
"""The tool must cover at least this many pixels of frame 0 (docs/design.md §2: visible in frame 0)."""


class _FrameRecorder:
    """Replay observer: renders and records the frames of the clip as the simulation reaches them."""

    def __init__(
        self,
        embodiment: Embodiment,
        layout: Layout,
        options: RenderOptions,
        stage: Path,
        progress: bool,
    ) -> None:
        self.embodiment = embodiment
        self.layout = layout
        self.options = options
        motion = layout.motion
        self.index = {int(k): i for i, k in enumerate(motion.frames)}
        n = motion.frames.size
        self.T = np.zeros((n, 4, 4))
        self.aperture_m = np.zeros(n)
        self.q = np.zeros((n, len(motion.joint_plan.joint_names)))
        self.masks: list[np.ndarray] = []
        self.depths: list[np.ndarray] = []
        self.depth0: np.ndarray | None = None
        self.relative = (
            RelativeDepth.draw(layout.depth_rng, n, options.depth_model())
            if options.relative_depth
            else None
        )
        self.renderer: mujoco.Renderer | None = None
        self.writer = BundleWriter(stage, layout.motion.fps, layout.variation.camera)
        self.bar = tqdm(total=n, unit="frame", desc="render", file=sys.stderr, disable=not progress)

    def _open(self, model: mujoco.MjModel) -> None:
        opt = self.options
        self.renderer = open_renderer(model, opt.width, opt.height)
        self.scene_option = scene_option()
        self.tool_geoms = tool_geom_ids(model, self.embodiment, self.layout.motion.tool)
        self.site = model.site(self.embodiment.arm_for(self.layout.motion.tool).tcp_site).id
        self.qadr = np.array(
            [model.joint(j).qposadr[0] for j in self.layout.motion.joint_plan.joint_names]
        )

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData, k: int) -> None:
        i = self.index.get(k)
        if i is None:
            return
        if self.renderer is None:
            self._open(model)
        assert self.renderer is not None
        # Refresh the derived quantities so image, TCP pose and joint state are one instant.
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_camlight(model, data)
        tool = self.layout.motion.tool
        self.T[i, :3, :3] = data.site_xmat[self.site].reshape(3, 3)
        self.T[i, :3, 3] = data.site_xpos[self.site]
        self.T[i, 3, 3] = 1.0
        measured = self.embodiment.measure_effectors(model, data)
        if tool not in measured:
            raise TcidmError(
                f"{self.embodiment.name}: measure_effectors gives no value for {tool!r}"
            )
        self.aperture_m[i] = measured[tool]
        self.q[i] = data.qpos[self.qadr]

        r = self.renderer  # one scene, rendered as RGB, z-depth (m) and segmentation
        r.update_scene(data, camera=CAMERA, scene_option=self.scene_option)
        rgb = r.render()
        r.enable_depth_rendering()
        depth = r.render().copy()
        r.disable_depth_rendering()
        depth[depth >= self.options.far_m] = 0.0  # also the background (rendered at zfar)
        if i == 0:
            self.depth0 = depth.astype(np.float32)
        if self.options.gt_depth:
            self.depths.append(depth.astype(np.float32))
        relative = self.relative.frame(i, depth) if self.relative is not None else None
        self.writer.add_frame(rgb, relative)
        if self.options.gt_masks or i == 0:
            r.enable_segmentation_rendering()
            mask = tool_mask(r.render(), self.tool_geoms)
            r.disable_segmentation_rendering()
            if i == 0 and mask.sum() < MIN_TOOL_PX_FRAME0:
                raise TcidmError(
                    f"render: the tool covers only {int(mask.sum())} pixels of frame 0 "
                    f"(needs {MIN_TOOL_PX_FRAME0}); try another seed or a larger image"
                )
            if self.options.gt_masks:
                self.masks.append(mask)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()
        self.writer.close()
        if self.renderer is not None:
            self.renderer.close()


def render_bundle(
    embodiment: Embodiment, out_dir: Path, options: RenderOptions, progress: bool = False
) -> Path:
    """Render the plan bundle of `options.seed` into `out_dir` (created; replaced files) and
    return it. Nothing is left in `out_dir` if rendering fails. `progress`: a tqdm bar on stderr.
    """
    layout = plan_scene(embodiment, options)
    motion = layout.motion
    variation = layout.variation
    out_dir = Path(out_dir)
    with staged_output(out_dir) as stage:
        recorder = _FrameRecorder(embodiment, layout, options, stage, progress)
        spec = build_spec(embodiment, motion.tool, variation)
        try:
            replay(embodiment, motion.joint_plan, spec, hold_s=0.0, observers=[recorder])
        finally:
            recorder.close()
        n = motion.frames.size
        if recorder.depth0 is None or len(recorder.masks) not in (0, n):
            raise TcidmError(f"render: the replay reached {len(recorder.masks)} of {n} frames")
        stroke = embodiment.gripper_stroke_m(motion.tool) or 1.0
        aperture = np.clip(recorder.aperture_m / stroke, 0.0, 1.0)
        meta = BundleMeta(
            instruction=motion.instruction,
            embodiment=embodiment.name,
            joint_names=motion.joint_plan.joint_names,
            q0=recorder.q[0],
            T_base_tcp0=per_tool({motion.tool: recorder.T[0]}),
            effector0=per_tool({motion.tool: {"aperture": float(aperture[0])}}),
            relative_kind=recorder.relative.kind if recorder.relative is not None else None,
        )
        recorder.writer.finish(recorder.depth0, meta)
        plan_times = motion.joint_plan.times[motion.frames] - motion.joint_plan.times[0]
        scene = variation.to_json()
        scene["visibility_check"] = {
            "frames": (layout.check_frames - motion.frames[0]).tolist(),
            "visible_fraction": layout.visible_fraction.tolist(),
        }
        GroundTruth(
            times=plan_times - plan_times[0],
            plan_times=plan_times,
            tool=motion.tool,
            T_base_tcp=recorder.T,
            aperture_m=recorder.aperture_m,
            aperture=aperture,
            q=recorder.q,
            joint_names=motion.joint_plan.joint_names,
            seed=options.seed,
            options=options.to_json(),
            scene=scene,
            tool_mask=np.stack(recorder.masks) if options.gt_masks else None,
            depth=np.stack(recorder.depths) if options.gt_depth else None,
            rel_scale=recorder.relative.scale if recorder.relative else None,
            rel_shift=recorder.relative.shift if recorder.relative else None,
        ).save(stage / GT_FILENAME)
    return out_dir
