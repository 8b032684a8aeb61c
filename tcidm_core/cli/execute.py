"""A JointPlan's ways out: `tcidm replay` (MuJoCo), `tcidm export` (a controller's stream) and
`tcidm dry-run` (what an executor would refuse)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tcidm_core.cli.common import (
    DEFAULT_EMBODIMENT,
    add_embodiment_args,
    embodiment_of,
    registry_of,
    write_json,
)
from tcidm_core.cli.report import stream_line
from tcidm_core.errors import ConfigError, PluginLoadError

if TYPE_CHECKING:
    from tcidm_core.joint_plan import JointPlan
    from tcidm_core.tool_plan import ToolPlan


def cmd_replay(args: argparse.Namespace) -> int:
    from tcidm_core.joint_plan import JointPlan
    from tcidm_core.sim.replay import replay

    joint_plan = JointPlan.load(Path(args.input))
    embodiment = embodiment_of(args)
    embodiment.check_joint_plan(joint_plan)
    video = Path(args.video) if args.video else None
    result = replay(embodiment, joint_plan, video_path=video)
    summary = result.summary()
    print(json.dumps(summary, indent=2))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        write_json(Path(args.out), summary)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from tcidm_core.export import check_format, check_out, export_plan
    from tcidm_core.ik.stream import check_rate
    from tcidm_core.joint_plan import JointPlan

    out = check_out(Path(args.out))
    fmt = check_format(args.format, out)
    rate = check_rate(args.rate)
    joint_plan = JointPlan.load(Path(args.input))
    embodiment = embodiment_of(args)
    joint_plan.require_joints(embodiment.joint_names)
    result = export_plan(
        joint_plan,
        embodiment.limits,
        fmt,
        rate,
        out,
        allow_unreachable=args.allow_unreachable,
        source=f"{args.input} ({embodiment.name})",
    )
    if result.unreachable:
        print(
            f"WARNING: {result.unreachable} unreachable waypoint(s) exported (--allow-unreachable)",
            file=sys.stderr,
        )
    print(f"tcidm export: {args.input} ({embodiment.name}) -> {fmt} at {rate:g} Hz")
    print(stream_line(result.stream.summary(), result.ratios))
    print(f"  written to {result.path}")
    return 0


def cmd_dry_run(args: argparse.Namespace) -> int:
    from tcidm_core.execute.base import Executor, ExecutorOptions
    from tcidm_core.execute.commands import check_interpolation
    from tcidm_core.export import unreachable_refusal
    from tcidm_core.ik.stream import check_rate
    from tcidm_core.joint_plan import JointPlan

    rate = check_rate(args.rate)
    check_interpolation(args.interpolation)
    if not (args.tracking_mm > 0 and np.isfinite(args.tracking_mm)):
        raise ConfigError(f"--tracking-mm: expected a number > 0 (mm), got {args.tracking_mm:g}")
    joint_plan = JointPlan.load(Path(args.input))
    tool_plan = _grasp_plan(args, joint_plan)
    registry = registry_of(args)
    entry = registry.executor(args.executor)
    embodiment = registry.create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )
    joint_plan.require_joints(embodiment.joint_names)
    scene = None
    if args.bundle:
        from tcidm_core.collision.bundle_scene import bundle_scene

        scene = bundle_scene(registry, embodiment, Path(args.bundle), joint_plan, tool_plan)
    options = ExecutorOptions(
        rate_hz=rate,
        interpolation=args.interpolation,
        tracking_tol_m=args.tracking_mm * 1e-3,
        obstacles=scene.obstacles if scene is not None else None,
    )
    executor = entry.factory(embodiment, options)
    if not isinstance(executor, Executor):
        raise PluginLoadError(f"executor {args.executor!r}: its factory returned {executor!r}")
    print(
        f"tcidm dry-run: {args.input} on {embodiment.name}, executor {executor.name} at "
        f"{rate:g} Hz ({args.interpolation} commands)"
    )
    if scene is not None:
        st = scene.stats
        print(
            f"  scene  frame 0 of {args.bundle}: {st['obstacle_voxels']} obstacle voxels "
            f"({len(scene.obstacles)} columns); left out: {st['robot_voxels']} of the robot, "
            f"{st['grasped_voxels']} of the object to be grasped; {st['ms']:.0f} ms"
        )
    unreachable = unreachable_refusal(joint_plan)
    if unreachable:
        print(f"  WARNING: {unreachable}")
    if executor.simulated:
        execution = executor.execute(joint_plan)
        refusals, metrics = execution.refusals, execution.metrics
    else:  # a real robot: check only, nothing moves in a dry run
        refusals, metrics = executor.check(joint_plan), {}
    if "commands" in metrics and "deviation_rad" in metrics["commands"]:
        print(stream_line(metrics["commands"], metrics["limit_ratios"]))
    elif "limit_ratios" in metrics:
        worst = ", ".join(f"{k} {v:.3f}" for k, v in metrics["limit_ratios"].items())
        print(f"  commands {metrics['commands']['samples']} samples; worst rate / limit: {worst}")
    if "tcp_tracking_mm" in metrics:
        t = metrics["tcp_tracking_mm"]
        print(
            f"  sim    TCP tracking mean {t['mean']:.2f} mm, max {t['max']:.2f} mm (bound "
            f"{args.tracking_mm:g}); joint tracking max {metrics['joint_tracking_rad_max']:.4f} "
            f"rad; real-time factor {metrics['realtime_factor']:.1f}"
        )
    for refusal in refusals[:20]:
        print(f"  REFUSED {refusal}")
    if len(refusals) > 20:
        print(f"  ... and {len(refusals) - 20} more")
    if args.json:
        report = {
            "executor": executor.name,
            "accepted": not refusals,
            "refusals": [r.to_json() for r in refusals],
            "metrics": metrics,
            "scene": scene.stats if scene is not None else None,
        }
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        write_json(Path(args.json), report)
    verdict = "accepted" if not refusals else f"{len(refusals)} refusal(s)"
    print(f"  result {verdict}: {'exit 0' if not refusals else 'exit 1'}")
    return 0 if not refusals else 1


def _grasp_plan(args: argparse.Namespace, joint_plan: JointPlan) -> ToolPlan | None:
    """The ToolPlan whose gripper closings mark the object to be grasped in `--bundle`'s frame 0:
    `--tool-plan`, else the `tool_plan.json` beside the joint plan, else None."""
    from tcidm_core.errors import MissingFileError, PlanValidationError
    from tcidm_core.tool_plan import ToolPlan

    if args.tool_plan is not None and not args.bundle:
        raise ConfigError("--tool-plan: only with --bundle (it marks the object in frame 0)")
    if not args.bundle:
        return None
    if args.tool_plan is not None:
        path = Path(args.tool_plan)
        if not path.exists():
            raise MissingFileError(f"--tool-plan: {path} not found; expected a tool_plan.json")
    else:
        source = Path(args.input)
        path = (source if source.is_dir() else source.parent) / "tool_plan.json"
        if not path.is_file():
            return None
    plan = ToolPlan.load(path)
    if plan.n_frames != joint_plan.n_waypoints:
        raise PlanValidationError(
            f"--tool-plan {path}: {plan.n_frames} frames, the joint plan has "
            f"{joint_plan.n_waypoints} waypoints; expected the ToolPlan it was solved from"
        )
    return plan


def add_parsers(sub: Any) -> None:
    """`replay`, `export`, `dry-run`."""
    p = sub.add_parser("replay", help="execute a JointPlan in MuJoCo and report tracking")
    p.add_argument("input", help="joint_plan.npz, or a folder holding one")
    add_embodiment_args(p)
    p.add_argument("--video", help="write the replay to this MP4")
    p.add_argument("--out", help="write the metrics to this JSON file")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser(
        "export", help="stream a JointPlan at a controller's rate within its limits: ROS 2 / CSV"
    )
    p.add_argument("input", help="joint_plan.npz, or a folder holding one")
    add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
    p.add_argument(
        "--format", help="ros2 (trajectory_msgs/JointTrajectory YAML) or csv (default: by suffix)"
    )
    p.add_argument("--rate", default="1000", help="samples per second (Hz, default 1000)")
    p.add_argument("--out", required=True, help="the file to write")
    p.add_argument(
        "--allow-unreachable",
        action="store_true",
        help="export a plan with unreachable waypoints (refused by default), with a warning",
    )
    p.set_defaults(func=cmd_export)

    p = sub.add_parser(
        "dry-run", help="what a robot's controller would refuse of a JointPlan (exit 1 if any)"
    )
    p.add_argument("input", help="joint_plan.npz, or a folder holding one")
    add_embodiment_args(p)
    p.add_argument("--executor", default="mujoco", help="a registered executor (default mujoco)")
    p.add_argument("--rate", default="1000", help="the controller's rate (Hz, default 1000)")
    p.add_argument(
        "--interpolation",
        default="ruckig",
        help="ruckig (jerk-limited, within the limits) or linear (straight lines, naive)",
    )
    p.add_argument("--tracking-mm", type=float, default=10.0, help="TCP tracking error bound (mm)")
    p.add_argument("--json", help="also write the refusals and metrics to this JSON file")
    p.add_argument(
        "--bundle",
        help="a plan bundle: the obstacles its frame-0 depth shows join the table in the "
        "simulated scene (contacts with them are refused as collision)",
    )
    p.add_argument(
        "--tool-plan",
        help="with --bundle: the ToolPlan the joint plan was solved from; its gripper closings "
        "mark the object to be grasped, left out of the obstacles (default: tool_plan.json "
        "beside the joint plan, if any)",
    )
    p.set_defaults(func=cmd_dry_run)
