"""`tcidm bench perception`: TCP trajectory accuracy on rendered plan bundles (printed table).

Scenarios (seed, gripper texture, occluder) are rendered once with their exact per-frame depth;
the depth conditions are then made from it: `exact` (affine-exact relative depth), relative depth
with 0.5 % and 1 % per-frame flicker (plus drift, blur and noise, as a video-depth model gives),
and `frame-0 depth` (no per-frame depth: PnP and silhouette refinement). Three methods run side by
side on the same bundles: the default pipeline, the paper-faithful variant (top-10 rigid tracks,
chained per-step Kabsch, scale/shift fitted at frame 0 only) and a centroid-only 2D tracker.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from tcidm_core import geometry
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.perception.bundle import PlanBundle, load_bundle
from tcidm_core.perception.pipeline import PerceptionSettings, perceive
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle
from tcidm_core.render.ground_truth import FILENAME as GT_FILENAME
from tcidm_core.render.relative_depth import RelativeDepth

SCENARIOS: tuple[tuple[int, Literal["dark", "textured"], bool], ...] = (
    (0, "textured", False),
    (1, "dark", False),
    (2, "textured", True),
    (3, "dark", True),
    (4, "dark", False),
    (5, "textured", False),
)
CONDITIONS: dict[str, dict[str, float] | None] = {
    "exact": {"flicker": 0.0, "drift": 0.0, "blur_px": 0.0, "noise": 0.0},
    "flicker 0.5%": {"flicker": 0.005, "drift": 0.03, "blur_px": 1.5, "noise": 0.002},
    "flicker 1%": {"flicker": 0.01, "drift": 0.03, "blur_px": 1.5, "noise": 0.002},
    "frame-0 depth": None,
}
METHODS = {
    "default": PerceptionSettings(),
    "paper top-10": PerceptionSettings(solver="topk", depth_fit="frame0"),
    "2D centroid": PerceptionSettings(solver="centroid"),
}


def pose_errors(T: np.ndarray, T_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame position error (cm) and rotation error (deg)."""
    dp_m, dr_rad = geometry.pose_errors(T, T_true)
    return dp_m * 100.0, np.rad2deg(dr_rad)


def _with_condition(
    bundle: PlanBundle, gt: GroundTruth, cond: dict[str, float] | None, seed: int
) -> PlanBundle:
    if cond is None:
        return dataclasses.replace(bundle, relative_depth=None)
    assert gt.depth is not None
    rel = RelativeDepth.sample(np.random.default_rng(seed), gt.n_frames, far_m=4.0, **cond)
    depth = np.stack([rel.frame(k, gt.depth[k]) for k in range(gt.n_frames)])
    return dataclasses.replace(bundle, relative_depth=depth)


def run(
    embodiment: Embodiment,
    width: int = 640,
    height: int = 480,
    duration_s: float | None = None,
    n_scenarios: int = len(SCENARIOS),
    plot_path: Path | None = None,
    conditions: list[str] | None = None,
    cache: Path | None = None,
) -> str:
    """The benchmark table; `conditions`: names from CONDITIONS to run (default: all); `cache`:
    a folder that keeps the rendered scenarios for the next run (default: rendered afresh)."""
    unknown = sorted(set(conditions or []) - set(CONDITIONS))
    if unknown:
        raise TcidmError(f"unknown condition(s) {unknown}; valid: {list(CONDITIONS)}")
    rows: list[dict[str, Any]] = []
    plot_data: dict[str, tuple[str, int, np.ndarray, np.ndarray, np.ndarray]] = {}
    """Per condition: the default's first scenario with a dark gripper (else its first)."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) if cache is None else cache
        for seed, texture, occluder in SCENARIOS[:n_scenarios]:
            options = RenderOptions(
                seed=seed,
                width=width,
                height=height,
                duration_s=duration_s,
                gripper_texture=texture,
                occluder=occluder,
                gt_depth=True,
                gt_masks=False,  # type: ignore[arg-type]
            )
            clip = "" if duration_s is None else f"_{duration_s:g}s"
            folder = root / f"perception_seed{seed}_{width}x{height}{clip}"
            if not (folder / GT_FILENAME).is_file():
                render_bundle(embodiment, folder, options)
            bundle = load_bundle(folder)
            gt = GroundTruth.load(folder / GT_FILENAME)
            for cond_name, cond in CONDITIONS.items():
                if conditions and cond_name not in conditions:
                    continue
                variant = _with_condition(bundle, gt, cond, seed)
                for method, settings in METHODS.items():
                    if cond is None and settings.solver != "robust":
                        continue  # the baselines need a depth at every frame
                    result = perceive(variant, embodiment, settings)
                    T = result.plan.tools[0].T_base_tcp
                    dp, dr = pose_errors(T, gt.T_base_tcp)
                    rows.append(
                        {
                            "condition": cond_name,
                            "method": method,
                            "seed": seed,
                            "texture": texture,
                            "occluder": occluder,
                            "pos_mean": dp.mean(),
                            "pos_max": dp.max(),
                            "pos_final": dp[-1],
                            "rot_mean": dr.mean(),
                            "rot_max": dr.max(),
                            "ms": result.ms_per_frame,
                        }
                    )
                    if method == "default" and plot_data.get(cond_name, (None,))[0] != "dark":
                        plot_data[cond_name] = (texture, seed, gt.times, gt.T_base_tcp, T)
    if plot_path is not None and plot_data:
        # 1 % flicker on a dark gripper when it ran; else the first condition that ran.
        name = "flicker 1%" if "flicker 1%" in plot_data else next(iter(plot_data))
        kind, number, times, T_true, T_est = plot_data[name]
        plot_trajectory(plot_path, times, T_true, T_est, f"seed {number}, {kind} gripper, {name}")
    return format_rows(rows, n_scenarios, width, height)


def format_rows(rows: list[dict[str, Any]], n_scenarios: int, width: int, height: int) -> str:
    lines = [
        f"perception benchmark: {n_scenarios} scenarios at {width}x{height} "
        "(position cm, rotation deg; mean over scenarios of per-frame mean, max of max, mean final)",
        f"{'condition':<14} {'method':<13} {'pos mean':>8} {'pos max':>8} {'final':>7} "
        f"{'rot mean':>8} {'rot max':>8} {'ms/frame':>8}",
    ]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["condition"], r["method"]), []).append(r)
    dark = [r for r in rows if r["texture"] == "dark" and r["condition"] != "frame-0 depth"]
    for key, rs in [
        *groups.items(),
        *((("texture-poor", m), [r for r in dark if r["method"] == m]) for m in METHODS),
    ]:
        if not rs:
            continue
        lines.append(
            f"{key[0]:<14} {key[1]:<13} {np.mean([r['pos_mean'] for r in rs]):8.2f} "
            f"{np.max([r['pos_max'] for r in rs]):8.2f} {np.mean([r['pos_final'] for r in rs]):7.2f} "
            f"{np.mean([r['rot_mean'] for r in rs]):8.2f} {np.max([r['rot_max'] for r in rs]):8.2f} "
            f"{np.mean([r['ms'] for r in rs]):8.1f}"
        )
    lines.append("default pipeline per scenario (pos mean / max cm, rot mean / max deg):")
    for r in rows:
        if r["method"] == "default":
            lines.append(
                f"  seed {r['seed']} {r['texture']:<8} occluder={str(r['occluder']):<5} "
                f"{r['condition']:<14} {r['pos_mean']:6.2f} {r['pos_max']:6.2f} "
                f"{r['rot_mean']:6.2f} {r['rot_max']:6.2f}"
            )
    default = [r for r in rows if r["method"] == "default" and r["condition"] != "frame-0 depth"]
    paper = [r for r in rows if r["method"] == "paper top-10"]
    if default and paper:
        ratio = np.mean([r["rot_mean"] for r in paper]) / np.mean([r["rot_mean"] for r in default])
        lines.append(f"paper / default mean rotation error on the same bundles: {ratio:.1f}x")
    return "\n".join(lines)


def plot_trajectory(
    path: Path, times: np.ndarray, T_true: np.ndarray, T_est: np.ndarray, title: str
) -> Path:
    """x, y, z of the TCP (true solid, estimated dashed) and the errors, drawn with OpenCV."""
    W, H, pad = 900, 620, 50
    img = np.full((H, W, 3), 255, np.uint8)
    panels = [("x / y / z (m)", 0), ("position error (cm) / rotation error (deg)", 1)]
    dp, dr = pose_errors(T_est, T_true)
    colours = [(40, 40, 220), (40, 160, 40), (220, 80, 40)]
    ph = (H - 3 * pad) // 2
    for title_p, k in panels:
        top = pad + k * (ph + pad)
        cv2.rectangle(img, (pad, top), (W - pad, top + ph), (0, 0, 0), 1)
        cv2.putText(img, title_p, (pad, top - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
        series = (
            [(T_true[:, :3, 3][:, i], T_est[:, :3, 3][:, i], colours[i]) for i in range(3)]
            if k == 0
            else [(dp, None, colours[0]), (dr, None, colours[2])]
        )
        allv = np.concatenate([s[0] for s in series] + [s[1] for s in series if s[1] is not None])
        lo, hi = float(allv.min()), float(allv.max()) + 1e-9
        cv2.putText(img, f"{hi:.2f}", (4, top + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        cv2.putText(img, f"{lo:.2f}", (4, top + ph), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)

        def pts(v: np.ndarray, top: int = top, lo: float = lo, hi: float = hi) -> np.ndarray:
            x = pad + (times - times[0]) / max(times[-1] - times[0], 1e-9) * (W - 2 * pad)
            y = top + ph - (v - lo) / (hi - lo) * ph
            return np.column_stack([x, y]).astype(np.int32)

        for true, est, colour in series:
            cv2.polylines(img, [pts(true)], False, colour, 2)
            if est is not None:
                p = pts(est)
                for a in range(0, len(p) - 1, 4):
                    cv2.line(img, tuple(p[a]), tuple(p[a + 1]), (0, 0, 0), 1)
    cv2.putText(
        img,
        f"{title}: true (colour) vs estimated (black)",
        (pad, H - 12),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (0, 0, 0),
        1,
    )
    cv2.imwrite(str(path), img)
    return path
