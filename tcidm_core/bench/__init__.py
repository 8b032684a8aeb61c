"""`tcidm bench`: benchmarks that print tables (never timed tests; compare ratios within a run)."""

from __future__ import annotations

import argparse
import time

import numpy as np

from tcidm_core.bench.ik import bench_ik, format_table
from tcidm_core.embodiment import Embodiment
from tcidm_core.ik.base import IKBackend
from tcidm_core.motion import wobble_trajectory
from tcidm_core.registry import Registry


def run_bench(what: str, registry: Registry, args: argparse.Namespace) -> str:
    """The table of benchmark `what`, looked up in `registry` (`tcidm_register_benchmarks`; the
    built-in ones: `tcidm_core.bench.plugin`); an unknown name is a `ConfigError` listing them."""
    return str(registry.benchmark(what).factory(registry, args))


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
