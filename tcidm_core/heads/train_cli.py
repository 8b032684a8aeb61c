"""`tcidm train gripper-head`: fit the learned aperture head on rendered bundles."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from tqdm import tqdm

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.heads.crop import CropGeometry
from tcidm_core.heads.dataset import bundle_samples
from tcidm_core.heads.encoders import create_encoder
from tcidm_core.heads.gripper_head import GripperHead, HeadInfo
from tcidm_core.heads.train import TrainSettings, fit_head, plot_losses
from tcidm_core.render.ground_truth import FILENAME


def find_bundles(paths: list[str]) -> list[Path]:
    """Bundle folders: each path is a bundle, or a folder whose sub-folders are bundles."""
    found: list[Path] = []
    for p in map(Path, paths):
        if (p / FILENAME).is_file():
            found.append(p)
        elif p.is_dir():
            found += sorted(d for d in p.iterdir() if (d / FILENAME).is_file())
        else:
            raise ConfigError(f"--bundles {p}: not a folder")
    if len(found) < 2:
        raise ConfigError(
            f"--bundles: found {len(found)} rendered bundle(s) with {FILENAME}; need >= 2 "
            "(render them with `tcidm render --seed N --out DIR`)"
        )
    return found


def train_gripper_head(args: argparse.Namespace, embodiment: Embodiment) -> int:
    tools = [t for t in embodiment.config.tools if embodiment.gripper_stroke_m(t) is not None]
    if not tools:
        raise ConfigError(f"{embodiment.name} has no gripper tool to train a head for")
    stroke = float(embodiment.gripper_stroke_m(tools[0]) or 0.0)
    bundles = find_bundles(args.bundles)
    geometry = CropGeometry()
    encoder = create_encoder(args.encoder, geometry.size_px, {"checkpoint": args.checkpoint})
    settings = TrainSettings(
        epochs=args.epochs, seed=args.seed, val_fraction=args.val_fraction, hidden=(128, 64)
    )
    if args.members < 1:
        raise ConfigError(f"--members {args.members}: expected an integer >= 1")
    start = time.perf_counter()
    info = HeadInfo(
        args.encoder,
        stroke,
        settings.hidden,
        geometry,
        trained_on=json.dumps([b.name for b in bundles]),
    )
    results = []
    total = settings.epochs * args.members
    with tqdm(total=total, desc="train gripper-head", unit="epoch", disable=None) as bar:

        def progress(epoch: int, train: float, val: float) -> None:
            bar.set_postfix(
                train_mm=f"{train * stroke * 1e3:.2f}", val_mm=f"{val * stroke * 1e3:.2f}"
            )
            bar.update(1)

        for k in range(args.members):  # member k: its own crop perturbations, split and init
            samples = bundle_samples(bundles, stroke, geometry, seed=args.seed + k)
            member = dataclasses.replace(settings, seed=args.seed + k)
            results.append(fit_head(samples, encoder, info, member, progress))
            del samples
    head = GripperHead(info, [r.head.mlps[0] for r in results], encoder)
    out = head.save(Path(args.out))
    plot = plot_losses(results, Path(args.plot), stroke)
    print(
        f"tcidm train gripper-head: {args.members} member(s) on {len(bundles)} scenes in "
        f"{time.perf_counter() - start:.1f} s; weights {out} ({out.stat().st_size / 1e3:.0f} kB); "
        f"curve {plot}"
    )
    for k, r in enumerate(results):
        print(
            f"  member {k}: {len(r.train_scenes)} train, {len(r.val_scenes)} validation scenes "
            f"({', '.join(r.val_scenes)}); validation MAE {r.val_mae * stroke * 1e3:.2f} mm "
            f"(epoch {r.best_epoch + 1} of {settings.epochs})"
        )
    return 0
