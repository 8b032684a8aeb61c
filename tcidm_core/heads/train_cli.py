"""`tcidm train gripper-head`: fit the learned aperture head on rendered bundles."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tqdm import tqdm

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.heads.crop import CropGeometry
from tcidm_core.heads.dataset import bundle_samples
from tcidm_core.heads.encoders import create_encoder
from tcidm_core.heads.gripper_head import HeadInfo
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
    start = time.perf_counter()
    samples = bundle_samples(bundles, stroke, geometry, seed=args.seed)
    info = HeadInfo(
        args.encoder,
        stroke,
        settings.hidden,
        geometry,
        trained_on=json.dumps([b.name for b in bundles]),
    )
    with tqdm(total=settings.epochs, desc="train gripper-head", unit="epoch", disable=None) as bar:

        def progress(epoch: int, train: float, val: float) -> None:
            bar.set_postfix(
                train_mm=f"{train * stroke * 1e3:.2f}", val_mm=f"{val * stroke * 1e3:.2f}"
            )
            bar.update(1)

        result = fit_head(samples, encoder, info, settings, progress)
    out = result.head.save(Path(args.out))
    plot = plot_losses(result, Path(args.plot), stroke)
    print(
        f"tcidm train gripper-head: {samples.crops.shape[0]} crops from {len(bundles)} scenes "
        f"({len(result.train_scenes)} train, {len(result.val_scenes)} validation) in "
        f"{time.perf_counter() - start:.1f} s"
    )
    print(f"  validation scenes: {', '.join(result.val_scenes)}")
    print(
        f"  validation MAE {result.val_mae * stroke * 1e3:.2f} mm (epoch {result.best_epoch + 1}"
        f" of {settings.epochs}); weights {out} ({out.stat().st_size / 1e3:.0f} kB); curve {plot}"
    )
    return 0
