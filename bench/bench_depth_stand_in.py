"""Measured statistics of the relative-depth stand-in's presets (`render/depth_conditions.py`).

    .venv/bin/python bench/bench_depth_stand_in.py                   # 640x480, seeds 300-302
    .venv/bin/python bench/bench_depth_stand_in.py --size 320x240 --seeds 300 301

Per preset, over rendered clips (their exact per-frame depth): the std (%) and correlation
length (px, lag where the autocorrelation falls to e^-1, mean of x and y) of the static and the
per-frame error fields against what was asked, the per-frame field's correlation between
consecutive frames, the flying-pixel and hole fractions, and the error that the best per-frame
affine refit (least squares against the true depth or disparity, away from silhouettes) leaves:
the part of the error a pipeline cannot remove by refitting scale and shift.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle
from tcidm_core.render.correlated_field import correlation_length_px
from tcidm_core.render.depth_conditions import DEPTH_CONDITIONS
from tcidm_core.render.relative_depth import RelativeDepth

FRAMES = 30


def _refit_spread(depth_m: np.ndarray, rel: np.ndarray, kind: str) -> float:
    """Std (%) of x' / x - 1, x' = (rel - d) / s with the least-squares s, d, on smooth valid
    pixels: the relative error of depth (or disparity) left after the best per-frame refit."""
    kernel = np.ones((7, 7), np.uint8)
    d = depth_m.astype(np.float64)
    keep = (d > 0) & (rel != 0) & (cv2.dilate(d, kernel) - cv2.erode(d, kernel) < 0.02 * d)
    x = d[keep] if kind == "depth" else 1.0 / d[keep]
    A = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, rel[keep].astype(np.float64), rcond=None)
    return 100.0 * float(np.std((rel[keep] - coef[1]) / coef[0] / x - 1.0))


def _corr_px(field: np.ndarray) -> float:
    return 0.5 * (correlation_length_px(field, 0) + correlation_length_px(field, 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    parser.add_argument("--seeds", type=int, nargs="+", default=[300, 301, 302])
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    franka = load_registry().create("franka_2f85")
    rows: dict[str, list[list[float]]] = {name: [] for name in DEPTH_CONDITIONS}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            options = RenderOptions(
                seed=seed,
                width=width,
                height=height,
                start_s=2.5,
                max_frames=FRAMES,
                gt_depth=True,
                gt_masks=False,
            )
            gt = GroundTruth.load(render_bundle(franka, Path(tmp) / str(seed), options))
            assert gt.depth is not None
            shape = gt.depth.shape[1:]
            for name, model in DEPTH_CONDITIONS.items():
                rd = RelativeDepth.draw(np.random.default_rng(seed), gt.n_frames, model)
                S = rd.static_field(shape) * model.static_error
                F = [rd.frame_field(k, shape) * model.frame_error for k in range(gt.n_frames)]
                rel = [rd.frame(k, gt.depth[k]) for k in range(gt.n_frames)]
                filled = np.where(gt.depth[0] > 0, gt.depth[0], model.sky_m).astype(np.float64)
                on = model.frame_error > 0
                lag1 = (
                    [np.corrcoef(a.ravel(), b.ravel())[0, 1] for a, b in zip(F, F[1:])]
                    if on
                    else []
                )
                rows[name].append(
                    [
                        100 * S.std(),
                        _corr_px(S) if model.static_error > 0 else np.nan,
                        100 * np.mean([f.std() for f in F]),
                        np.mean([_corr_px(f) for f in F[::10]]) if on else np.nan,
                        float(np.mean(lag1)) if on else np.nan,
                        100 * float(rd.flying_mask(filled).mean()) if model.flying_px else 0.0,
                        100 * float(np.mean([(r == 0).mean() for r in rel])),
                        float(
                            np.mean(
                                [
                                    _refit_spread(gt.depth[k], rel[k], model.kind)
                                    for k in range(gt.n_frames)
                                ]
                            )
                        ),
                    ]
                )
    print(f"depth stand-in, {width}x{height}, seeds {args.seeds}, {FRAMES} frames each")
    head = (
        "| preset | kind | static std % (asked) | static corr px (asked) | frame std % (asked) "
        "| frame corr px (asked) | frame lag-1 corr (rho) | flying px % | holes % (asked) "
        "| after per-frame refit % |"
    )
    print(head)
    print("|" + "---|" * 10)
    for name, values in rows.items():
        m = DEPTH_CONDITIONS[name]
        v = np.mean(np.array(values), axis=0)
        static = f"{v[1]:.0f} ({m.static_corr * height:.0f})" if m.static_error else "-"
        frame = f"{v[3]:.1f} ({m.frame_corr * height:.0f})" if m.frame_error else "-"
        lag1 = f"{v[4]:.2f} ({m.frame_rho:g})" if m.frame_error else "-"
        print(
            f"| {name} | {m.kind} | {v[0]:.2f} ({100 * m.static_error:g}) | {static} "
            f"| {v[2]:.2f} ({100 * m.frame_error:g}) | {frame} | {lag1} "
            f"| {v[5]:.2f} | {v[6]:.2f} ({100 * m.holes:g}) | {v[7]:.2f} |"
        )


if __name__ == "__main__":
    main()
