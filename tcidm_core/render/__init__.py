"""Plan bundles rendered from a simulated expert: the world model's stand-in for demos and tests.

`render_bundle(embodiment, out_dir, RenderOptions(seed=...))` writes `video.mp4`, `depth0.npy`,
optional `depth/*.npy`, `meta.json` (docs/design.md §2) and `ground_truth.npz` (benchmarks only).
"""

from tcidm_core.render.bundle import render_bundle
from tcidm_core.render.ground_truth import GroundTruth
from tcidm_core.render.layout import Layout
from tcidm_core.render.options import RenderOptions
from tcidm_core.render.plan import plan_scene

__all__ = ["GroundTruth", "Layout", "RenderOptions", "plan_scene", "render_bundle"]
