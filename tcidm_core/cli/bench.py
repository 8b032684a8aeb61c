"""`tcidm bench WHAT`: the registered benchmarks that print a table (`tcidm_core.bench`)."""

from __future__ import annotations

import argparse
from typing import Any

from tcidm_core.bench.plugin import BUILT_IN
from tcidm_core.cli.common import DEFAULT_EMBODIMENT, add_embodiment_args, registry_of


def cmd_bench(args: argparse.Namespace) -> int:
    from tcidm_core.bench import run_bench

    print(run_bench(args.what, registry_of(args), args))
    return 0


def add_parsers(sub: Any) -> None:
    p = sub.add_parser("bench", help="benchmarks that print a table")
    p.add_argument(
        "what",
        metavar="WHAT",
        help="a registered benchmark (`tcidm plugins` lists them; plugins add their own); built "
        "in: " + "; ".join(f"{name}: {text}" for name, (_, text) in BUILT_IN.items()),
    )
    add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
    p.add_argument("--waypoints", type=int, default=600, help="ik: trajectory length")
    p.add_argument("--size", default="640x480", help="perception: render size WxH")
    p.add_argument("--scenarios", type=int, default=6, help="perception: how many (max 6)")
    p.add_argument("--duration", type=float, help="perception: clip length (s; default all)")
    p.add_argument("--plot", default="tcidm_out/bench_perception.png", help="perception: PNG")
    p.add_argument(
        "--condition", action="append", help="perception: depth condition(s) only (default: all)"
    )
    p.add_argument(
        "--suite",
        choices=["fixed", "randomized"],
        default="fixed",
        help="perception, pick-place, gripper-head: the fixed bench scenes (default) or fresh "
        "randomized scenes (`tcidm render --scene randomized`), seeds drawn per run unless "
        "--first-seed (gripper-head: every head on the same randomized bundles)",
    )
    p.add_argument(
        "--scenes",
        type=int,
        help="pick-place, gripper-head, hands: how many (default 10; hands: per task); perception "
        "--suite randomized: scenes per condition (default 6)",
    )
    p.add_argument(
        "--first-seed",
        type=int,
        help="pick-place, gripper-head, parallel: seed of the first scene (default 1000; >= 1000: "
        "held out from training); randomized suites and hands: default drawn from the clock",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="randomized suites: scenes run at once (default: all cores); metaworld, hands: "
        "process pool size (default 1: serial)",
    )
    p.add_argument(
        "--cache",
        help="pick-place, gripper-head (default tcidm_out/bench_scenes), perception (default: "
        "none, rendered afresh): a folder of rendered bundles, reused by the next run",
    )
    p.add_argument("--hand", action="append", help="retarget: hand plugin(s) (default: all)")
    p.add_argument("--episodes", type=int, default=12, help="parallel: episodes per mode")
    p.add_argument(
        "--address",
        help="parallel, metaworld, randomized suites: join this Ray cluster (default: local)",
    )
    p.add_argument("--repeats", type=int, default=2, help="parallel: timed runs per worker count")
    p.add_argument("--poses", type=int, default=500, help="retarget: held-out poses")
    p.add_argument(
        "--tasks",
        help="metaworld: mt10 | mt50 | a level | NAMES (default mt10); hands: ball,cloth (default)",
    )
    p.add_argument(
        "--hands", help="hands: comma-separated hand plugins (default: every dexterous hand)"
    )
    p.add_argument(
        "--keypoints",
        default="mediapipe,oracle",
        help="hands: keypoint sources to run the tasks on",
    )
    p.add_argument("--seeds", default="0", help="metaworld: N, N,M,... or N-M")
    p.add_argument("--cameras", default="corner", help="metaworld: comma-separated cameras")
    p.add_argument("--depth", default="f0", choices=["f0", "rel"], help="metaworld: bundle depth")
    p.add_argument(
        "--depth-model",
        default="affine_depth_1pct",
        help="metaworld, --depth rel: the video-depth stand-in (default affine_depth_1pct; "
        "affine_disparity_2pct, or the older flicker_0.5pct)",
    )
    p.add_argument(
        "--methods",
        default="expert,oracle,tcidm,paper",
        help="metaworld: which of expert, oracle, tcidm, paper, franka_oracle (the oracle on the Franka + 2F-85, Sawyer removed), franka_tcidm (oracle alone films nothing)",
    )
    p.add_argument(
        "--out",
        help="metaworld: output folder (default tcidm_out/bench_metaworld); pick-place: its "
        "results.json with each plan's collision check (default tcidm_out/bench_pick_place); "
        "hands: the scenes and results.json (default tcidm_out/bench_hands)",
    )
    p.set_defaults(func=cmd_bench)
