"""`tcidm bench`: benchmarks that print tables (never timed tests; compare ratios within a run)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from tcidm_core.bench.ik import bench_ik, format_table
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.ik.base import IKBackend
from tcidm_core.motion import wobble_trajectory
from tcidm_core.registry import Registry

BENCHMARKS = ("ik", "perception", "pick-place", "gripper-head", "retarget", "parallel", "metaworld")


def run_bench(what: str, registry: Registry, args: argparse.Namespace) -> str:
    if what == "ik":
        return bench_ik_embodiment(registry, args.embodiment, args.waypoints, list(args.set or []))
    if what == "perception" and args.suite == "randomized":
        from tcidm_core.bench.randomized import run as run_randomized

        plot = Path(args.plot)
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
    if what == "perception":
        from tcidm_core.bench.perception import run
        from tcidm_core.cli_args import parse_size

        width, height = parse_size(args.size)
        plot = Path(args.plot)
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
    if what == "pick-place" and args.suite == "randomized":
        from tcidm_core.bench.pick_place_randomized import run_pick_place_suite
        from tcidm_core.cli_args import parse_size

        width, height = parse_size(args.size)
        return run_pick_place_suite(
            args.embodiment,
            args.scenes or 20,
            args.first_seed,
            width,
            height,
            args.workers,
            args.address,
            tuple(args.set or ()),
            Path(args.out or "tcidm_out/bench_pick_place") / "results.json",
        )
    if what in ("pick-place", "gripper-head"):
        from tcidm_core.bench.pick_place import run as run_pick_place
        from tcidm_core.cli_args import parse_size

        width, height = parse_size(args.size)
        overrides = [*(args.set or []), "effector.source=geometric"]
        embodiment = registry.create(args.embodiment, overrides=overrides)
        cache = Path(args.cache or "tcidm_out/bench_scenes")
        from tcidm_core.bench.randomized import fresh_first_seed

        randomized = args.suite == "randomized"  # gripper-head only: pick-place returned above
        first = fresh_first_seed() if randomized else 1000
        return run_pick_place(
            embodiment,
            args.scenes or 10,
            width,
            height,
            cache,
            what == "pick-place",
            first_seed=first if args.first_seed is None else args.first_seed,
            scene="randomized" if randomized else "demo",
            results=Path(args.out or "tcidm_out/bench_pick_place") / "results.json",
        )
    if what == "parallel":
        from tcidm_core.bench.parallel import run as run_parallel

        return run_parallel(
            args.embodiment,
            args.episodes,
            1000 if args.first_seed is None else args.first_seed,
            args.address,
            args.repeats,
        )
    if what == "metaworld":
        from tcidm_core.metaworld.bench import run as bench_metaworld

        return bench_metaworld(
            args.tasks,
            args.seeds,
            args.cameras,
            args.depth,
            args.methods,
            args.workers or 1,
            Path(args.out or "tcidm_out/bench_metaworld"),
            args.address,
        )
    if what == "retarget":
        from tcidm_core.hands.bench import run as bench_retarget

        return bench_retarget(registry, args.hand, args.poses)
    raise TcidmError(f"unknown benchmark {what!r}; valid: {list(BENCHMARKS)}")


def bench_ik_embodiment(
    registry: Registry, name: str, n_waypoints: int, overrides: list[str]
) -> str:
    """mink vs placo on the same 30 Hz trajectory of every tool, then the sim real-time factor."""
    robots = {
        backend: registry.create(name, overrides=[*overrides, f"ik.backend={backend}"])
        for backend in ("mink", "placo")
    }
    mink_robot = robots["mink"]
    fps = 30.0
    starts = mink_robot.fk(mink_robot.home_q)
    lines = [
        f"IK benchmark: {name}, {n_waypoints} waypoints at {fps:g} Hz (wobble_trajectory per tool), "
        f"iterations per waypoint {mink_robot.config.ik.iterations}, best of 3"
    ]
    rows = []
    for backend, robot in robots.items():
        times = np.zeros(0)
        targets: dict[str, np.ndarray] = {}
        for tool, T0 in starts.items():
            times, T = wobble_trajectory(T0, n_waypoints, fps)
            targets[robot.tcp_frame(tool)] = T
        backends: dict[str, IKBackend] = {backend: robot.ik_backend}
        rows += bench_ik(
            backends, robot.limits, robot.config.ik, times, targets, q0=robot.home_q, repeats=3
        )
    lines.append(format_table(rows))
    rate = {r["backend"]: r["waypoints_per_s"] for r in rows}
    lines.append(f"placo / mink waypoint rate: {rate['placo'] / rate['mink']:.2f}x")
    lines.append(_sim_rtf(mink_robot, starts, n_waypoints, fps))
    return "\n".join(lines)


def _sim_rtf(robot: Embodiment, starts: dict[str, np.ndarray], n_waypoints: int, fps: float) -> str:
    """Replay the benchmark trajectory (gripper open) and report the simulation speed."""
    from tcidm_core.effector import GripperState
    from tcidm_core.sim.replay import replay
    from tcidm_core.tool_plan import ToolPlan

    tracks = []
    times = np.zeros(0)
    for tool, T0 in starts.items():
        times, T = wobble_trajectory(T0, n_waypoints, fps)
        stroke = robot.gripper_stroke_m(tool)
        opened = GripperState.from_metres(np.full(n_waypoints, stroke), stroke) if stroke else None
        tracks.append(ToolPlan.single(tool, times, T, opened).tools[0])
    joint_plan = robot.solve(ToolPlan(fps=fps, times=times, tools=tuple(tracks)), q0=robot.home_q)
    start = time.perf_counter()
    result = replay(robot, joint_plan, hold_s=0.0)
    wall = time.perf_counter() - start
    sim_s = times[-1] + robot.config.sim.settle_s
    return (
        f"sim: {sim_s:.1f} s simulated at {1 / robot.config.sim.timestep_s:.0f} Hz, physics-only "
        f"real-time factor {result.realtime_factor:.1f}, whole replay {sim_s / wall:.1f}x real "
        f"time; TCP tracking mean {result.pos_err_m.mean() * 1e3:.2f} mm, "
        f"max {result.pos_err_m.max() * 1e3:.2f} mm"
    )
