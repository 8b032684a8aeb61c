"""The demo's whole chain: a rendered plan video -> perception -> IK -> MuJoCo beside the cube.

Kept apart from `demos.pick_place` (the task, its scripted plan and its execution), which the
renderer uses to script its expert: this module uses the renderer.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.demos.pick_place import PickPlaceOutcome, run_pick_place
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.run import run_bundle
from tcidm_core.registry import Registry
from tcidm_core.render import RenderOptions, plan_scene, render_bundle


def run_pick_place_from_video(
    embodiment: Embodiment,
    registry: Registry,
    out: Path,
    seed: int = 0,
    width: int = 640,
    height: int = 480,
    flicker: float = 0.005,
    video: bool = True,
) -> tuple[PickPlaceOutcome, dict[str, Any]]:
    """The whole chain: render a plan video -> perceive the TCP trajectory, and the aperture with
    the configured head -> IK -> MuJoCo execution in the same scene, filmed by the plan's camera.
    Writes the bundle and all outputs into `out`, with `side_by_side.mp4` (plan | execution)."""
    options = RenderOptions(
        seed=seed,
        width=width,
        height=height,
        relative_depth=True,
        flicker=flicker,
        gt_masks=False,
    )
    variation = plan_scene(embodiment, options).variation
    bundle = render_bundle(embodiment, out / "bundle", options, progress=True)
    result, _, report = run_bundle(bundle, registry, embodiment, out)
    meta_q0 = np.asarray(json.loads((bundle / "meta.json").read_text())["q0"])
    outcome = run_pick_place(
        embodiment,
        variation.task,
        plan=result.plan,
        video_path=out / "execution.mp4" if video else None,
        q0=meta_q0,
        obstacles=variation.distractors,
        camera=variation.camera,
    )
    if video:
        from tcidm_core.sim.side_by_side import side_by_side

        side_by_side(
            bundle / "video.mp4", out / "execution.mp4", out / "side_by_side.mp4", result.plan.fps
        )
    return outcome, report
