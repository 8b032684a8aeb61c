"""Plugin `benchmarks`: registers the in-tree benchmarks that `tcidm bench NAME` runs.

They load through the `tcidm` entry-point group like a third-party plugin's benchmark
(`tcidm_register_benchmarks`, docs/plugins.md). Each takes the registry and the parsed `tcidm
bench` arguments and returns the table to print.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import ComponentEntry, Registry


def ik(registry: Registry, args: argparse.Namespace) -> str:
    from tcidm_core.bench import bench_ik_embodiment

    return bench_ik_embodiment(registry, args.embodiment, args.waypoints, list(args.set or []))


def perception(registry: Registry, args: argparse.Namespace) -> str:
    from tcidm_core.cli_args import parse_size

    plot = Path(args.plot)
    if args.suite == "randomized":
        from tcidm_core.bench.randomized import run as run_randomized

        return run_randomized(
            args.embodiment,
            args.scenes or 6,
            args.first_seed,
            args.duration,
            args.condition,
            args.workers,
            args.address,
            plot.with_name(plot.stem + "_randomized.png"),
            Path(args.cache) if args.cache else None,
            tuple(args.set or ()),
        )
    from tcidm_core.bench.perception import run

    width, height = parse_size(args.size)
    plot.parent.mkdir(parents=True, exist_ok=True)
    embodiment = registry.create(args.embodiment, overrides=list(args.set or []))
    cache = Path(args.cache) if args.cache else None
    table = run(
        embodiment,
        width,
        height,
        args.duration,
        min(args.scenarios, 6),
        plot,
        args.condition,
        cache,
    )
    return f"{table}\nplot of one scenario: {plot}"


def pick_place(registry: Registry, args: argparse.Namespace) -> str:
    from tcidm_core.cli_args import parse_size

    width, height = parse_size(args.size)
    results = Path(args.out or "tcidm_out/bench_pick_place") / "results.json"
    if args.suite == "randomized":
        from tcidm_core.bench.pick_place_randomized import run_pick_place_suite

        return run_pick_place_suite(
            args.embodiment,
            args.scenes or 20,
            args.first_seed,
            width,
            height,
            args.workers,
            args.address,
            tuple(args.set or ()),
            results,
        )
    return _pick_place_heads(registry, args, execute=True)


def gripper_head(registry: Registry, args: argparse.Namespace) -> str:
    return _pick_place_heads(registry, args, execute=False)


def _pick_place_heads(registry: Registry, args: argparse.Namespace, execute: bool) -> str:
    """Every aperture head on the same scenes; `execute`: also run the plans (pick-place)."""
    from tcidm_core.bench.pick_place import run as run_pick_place
    from tcidm_core.bench.randomized import fresh_first_seed
    from tcidm_core.cli_args import parse_size

    width, height = parse_size(args.size)
    overrides = [*(args.set or []), "effector.source=geometric"]
    embodiment = registry.create(args.embodiment, overrides=overrides)
    cache = Path(args.cache or "tcidm_out/bench_scenes")
    randomized = args.suite == "randomized"  # gripper-head only: pick-place's suite runs above
    first = fresh_first_seed() if randomized else 1000
    return run_pick_place(
        embodiment,
        args.scenes or 10,
        width,
        height,
        cache,
        execute,
        first_seed=first if args.first_seed is None else args.first_seed,
        scene="randomized" if randomized else "demo",
        results=Path(args.out or "tcidm_out/bench_pick_place") / "results.json",
    )


def parallel(registry: Registry, args: argparse.Namespace) -> str:
    from tcidm_core.bench.parallel import run as run_parallel

    first = 1000 if args.first_seed is None else args.first_seed
    return run_parallel(args.embodiment, args.episodes, first, args.address, args.repeats)


def metaworld(registry: Registry, args: argparse.Namespace) -> str:
    from tcidm_core.metaworld.bench import run as bench_metaworld

    return bench_metaworld(
        args.tasks or "mt10",
        args.seeds,
        args.cameras,
        args.depth,
        args.methods,
        args.workers or 1,
        Path(args.out or "tcidm_out/bench_metaworld"),
        args.address,
        tuple(args.set or ()),
        args.depth_model,
    )


def retarget(registry: Registry, args: argparse.Namespace) -> str:
    from tcidm_core.hands.bench import run as bench_retarget

    return bench_retarget(registry, args.hand, args.poses)


def hands(registry: Registry, args: argparse.Namespace) -> str:
    from tcidm_core.cli_args import parse_size
    from tcidm_core.hands.bench_hands import run as bench_hands

    width, height = parse_size(args.size)
    return bench_hands(
        registry,
        args.hands,
        args.tasks,
        10 if args.scenes is None else args.scenes,
        args.first_seed,
        args.keypoints,
        width,
        height,
        args.workers,
        Path(args.out or "tcidm_out/bench_hands"),
    )


BUILT_IN: dict[str, tuple[Callable[[Registry, argparse.Namespace], str], str]] = {
    "ik": (ik, "mink vs placo waypoint rate + sim RTF"),
    "perception": (perception, "TCP accuracy on renders"),
    "pick-place": (pick_place, "success over held-out scenes per aperture head"),
    "gripper-head": (gripper_head, "aperture accuracy and rate only"),
    "retarget": (retarget, "learned vs optimisation hand retargeters"),
    "hands": (
        hands,
        "hand keypoints, wrist and task success on fresh scenes; retargeters vs dex-retargeting",
    ),
    "parallel": (parallel, "episodes per minute on Ray with 1 vs 2 workers"),
    "metaworld": (metaworld, "Meta-World success of the expert, oracle replay and tcidm"),
}
"""The in-tree benchmarks: name -> (runner, description)."""


@hookimpl
def tcidm_register_benchmarks(register: Callable[[ComponentEntry], None]) -> None:
    for name, (run, description) in BUILT_IN.items():
        register(ComponentEntry(name, run, description))
