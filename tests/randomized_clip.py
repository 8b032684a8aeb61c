"""A short randomized plan clip of the Franka + 2F-85 with 1 % correlated relative depth, as
`tcidm bench perception --suite randomized` renders its scenes, for the perception tests."""

from __future__ import annotations

from pathlib import Path

from tcidm_core.registry import load_registry
from tcidm_core.render import render_bundle
from tcidm_core.render.depth_conditions import render_options_for


def render_randomized_clip(
    folder: Path, seed: int, size: tuple[int, int], start_s: float, duration_s: float = 2.5
) -> Path:
    """Render scene `seed` (`size` px, from `start_s` for `duration_s` s of its plan) into
    `folder`; returns the bundle's folder."""
    options = render_options_for(
        "affine_depth_1pct",
        seed=seed,
        width=size[0],
        height=size[1],
        start_s=start_s,
        duration_s=duration_s,
        scene="randomized",
        gt_masks=False,
    )
    return render_bundle(load_registry().create("franka_2f85"), folder, options)
