"""`tcidm train gripper-head` (the learned aperture head) and `tcidm train retargeter`."""

from __future__ import annotations

import argparse
from typing import Any

from tcidm_core.cli.common import (
    DEFAULT_EMBODIMENT,
    add_embodiment_args,
    embodiment_of,
    registry_of,
)


def cmd_train(args: argparse.Namespace) -> int:
    if args.what == "retargeter":
        from tcidm_core.hands.commands import cmd_train as train

        return train(args, registry_of(args))
    from tcidm_core.heads.train_cli import train_gripper_head

    return train_gripper_head(args, embodiment_of(args))


def add_parsers(sub: Any) -> None:
    p = sub.add_parser("train", help="train a learned head on rendered bundles")
    train = p.add_subparsers(dest="what", required=True)
    p = train.add_parser("gripper-head", help="aperture head: aligned tool crops -> MLP")
    add_embodiment_args(p, default=DEFAULT_EMBODIMENT)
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
