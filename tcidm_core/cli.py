"""`tcidm` command line. Every error exits with code 2 and a one-line message."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core import __version__
from tcidm_core.cli_args import parse_q0, parse_size
from tcidm_core.errors import ConfigError, MissingFileError, PluginLoadError, TcidmError
from tcidm_core.registry import Registry, load_registry

DEFAULT_EMBODIMENT = "franka_2f85"


def _registry(args: argparse.Namespace) -> Registry:
    return load_registry(strict=True if args.strict else None)


def _embodiment(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    return _registry(args).create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


# ---------------------------------------------------------------------------- commands
def cmd_plugins(args: argparse.Namespace) -> int:
    registry = _registry(args)
    records = [r.to_json() for r in registry.plugins]
    if args.json:
        print(json.dumps({"plugins": records}, indent=2))
        return 0
    if not records:
        print("no tcidm plugins installed")
        return 0
    rows = [
        (
            r["name"],
            r["distribution"] or "?",
            r["version"] or "?",
            "ERROR " + r["error"] if r["error"] else ", ".join(r["registered"]) or "-",
        )
        for r in records
    ]
    header = ("plugin", "distribution", "version", "registered")
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(3)]
    for row in [header, *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths)) + "  " + row[3])
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from tcidm_core.collision.check import check_for_report
    from tcidm_core.outdir import staged_output
    from tcidm_core.perception.pipeline import perception_settings
    from tcidm_core.perception.run import is_bundle, run_bundle
    from tcidm_core.tool_plan import ToolPlan

    source = Path(args.input)
    if not source.exists():
        raise MissingFileError(
            f"{source}: not found; expected a plan bundle folder (meta.json, video, depth0) or a "
            "tool_plan.json"
        )
    registry = _registry(args)
    embodiment = registry.create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )
    q0 = embodiment.check_q(parse_q0(args.q0), "--q0") if args.q0 is not None else None
    out = Path(args.out)
    with staged_output(out) as stage:
        from tcidm_core.perception.hands.pipeline import is_hand_bundle, run_hand_bundle

        if is_bundle(source) and is_hand_bundle(source):
            joint_plan, perception = run_hand_bundle(source, embodiment, stage)
            report = {**_ik_report(embodiment, joint_plan), **perception}
            report["collisions"] = check_for_report(embodiment, joint_plan)
        elif is_bundle(source):
            settings = perception_settings(embodiment.config.table("perception"))
            result, joint_plan, perception = run_bundle(
                source, registry, embodiment, stage, settings
            )
            report = {**_ik_report(embodiment, joint_plan), **perception}
        else:
            plan = ToolPlan.load(source)
            joint_plan = embodiment.solve(plan, q0=q0)
            plan.save(stage / "tool_plan.json")
            joint_plan.save(stage / "joint_plan.npz")
            report = _ik_report(embodiment, joint_plan)
            report["collisions"] = check_for_report(embodiment, joint_plan)
        if args.sim:
            from tcidm_core.sim.replay import replay

            sim = replay(embodiment, joint_plan, video_path=stage / "execution.mp4")
            report["sim"] = {**sim.summary(), "video": str(out / "execution.mp4")}
        _write_json(stage / "report.json", report)
    if "perception" in report:
        p = report["perception"]
        print(f"perception: {p['frames']} frames, {p['ms_per_frame']:.1f} ms/frame")
        for w in p["warnings"]:
            print(f"WARNING: {w}")
    _print_ik(report, out)
    return 0


def run_command(argv: list[str]) -> Any:
    """A `tcidm` command from its argv, errors raised (not printed): a batch job's runner."""
    args = build_parser().parse_args(argv)
    return args.func(args)


def cmd_batch(args: argparse.Namespace) -> int:
    from tcidm_core.batch import BatchJob, exit_code, find_bundles, run_batch

    out = Path(args.out)
    bundles = find_bundles(list(args.bundles))
    _registry(args).create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )
    jobs = [
        BatchJob(
            bundle=b,
            out=(out / b.name).resolve(),
            embodiment=args.embodiment,
            config=Path(args.config).resolve() if args.config else None,
            overrides=tuple(args.set or ()),
            strict=bool(args.strict),
        )
        for b in bundles
    ]
    rows, table = run_batch(
        jobs,
        out.resolve(),
        run_command,
        workers=args.workers,
        address=args.address,
        serial=args.serial,
    )
    print(table)
    return exit_code(rows)


def _ik_report(embodiment: Any, jp: Any) -> dict[str, Any]:
    from tcidm_core.ik.retime import timing_summary

    bad = jp.unreachable_waypoints
    return {
        "embodiment": embodiment.name,
        "waypoints": jp.n_waypoints,
        "ik_pos_err_mm": {
            "mean": float(jp.ik_pos_err_m.mean() * 1e3),
            "max": float(jp.ik_pos_err_m.max() * 1e3),
        },
        "ik_rot_err_deg": {
            "mean": float(np.rad2deg(jp.ik_rot_err_rad.mean())),
            "max": float(np.rad2deg(jp.ik_rot_err_rad.max())),
        },
        "unreachable_waypoints": [
            {
                "index": int(k),
                "time_s": float(jp.times[k]),
                "tool_plan_time_s": float(jp.tool_plan_times[k]),
                "pos_err_m": float(jp.ik_pos_err_m[k]),
                "rot_err_rad": float(jp.ik_rot_err_rad[k]),
            }
            for k in bad
        ],
        "timing": timing_summary(jp.q, jp.tool_plan_times, jp.times, embodiment.limits),
    }


def _print_ik(report: dict[str, Any], out: Path) -> None:
    bad = report["unreachable_waypoints"]
    print(
        f"{report['embodiment']}: {report['waypoints']} waypoints, IK error max "
        f"{report['ik_pos_err_mm']['max']:.3f} mm / {report['ik_rot_err_deg']['max']:.3f} deg"
    )
    if bad:
        print(f"WARNING: {len(bad)} unreachable waypoint(s):")
        for b in bad[:20]:
            print(
                f"  waypoint {b['index']} (t={b['time_s']:.3f} s): "
                f"{b['pos_err_m'] * 1e3:.1f} mm / {np.rad2deg(b['rot_err_rad']):.2f} deg"
            )
        if len(bad) > 20:
            print(f"  ... and {len(bad) - 20} more (see report.json)")
    _print_collisions(report.get("collisions"))
    print(_timing_line(report["timing"]))
    print(f"outputs written to {out}")


def _print_collisions(collisions: dict[str, Any] | None, indent: str = "") -> None:
    if collisions is None:
        return
    hits = collisions["colliding_waypoints"]
    if not hits:
        print(
            f"{indent}collisions: none in {collisions['checked_waypoints']} waypoints "
            f"(scene: {collisions['scene']['source']}; {collisions['ms']:.0f} ms)"
        )
        return
    print(f"{indent}WARNING: {len(hits)} colliding waypoint(s):")
    for hit in hits[:10]:
        pairs = ", ".join(" / ".join(p) for p in hit["pairs"][:3])
        print(
            f"{indent}  waypoint {hit['index']} (t={hit['time_s']:.3f} s): {pairs} "
            f"({hit['penetration_m'] * 1e3:.1f} mm)"
        )
    if len(hits) > 10:
        print(f"{indent}  ... and {len(hits) - 10} more (see report.json)")


def _timing_line(timing: dict[str, Any]) -> str:
    """One line: the plan's duration before and after retiming, and the acceleration excess."""
    d = timing["duration_s"]
    acc = (timing["planned"].get("acceleration"), timing["retimed"].get("acceleration"))
    over = ""
    if acc[0] and acc[1]:
        over = (
            f"; waypoints over the acceleration limit {acc[0]['fraction_over']:.0%} "
            f"(up to {acc[0]['max_ratio']:.1f}x) -> {acc[1]['fraction_over']:.0%}"
        )
    return (
        f"timing: {d['planned']:.2f} s planned -> {d['retimed']:.2f} s within the joint limits, "
        f"{timing.get('stretched_segments', 0)} segment(s) slowed{over}"
    )


def cmd_replay(args: argparse.Namespace) -> int:
    from tcidm_core.joint_plan import JointPlan
    from tcidm_core.sim.replay import replay

    joint_plan = JointPlan.load(Path(args.input))
    embodiment = _embodiment(args)
    embodiment.check_joint_plan(joint_plan)
    video = Path(args.video) if args.video else None
    result = replay(embodiment, joint_plan, video_path=video)
    summary = result.summary()
    print(json.dumps(summary, indent=2))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        _write_json(Path(args.out), summary)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from tcidm_core.export import check_format, check_out, export_plan
    from tcidm_core.ik.stream import check_rate
    from tcidm_core.joint_plan import JointPlan

    out = check_out(Path(args.out))
    fmt = check_format(args.format, out)
    rate = check_rate(args.rate)
    joint_plan = JointPlan.load(Path(args.input))
    embodiment = _embodiment(args)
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
    print(_stream_line(result.stream.summary(), result.ratios))
    print(f"  written to {result.path}")
    return 0


def _stream_line(s: dict[str, Any], ratios: dict[str, float]) -> str:
    """Two lines: samples, duration against the plan's, worst rate / limit, the deviation."""
    worst = ", ".join(f"{k} {v:.3f}" for k, v in ratios.items())
    return (
        f"  stream {s['samples']} samples, {s['duration_s']:.3f} s (plan "
        f"{s['plan_duration_s']:.3f} s, x{s['stretch']:.3f}); worst rate / limit: {worst}; "
        f"jerk limit {s['jerk']}\n"
        f"  path   through every waypoint; largest deviation from the piecewise-linear plan "
        f"{s['deviation_rad'] * 1e3:.2f} mrad ({s['deviation_joint']} at "
        f"{s['deviation_time_s']:.3f} s); {s['scaled_waypoints']} waypoint(s) slowed, "
        f"{s['stopped_waypoints']} stopped at; {s['ms']:.0f} ms"
    )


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
    options = ExecutorOptions(
        rate_hz=rate, interpolation=args.interpolation, tracking_tol_m=args.tracking_mm * 1e-3
    )
    joint_plan = JointPlan.load(Path(args.input))
    registry = _registry(args)
    entry = registry.executor(args.executor)
    embodiment = registry.create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )
    joint_plan.require_joints(embodiment.joint_names)
    executor = entry.factory(embodiment, options)
    if not isinstance(executor, Executor):
        raise PluginLoadError(f"executor {args.executor!r}: its factory returned {executor!r}")
    print(
        f"tcidm dry-run: {args.input} on {embodiment.name}, executor {executor.name} at "
        f"{rate:g} Hz ({args.interpolation} commands)"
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
        print(_stream_line(metrics["commands"], metrics["limit_ratios"]))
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
        }
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        _write_json(Path(args.json), report)
    verdict = "accepted" if not refusals else f"{len(refusals)} refusal(s)"
    print(f"  result {verdict}: {'exit 0' if not refusals else 'exit 1'}")
    return 0 if not refusals else 1


def cmd_demo(args: argparse.Namespace) -> int:
    from tcidm_core.collision.check import check_for_report
    from tcidm_core.demos.pick_place import PickPlaceTask, run_pick_place
    from tcidm_core.demos.pick_place_video import run_pick_place_from_video
    from tcidm_core.outdir import staged_output

    registry = _registry(args)
    if args.task == "xylophone":
        from tcidm_core.demos.xylophone_cli import DEFAULT_EMBODIMENT as XYLO_EMBODIMENT
        from tcidm_core.demos.xylophone_cli import cmd_xylophone

        name = XYLO_EMBODIMENT if args.embodiment == DEFAULT_EMBODIMENT else args.embodiment
        return cmd_xylophone(args, registry, name)
    embodiment = registry.create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )
    out = Path(args.out)
    with staged_output(out) as stage:
        video = None if args.no_video else stage / "execution.mp4"
        perception: dict[str, Any] = {}
        if args.scripted:
            outcome = run_pick_place(embodiment, PickPlaceTask(), video_path=video)
            outcome.tool_plan.save(stage / "tool_plan.json")
            outcome.joint_plan.save(stage / "joint_plan.npz")
            perception["collisions"] = check_for_report(embodiment, outcome.joint_plan)
        else:
            width, height = parse_size(args.size)
            outcome, perception = run_pick_place_from_video(
                embodiment,
                registry,
                stage,
                seed=args.seed,
                width=width,
                height=height,
                video=not args.no_video,
            )
        report = outcome.report()
        report["embodiment"] = embodiment.name
        report["ik_backend"] = embodiment.config.ik.backend
        report["source"] = "scripted ToolPlan" if args.scripted else "perceived from the plan video"
        if "perception" in perception:
            report["perception"] = perception["perception"]
        report["collisions"] = perception.get("collisions")
        if video is not None:
            report["sim"]["video"] = str(out / "execution.mp4")
        _write_json(stage / "report.json", report)
    sim = report["sim"]
    print(f"tcidm demo: pick-and-place on {embodiment.name} (IK: {embodiment.config.ik.backend})")
    if "perception" in perception:
        p = perception["perception"]
        print(
            f"  video  rendered plan bundle (seed {args.seed}) -> perception "
            f"{p['ms_per_frame']:.1f} ms/frame, {p['frames']} frames"
        )
        for tool, head in p.get("effector_heads", {}).items():
            what = " + ".join(str(head[k]) for k in ("source", "encoder") if k in head)
            print(f"  state  {tool}: aperture from the {what} head")
    print(
        f"  IK     {report['ik']['waypoints']} waypoints, max error "
        f"{report['ik']['pos_err_mm_max']:.3f} mm / {report['ik']['rot_err_deg_max']:.3f} deg, "
        f"unreachable: {len(report['ik']['unreachable'])}"
    )
    print(f"  {_timing_line(report['timing'])}")
    print(
        f"  sim    TCP tracking mean {sim['tracking_pos_err_mm']['mean']:.2f} mm "
        f"(max {sim['tracking_pos_err_mm']['max']:.2f}), real-time factor "
        f"{sim['realtime_factor']:.1f}"
    )
    _print_collisions(report["collisions"], indent="  ")
    print(
        f"  cube   lifted {report['cube_lift_m'] * 100:.1f} cm, final distance to target "
        f"{report['cube_final_error_m'] * 100:.2f} cm (needs <= 2 cm)"
    )
    print(f"  result {'SUCCESS' if outcome.success else 'FAILURE'}; outputs in {out.resolve()}")
    return 0 if outcome.success else 1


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
    embodiment = _embodiment(args)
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


def cmd_train(args: argparse.Namespace) -> int:
    if args.what == "retargeter":
        from tcidm_core.hands.commands import cmd_train as train

        return train(args, _registry(args))
    from tcidm_core.heads.train_cli import train_gripper_head

    return train_gripper_head(args, _embodiment(args))


def cmd_hand_demo(args: argparse.Namespace) -> int:
    from tcidm_core.hands.commands import cmd_hand_demo as hand_demo

    return hand_demo(args, _registry(args))


def cmd_bench(args: argparse.Namespace) -> int:
    from tcidm_core.bench import run_bench

    print(run_bench(args.what, _registry(args), args))
    return 0


# ---------------------------------------------------------------------------- parser
def _add_embodiment_args(p: argparse.ArgumentParser, default: str | None = None) -> None:
    p.add_argument("--embodiment", required=default is None, default=default, help="robot name")
    p.add_argument("--config", help="embodiment TOML (default: the plugin's own)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key")


def _add_collision_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--fail-on-collision",
        action="store_true",
        help="a colliding waypoint is an error, exit code 2 (= --set collision.fail=true)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tcidm", description=__doc__)
    parser.add_argument("--version", action="version", version=f"tcidm {__version__}")
    parser.add_argument(
        "--strict",
        action="store_true",
        help="fail if any plugin fails to load (or set TCIDM_STRICT_PLUGINS=1)",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plugins", help="list installed plugins and what they register")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_plugins)

    p = sub.add_parser(
        "run", help="plan bundle (or tool_plan.json) -> ToolPlan -> JointPlan for an embodiment"
    )
    p.add_argument(
        "input", help="a plan bundle folder (meta.json, video, depth0), or tool_plan.json"
    )
    _add_embodiment_args(p)
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--q0", help="measured joint state at frame 0, a JSON list (rad)")
    p.add_argument("--sim", action="store_true", help="also replay in MuJoCo (execution.mp4)")
    _add_collision_flag(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "batch", help="`tcidm run` on many plan bundles as parallel Ray tasks (DIR/<bundle>/)"
    )
    p.add_argument("bundles", nargs="*", help="plan bundle folders, or folders of bundles")
    _add_embodiment_args(p)
    p.add_argument("--out", required=True, help="output folder: DIR/<bundle name>/, batch.json")
    p.add_argument("--workers", type=int, help="tasks at once (default: every CPU)")
    p.add_argument("--address", help="join this Ray cluster (default: start a local Ray)")
    p.add_argument("--serial", action="store_true", help="run in this process, without Ray")
    _add_collision_flag(p)
    p.set_defaults(func=cmd_batch)

    p = sub.add_parser("replay", help="execute a JointPlan in MuJoCo and report tracking")
    p.add_argument("input", help="joint_plan.npz, or a folder holding one")
    _add_embodiment_args(p)
    p.add_argument("--video", help="write the replay to this MP4")
    p.add_argument("--out", help="write the metrics to this JSON file")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser(
        "export", help="stream a JointPlan at a controller's rate within its limits: ROS 2 / CSV"
    )
    p.add_argument("input", help="joint_plan.npz, or a folder holding one")
    _add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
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
    _add_embodiment_args(p)
    p.add_argument("--executor", default="mujoco", help="a registered executor (default mujoco)")
    p.add_argument("--rate", default="1000", help="the controller's rate (Hz, default 1000)")
    p.add_argument(
        "--interpolation",
        default="ruckig",
        help="ruckig (jerk-limited, within the limits) or linear (straight lines, naive)",
    )
    p.add_argument("--tracking-mm", type=float, default=10.0, help="TCP tracking error bound (mm)")
    p.add_argument("--json", help="also write the refusals and metrics to this JSON file")
    p.set_defaults(func=cmd_dry_run)

    p = sub.add_parser("demo", help="the main job: pick-and-place, IK, MuJoCo replay, check")
    p.add_argument(
        "task",
        nargs="?",
        default="pick_place",
        choices=["pick_place", "xylophone"],
        help="xylophone: dual UR5 mallets (embodiment default ur5_dual_mallets)",
    )
    _add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
    p.add_argument("--melody", help="xylophone: a melody file to play (default: the yellow bar)")
    p.add_argument("--plan-embodiment", help="xylophone: robot shown in the plan video")
    p.add_argument("--out", default="tcidm_out/demo", help="output folder")
    p.add_argument("--no-video", action="store_true", help="skip execution.mp4")
    p.add_argument("--scripted", action="store_true", help="skip the video: scripted ToolPlan")
    p.add_argument("--seed", type=int, default=0, help="scene of the rendered plan video")
    p.add_argument("--size", default="640x480", help="plan video size WxH")
    _add_collision_flag(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "render", help="render a plan bundle (video, depth, meta.json, ground truth) from sim"
    )
    _add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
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

    p = sub.add_parser("train", help="train a learned head on rendered bundles")
    train = p.add_subparsers(dest="what", required=True)
    p = train.add_parser("gripper-head", help="aperture head: aligned tool crops -> MLP")
    _add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
    p.add_argument(
        "--bundles", nargs="+", required=True, help="bundle folders, or folders of bundles"
    )
    p.add_argument("--encoder", choices=["hog", "dinov3"], default="hog", help="frozen encoder")
    p.add_argument("--checkpoint", default="", help="dinov3: local checkpoint folder")
    p.add_argument("--out", default="tcidm_out/gripper_head.safetensors", help="weights file")
    p.add_argument("--plot", default="tcidm_out/gripper_head_loss.png", help="loss curve PNG")
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--val-fraction", type=float, default=0.2, help="share of held-out scenes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--members",
        type=int,
        default=3,
        help="MLPs in the head, member k trained from seed + k (crop perturbations, split, init); "
        "the head predicts their mean",
    )
    p.set_defaults(func=cmd_train)
    from tcidm_core.hands.commands import add_train_parser

    add_train_parser(train)
    train.choices["retargeter"].set_defaults(func=cmd_train)

    p = sub.add_parser("bench", help="benchmarks that print a table")
    p.add_argument(
        "what",
        choices=[
            "ik",
            "perception",
            "pick-place",
            "gripper-head",
            "retarget",
            "parallel",
            "metaworld",
        ],
        help="ik: mink vs placo waypoint rate + sim RTF; perception: TCP accuracy on renders; "
        "pick-place: success over held-out scenes per aperture head; gripper-head: aperture "
        "accuracy and rate only; retarget: learned vs optimisation hand retargeters; parallel: "
        "episodes per minute on Ray with 1 vs 2 workers; metaworld: Meta-World success of the "
        "expert, oracle replay and tcidm from video",
    )
    _add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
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
        help="pick-place, gripper-head: how many (default 10); perception --suite randomized: "
        "scenes per condition (default 6)",
    )
    p.add_argument(
        "--first-seed",
        type=int,
        help="pick-place, gripper-head, parallel: seed of the first scene (default 1000; >= 1000: "
        "held out from training); randomized suites: default drawn from the clock",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="randomized suites: scenes run at once (default: all cores); metaworld: process "
        "pool size (default 1: serial)",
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
    p.add_argument("--tasks", default="mt10", help="metaworld: mt10 | mt50 | a level | NAMES")
    p.add_argument("--seeds", default="0", help="metaworld: N, N,M,... or N-M")
    p.add_argument("--cameras", default="corner", help="metaworld: comma-separated cameras")
    p.add_argument("--depth", default="f0", choices=["f0", "rel"], help="metaworld: bundle depth")
    p.add_argument(
        "--methods",
        default="expert,oracle,tcidm,paper",
        help="metaworld: which of expert, oracle, tcidm, paper, franka_oracle (the oracle on the Franka + 2F-85, Sawyer removed), franka_tcidm (oracle alone films nothing)",
    )
    p.add_argument("--out", help="metaworld: output folder (default tcidm_out/bench_metaworld)")
    p.set_defaults(func=cmd_bench)

    from tcidm_core.hands.commands import add_hand_demo_parser

    add_hand_demo_parser(sub)
    sub.choices["hand-demo"].set_defaults(func=cmd_hand_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "fail_on_collision", False):
        args.set = [*(args.set or []), "collision.fail=true"]
    try:
        return int(args.func(args))
    except TcidmError as exc:
        print(f"tcidm: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(
            f"tcidm: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(), file=sys.stderr
        )
        return 2
    except KeyboardInterrupt:
        print("tcidm: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # MuJoCo's engine errors anywhere (compiles map to ModelError)
        mujoco = sys.modules.get("mujoco")
        if mujoco is None or not isinstance(exc, mujoco.FatalError):
            raise
        from tcidm_core.mujoco_errors import one_line

        print(f"tcidm: error: MuJoCo: {one_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
