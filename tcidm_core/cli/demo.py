"""`tcidm demo`: the main job, pick-and-place (or the xylophone) from a rendered plan video."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tcidm_core.cli.common import (
    DEFAULT_EMBODIMENT,
    add_collision_flag,
    add_embodiment_args,
    registry_of,
    write_json,
)
from tcidm_core.cli.report import print_collisions, timing_line
from tcidm_core.cli_args import parse_size


def cmd_demo(args: argparse.Namespace) -> int:
    from tcidm_core.collision.check import check_for_report
    from tcidm_core.demos.pick_place import PickPlaceTask, run_pick_place
    from tcidm_core.demos.pick_place_video import run_pick_place_from_video
    from tcidm_core.outdir import staged_output

    registry = registry_of(args)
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
        write_json(stage / "report.json", report)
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
    print(f"  {timing_line(report['timing'])}")
    print(
        f"  sim    TCP tracking mean {sim['tracking_pos_err_mm']['mean']:.2f} mm "
        f"(max {sim['tracking_pos_err_mm']['max']:.2f}), real-time factor "
        f"{sim['realtime_factor']:.1f}"
    )
    print_collisions(report["collisions"], indent="  ")
    print(
        f"  cube   lifted {report['cube_lift_m'] * 100:.1f} cm, final distance to target "
        f"{report['cube_final_error_m'] * 100:.2f} cm (needs <= 2 cm)"
    )
    print(f"  result {'SUCCESS' if outcome.success else 'FAILURE'}; outputs in {out.resolve()}")
    return 0 if outcome.success else 1


def add_parsers(sub: Any) -> None:
    p = sub.add_parser("demo", help="the main job: pick-and-place, IK, MuJoCo replay, check")
    p.add_argument(
        "task",
        nargs="?",
        default="pick_place",
        choices=["pick_place", "xylophone"],
        help="xylophone: dual UR5 mallets (embodiment default ur5_dual_mallets)",
    )
    add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
    p.add_argument("--melody", help="xylophone: a melody file to play (default: the yellow bar)")
    p.add_argument("--plan-embodiment", help="xylophone: robot shown in the plan video")
    p.add_argument("--out", default="tcidm_out/demo", help="output folder")
    p.add_argument("--no-video", action="store_true", help="skip execution.mp4")
    p.add_argument("--scripted", action="store_true", help="skip the video: scripted ToolPlan")
    p.add_argument("--seed", type=int, default=0, help="scene of the rendered plan video")
    p.add_argument("--size", default="640x480", help="plan video size WxH")
    add_collision_flag(p)
    p.set_defaults(func=cmd_demo)
