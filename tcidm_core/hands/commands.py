"""`tcidm train retargeter` and `tcidm bench retarget`: the hand subcommands' logic."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tcidm_core.errors import ConfigError
from tcidm_core.registry import Registry

HAND_OVERRIDES = ["mount.base=float", "effector.retargeter=optimisation"]


def hand_names(registry: Registry) -> list[str]:
    """Embodiments whose default config has the effector head `hand`."""
    from tcidm_core.config import load_config

    return sorted(
        n
        for n, e in registry.embodiments.items()
        if load_config(e.config_path).effector_head == "hand"
    )


def hand_embodiment(registry: Registry, name: str) -> Any:
    """The floating variant of hand plugin `name` (its `hand` and shipped `weights`)."""
    hands = hand_names(registry)
    if name not in hands:
        raise ConfigError(f"--hand {name!r} is not a dexterous-hand embodiment; valid: {hands}")
    return registry.create(name, overrides=HAND_OVERRIDES)


def cmd_train(args: argparse.Namespace, registry: Registry) -> int:
    from tcidm_core.hands.train import TrainSettings, train

    emb = hand_embodiment(registry, args.hand)
    settings = TrainSettings(poses=args.poses, epochs=args.epochs, seed=args.seed)
    out = Path(args.out) if args.out else emb.weights
    result = train(emb.hand, out, settings, progress=True)
    print(
        f"tcidm train retargeter: {emb.hand.name}, {settings.poses} poses"
        f"{' and as many perturbed' if settings.perturbed else ''} labelled in "
        f"{result.label_s:.1f} s, fitted in {result.fit_s:.1f} s; final MSE train "
        f"{result.train_loss[-1]:.2e}, validation {result.val_loss[-1]:.2e}"
    )
    print(f"  weights {result.weights} ({result.weights.stat().st_size / 1024:.0f} KiB)")
    print(f"  loss curve {result.loss_png}")
    return 0


def add_train_parser(train: Any) -> None:
    """`tcidm train retargeter`, added to the `train` command's sub-commands."""
    p = train.add_parser("retargeter", help="hand keypoints -> one hand's 6 actuator commands")
    p.add_argument("--hand", required=True, help="hand plugin, e.g. inspire_rh56, brainco_revo2")
    p.add_argument("--poses", type=int, default=12000, help="training poses (labelled by mink)")
    p.add_argument("--epochs", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="weights file (default: the plugin's shipped weights)")


def cmd_hand_demo(args: argparse.Namespace, registry: Registry) -> int:
    from tcidm_core.cli_args import parse_size
    from tcidm_core.collision.lines import collision_lines
    from tcidm_core.demos.hand_tasks import run_hand_task
    from tcidm_core.outdir import staged_output

    embodiment = registry.create(args.embodiment, overrides=list(args.set or []))
    width, height = parse_size(args.size)
    with staged_output(Path(args.out)) as stage:  # `collision.fail` on a collision: nothing
        report = run_hand_task(
            embodiment, args.task, stage, width, height, args.keypoints, not args.no_video,
            args.seed,
        )  # fmt: skip
    p = report["perception"]
    print(
        f"tcidm hand-demo: {args.task} on {embodiment.name} ({width}x{height} human-hand video, "
        f"scene seed {args.seed})"
    )
    print(
        f"  perception  wrist {p['frames']} frames, {p['track_ms_per_frame']:.1f} ms/frame, "
        f"error mean {report['wrist_err_mm']['mean']:.0f} mm; keypoints: "
        + (
            "ORACLE (the render's ground truth)"
            if p["keypoint_source"] == "oracle"
            else "MediaPipe"
        )
        + (f" ({p['keypoint_err_mm']:.1f} mm)" if p["keypoint_err_mm"] is not None else "")
    )
    print(
        f"  robot       IK unreachable {report['ik_unreachable']} waypoints, TCP tracking "
        f"{report['tracking_err_mm_mean']:.1f} mm mean"
    )
    for line in collision_lines(report["collisions"], indent="  "):
        print(line)
    print(
        f"  result      object moved {report['object_moved_m'] * 100:.1f} cm (needs >= "
        f"{report['object_needed_m'] * 100:.0f} cm): {'SUCCESS' if report['success'] else 'FAILURE'}"
    )
    print(f"  outputs in {Path(args.out).resolve()}")
    return 0 if report["success"] else 1


def add_hand_demo_parser(sub: Any) -> None:
    p = sub.add_parser(
        "hand-demo", help="human-hand video -> wrist + keypoints -> robot hand in sim (ball, cloth)"
    )
    p.add_argument("--task", choices=["ball", "cloth"], default="ball")
    p.add_argument("--embodiment", default="inspire_rh56", help="a dexterous-hand embodiment")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config key")
    p.add_argument("--size", default="640x480", help="plan video size WxH")
    p.add_argument(
        "--keypoints", choices=["mediapipe", "oracle"], default="mediapipe",
        help="MediaPipe keypoints (installed by ./run), or oracle: the render's ground truth",
    )  # fmt: skip
    p.add_argument(
        "--seed", type=int, default=0, help="scene seed: skin tone, colours, lights, camera"
    )
    p.add_argument("--out", default="tcidm_out/hand_demo")
    p.add_argument("--no-video", action="store_true", help="skip execution.mp4")
