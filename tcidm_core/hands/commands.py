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
        f"tcidm train retargeter: {emb.hand.name}, {settings.poses} poses labelled in "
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
