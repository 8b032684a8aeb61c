"""`plan_scene`: the scene family of `RenderOptions.scene` drawn for its seed and checked."""

from __future__ import annotations

from tcidm_core.embodiment import Embodiment
from tcidm_core.render.layout import Layout, plan_demo_scene
from tcidm_core.render.options import RenderOptions
from tcidm_core.render.random_layout import plan_randomized


def plan_scene(embodiment: Embodiment, options: RenderOptions) -> Layout:
    """The task, scene, camera and occluder for `options.seed`: the demo's family
    (`layout.plan_demo_scene`) or, with `scene = "randomized"`, the randomized one
    (`random_layout.plan_randomized`)."""
    if options.scene == "randomized":
        return plan_randomized(embodiment, options)
    return plan_demo_scene(embodiment, options)
