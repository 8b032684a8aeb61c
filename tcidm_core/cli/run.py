"""`tcidm run` (plan bundle or ToolPlan -> JointPlan) and `tcidm batch` (run on many bundles)."""

from __future__ import annotations

import argparse
import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tcidm_core.cli.common import (
    add_collision_flag,
    add_embodiment_args,
    registry_of,
    write_json,
)
from tcidm_core.cli.report import ik_report, print_ik
from tcidm_core.cli_args import parse_q0
from tcidm_core.errors import MissingFileError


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
    registry = registry_of(args)
    embodiment = registry.create(
        args.embodiment, Path(args.config) if args.config else None, list(args.set or [])
    )
    q0 = embodiment.check_q(parse_q0(args.q0), "--q0") if args.q0 is not None else None
    out = Path(args.out)
    with staged_output(out) as stage:
        from tcidm_core.perception.hands.pipeline import is_hand_bundle, run_hand_bundle

        if is_bundle(source) and is_hand_bundle(source):
            joint_plan, perception = run_hand_bundle(source, embodiment, stage, args.keypoints)
            report = {**ik_report(embodiment, joint_plan), **perception}
            report["collisions"] = check_for_report(embodiment, joint_plan)
        elif is_bundle(source):
            settings = perception_settings(embodiment.config.table("perception"))
            result, joint_plan, perception = run_bundle(
                source, registry, embodiment, stage, settings
            )
            report = {**ik_report(embodiment, joint_plan), **perception}
        else:
            plan = ToolPlan.load(source)
            joint_plan = embodiment.solve(plan, q0=q0)
            plan.save(stage / "tool_plan.json")
            joint_plan.save(stage / "joint_plan.npz")
            report = ik_report(embodiment, joint_plan)
            report["collisions"] = check_for_report(embodiment, joint_plan)
        if args.sim:
            from tcidm_core.sim.replay import replay

            sim = replay(embodiment, joint_plan, video_path=stage / "execution.mp4")
            report["sim"] = {**sim.summary(), "video": str(out / "execution.mp4")}
        write_json(stage / "report.json", report)
    if "perception" in report:
        p = report["perception"]
        print(f"perception: {p['frames']} frames, {p['ms_per_frame']:.1f} ms/frame")
        for w in p["warnings"]:
            print(f"WARNING: {w}")
    print_ik(report, out)
    return 0


def cmd_batch(args: argparse.Namespace, runner: Callable[[list[str]], Any]) -> int:
    """`runner` runs one `tcidm` command line, errors raised (`tcidm_core.cli.run_command`)."""
    from tcidm_core.batch import BatchJob, exit_code, find_bundles, run_batch

    out = Path(args.out)
    bundles = find_bundles(list(args.bundles))
    registry_of(args).create(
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
        runner,
        workers=args.workers,
        address=args.address,
        serial=args.serial,
    )
    print(table)
    return exit_code(rows)


def add_parsers(sub: Any, runner: Callable[[list[str]], Any]) -> None:
    """`run`, then `batch`, whose jobs run their command lines with `runner`."""
    p = sub.add_parser(
        "run", help="plan bundle (or tool_plan.json) -> ToolPlan -> JointPlan for an embodiment"
    )
    p.add_argument(
        "input", help="a plan bundle folder (meta.json, video, depth0), or tool_plan.json"
    )
    add_embodiment_args(p)
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--q0", help="measured joint state at frame 0, a JSON list (rad)")
    p.add_argument("--sim", action="store_true", help="also replay in MuJoCo (execution.mp4)")
    p.add_argument(
        "--keypoints", choices=["mediapipe", "oracle"], default="mediapipe",
        help="human-hand bundles: MediaPipe keypoints, or oracle (a render's ground truth)",
    )  # fmt: skip
    add_collision_flag(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "batch", help="`tcidm run` on many plan bundles as parallel Ray tasks (DIR/<bundle>/)"
    )
    p.add_argument("bundles", nargs="*", help="plan bundle folders, or folders of bundles")
    add_embodiment_args(p)
    p.add_argument("--out", required=True, help="output folder: DIR/<bundle name>/, batch.json")
    p.add_argument("--workers", type=int, help="tasks at once (default: every CPU)")
    p.add_argument("--address", help="join this Ray cluster (default: start a local Ray)")
    p.add_argument("--serial", action="store_true", help="run in this process, without Ray")
    add_collision_flag(p)
    p.set_defaults(func=functools.partial(cmd_batch, runner=runner))
