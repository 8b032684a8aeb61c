"""`tcidm render`: a plan bundle with ground truth, rendered from a simulated expert."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.cli.common import DEFAULT_EMBODIMENT, add_embodiment_args, embodiment_of
from tcidm_core.cli_args import parse_size


def cmd_render(args: argparse.Namespace) -> int:
    from tcidm_core.render import RenderOptions, render_bundle
    from tcidm_core.render.depth_conditions import depth_fields
    from tcidm_core.render.ground_truth import FILENAME

    width, height = parse_size(args.size)
    options = RenderOptions(
        seed=args.seed,
        width=width,
        height=height,
        start_s=args.start,
        duration_s=args.duration,
        max_frames=args.frames,
        gripper_texture=args.texture,
        occluder=args.occluder,
        scene=args.scene,
        distractor_colour=args.distractor_colour,
        **depth_fields(args.depth_error, args.depth_kind, args.relative_depth),
        vary_aperture=args.vary_aperture,
    )
    embodiment = embodiment_of(args)
    start = time.perf_counter()
    out = render_bundle(embodiment, Path(args.out), options, progress=True)
    elapsed = time.perf_counter() - start
    with np.load(out / FILENAME, allow_pickle=False) as gt:
        frames = int(gt["times"].shape[0])
    print(
        f"tcidm render: {frames} frames of {width}x{height} ({embodiment.name}, seed {args.seed}) "
        f"in {elapsed:.1f} s ({elapsed / frames * 1e3:.0f} ms/frame)"
    )
    print(f"  bundle written to {out.resolve()}")
    return 0


def add_parsers(sub: Any) -> None:
    p = sub.add_parser(
        "render", help="render a plan bundle (video, depth, meta.json, ground truth) from sim"
    )
    add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
    p.add_argument("--seed", type=int, default=0, help="draws task, camera, lights, textures")
    p.add_argument("--out", required=True, help="bundle folder")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT in pixels (default 640x480)")
    p.add_argument(
        "--scene",
        choices=("demo", "randomized"),
        default="demo",
        help="scene family (default demo)",
    )
    p.add_argument(
        "--texture",
        choices=("stock", "dark", "light", "textured"),
        help="gripper look (default: by seed)",
    )
    p.add_argument(
        "--occluder",
        action=argparse.BooleanOptionalAction,
        help="force poles that hide part of the gripper, or none (default: demo none, "
        "randomized 0-2 by seed)",
    )
    p.add_argument(
        "--distractor-colour",
        choices=("gripper",),
        help="randomized: every distractor in the gripper's colour (default: some of them)",
    )
    p.add_argument(
        "--relative-depth",
        type=float,
        metavar="FLICKER",
        help="also write depth/*.npy, relative depth with this per-frame flicker (0.01 = 1 %%)",
    )
    p.add_argument(
        "--depth-error",
        metavar="PRESET",
        help="also write depth/*.npy from this depth-error preset, e.g. affine_depth_1pct or "
        "affine_disparity_2pct (render/depth_conditions.py)",
    )
    p.add_argument(
        "--depth-kind",
        choices=["depth", "disparity"],
        help="relative depth affine in depth (m) or in disparity (1/m); implies depth/*.npy",
    )
    p.add_argument(
        "--vary-aperture",
        action="store_true",
        help="training renders: close in the air first, dwell open around the placed cube",
    )
    p.add_argument("--start", type=float, default=0.0, help="clip start in the plan (s)")
    clip = p.add_mutually_exclusive_group()
    clip.add_argument("--frames", type=int, help="render this many frames")
    clip.add_argument("--duration", type=float, help="render this many seconds")
    p.set_defaults(func=cmd_render)
