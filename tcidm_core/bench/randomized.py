"""`tcidm bench perception --suite randomized`: TCP accuracy on fresh randomized scenes.

Each condition gets its own scenes, rendered by `tcidm render --scene randomized` from seeds
drawn fresh per run (from the clock, printed with the table; `--first-seed` repeats a run), so
no figure comes from a seed anything was tuned on. Conditions: the depth in the bundle (exact
per-frame depth, frame-0 depth only, affine-invariant relative depth with 1 % correlated error,
affine-invariant relative disparity with 2 % correlated error) and harder scenes (occluders, a
dark gripper, distractors of the gripper's colour, 320x240), the latter with 1 % relative depth.
The default pipeline, the paper-faithful variant and a centroid baseline run on the same
bundles. Scenes are episodes of `tcidm_core.parallel.map_tasks` (local processes or Ray).
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.bench.perception import pose_errors
from tcidm_core.errors import TcidmError
from tcidm_core.heads.metrics import EVENT_WINDOW, score_aperture


@dataclass(frozen=True)
class Condition:
    """A benchmark condition: scene options forced on the randomized draw, the depth model of
    the bundle's per-frame depth (a `DEPTH_CONDITIONS` preset, or None for frame-0 depth only) and the frame size."""

    scene: dict[str, Any]
    depth: str | None
    size: tuple[int, int] = (640, 480)


CONDITIONS: dict[str, Condition] = {
    "exact depth": Condition({}, "exact"),
    "frame-0 depth": Condition({}, None),
    "rel. depth 1%": Condition({}, "affine_depth_1pct"),
    "rel. disparity 2%": Condition({}, "affine_disparity_2pct"),
    "occluders": Condition({"occluder": True}, "affine_depth_1pct"),
    "dark gripper": Condition({"gripper_texture": "dark"}, "affine_depth_1pct"),
    "gripper-coloured distractors": Condition(
        {"distractor_colour": "gripper"}, "affine_depth_1pct"
    ),
    "320x240": Condition({}, "affine_depth_1pct", (320, 240)),
}
METHODS = ("default", "paper top-10", "2D centroid")
RESULT_FILE = "bench_rows.json"
"""A scene's scored rows, kept beside its bundle when the run keeps its scenes (`keep`)."""


@dataclass(frozen=True)
class SceneSpec:
    """One episode of the suite: a condition on one randomized scene."""

    embodiment: str
    condition: str
    seed: int
    duration_s: float | None
    folder: str
    start_s: float = 0.0
    overrides: tuple[str, ...] = ()


def fresh_first_seed() -> int:
    """A first seed drawn from the clock, above the range 0-9999 that tests and training use
    (100 seeds apart per second, so that runs started a second apart do not share scenes)."""
    return 10_000 + int(time.time()) % 1_000_000 * 100


def clip_start_s(seed: int, duration_s: float | None) -> float:
    """Where a scene's clip starts (s): anywhere in the first 5 s of the expert's plan (the
    approach, the grasp, the carry), drawn from the seed; 0 for whole plans."""
    if duration_s is None:
        return 0.0
    return round(float(np.random.default_rng([seed, 1]).uniform(0.0, 5.0)), 2)


def method_settings(name: str) -> Any:
    from tcidm_core.perception.pipeline import PerceptionSettings

    return {
        "default": PerceptionSettings(),
        "paper top-10": PerceptionSettings(solver="topk", depth_fit="frame0"),
        "2D centroid": PerceptionSettings(solver="centroid"),
    }[name]


def run_scene(spec: SceneSpec) -> list[dict[str, Any]]:
    """Render one scene of a condition, perceive it with each method, score against truth."""
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.registry import load_registry
    from tcidm_core.render import GroundTruth, RenderOptions, render_bundle
    from tcidm_core.render.depth_conditions import depth_condition, model_fields
    from tcidm_core.render.ground_truth import FILENAME as GT_FILENAME

    folder = Path(spec.folder)
    done = folder / RESULT_FILE
    if done.is_file():  # a kept scene of an interrupted run with the same seeds
        rows_done: list[dict[str, Any]] = json.loads(done.read_text())
        return rows_done
    cond = CONDITIONS[spec.condition]
    embodiment = load_registry().create(spec.embodiment, overrides=list(spec.overrides))
    width, height = cond.size
    depth_kw = {} if cond.depth is None else model_fields(depth_condition(cond.depth))
    options = RenderOptions(
        seed=spec.seed,
        width=width,
        height=height,
        start_s=spec.start_s,
        duration_s=spec.duration_s,
        scene="randomized",
        gt_masks=False,
        **cond.scene,
        **depth_kw,
    )
    start = time.perf_counter()
    render_bundle(embodiment, folder, options)
    render_s = time.perf_counter() - start
    bundle = load_bundle(folder)
    gt = GroundTruth.load(folder / GT_FILENAME)
    rows = []
    for method in METHODS:
        settings = method_settings(method)
        if bundle.relative_depth is None and settings.solver != "robust":
            continue  # the baselines need a depth at every frame
        result = perceive(bundle, embodiment, settings)
        track = result.plan.tools[0]
        dp, dr = pose_errors(track.T_base_tcp, gt.T_base_tcp)
        row: dict[str, Any] = {
            "condition": spec.condition,
            "method": method,
            "seed": spec.seed,
            "frames": int(dp.size),
            "pos_mean": float(dp.mean()),
            "pos_final": float(dp[-1]),
            "rot_mean": float(dr.mean()),
            "rot_final": float(dr[-1]),
            "not_measured": float(1.0 - track.valid.mean()),
            "ms": result.ms_per_frame,
            "render_s": render_s,
            "pos_cm": dp.tolist(),
            "rot_deg": dr.tolist(),
        }
        row.update(
            _aperture_scores(
                track.effector,
                gt.aperture,
                embodiment.gripper_stroke_m(track.name),
                command_threshold(embodiment.config.effector),
            )
        )
        rows.append(row)
    done.write_text(json.dumps(rows))
    return rows


def command_threshold(effector_config: dict[str, Any]) -> float:
    """The normalised aperture at which the robot's gripper command changes: mid-way between the
    binary command's `close_below` and `open_above` (the 2F-85's defaults 0.7 / 0.85)."""
    return 0.5 * (
        float(effector_config.get("close_below", 0.7))
        + float(effector_config.get("open_above", 0.85))
    )


def _aperture_scores(
    effector: Any, truth: np.ndarray, stroke_m: float | None, threshold: float
) -> dict[str, float]:
    """Aperture MAE (mm), the share of the true open/close events (crossings of `threshold`, the
    command's level: a clip that carries the cube throughout has none) found within +-2 frames,
    and the predicted crossings that match no true one."""
    aperture = getattr(effector, "aperture", None)
    if aperture is None or not stroke_m:
        return {"aperture_mae_mm": float("nan"), "events_ok": float("nan"), "events": 0}
    score = score_aperture(np.asarray(aperture), truth, stroke_m, threshold)
    errors = np.array(score.event_errors)
    return {
        "aperture_mae_mm": score.mae_m * 1e3,
        "events_ok": float(np.mean(errors <= EVENT_WINDOW)) if errors.size else float("nan"),
        "events": int(errors.size),
        "spurious": int(score.spurious_events),
    }


def run(
    embodiment: str,
    scenes_per_condition: int = 6,
    first_seed: int | None = None,
    duration_s: float | None = None,
    conditions: list[str] | None = None,
    workers: int | None = None,
    address: str | None = None,
    plot_path: Path | None = None,
    keep: Path | None = None,
    overrides: tuple[str, ...] = (),
) -> str:
    """The suite's table. Seeds: `first_seed` onwards (default: drawn from the clock, above the
    range 0-9999 that tests and tuning use); `overrides`: `--set` keys of the embodiment's config
    (e.g. another aperture head's weights)."""
    from tcidm_core.parallel import map_tasks

    unknown = sorted(set(conditions or []) - set(CONDITIONS))
    if unknown:
        raise TcidmError(f"unknown condition(s) {unknown}; valid: {list(CONDITIONS)}")
    names = [c for c in CONDITIONS if not conditions or c in conditions]
    if first_seed is None:
        first_seed = fresh_first_seed()
    with tempfile.TemporaryDirectory() as tmp:
        root = keep or Path(tmp)
        specs = []
        for name in names:
            for i in range(scenes_per_condition):
                seed = first_seed + i * len(CONDITIONS) + list(CONDITIONS).index(name)
                label = name.replace(" ", "_").replace("%", "pct")
                specs.append(
                    SceneSpec(
                        embodiment,
                        name,
                        seed,
                        duration_s,
                        str(root / f"{label}_seed{seed}"),
                        clip_start_s(seed, duration_s),
                        overrides,
                    )
                )
        results = map_tasks(run_scene, specs, workers=workers, address=address, progress="scenes")
    rows: list[dict[str, Any]] = []
    failures = []
    for spec, res in zip(specs, results, strict=True):
        if res.ok:
            rows += res.value or []
        else:
            failures.append(f"  {spec.condition} seed {spec.seed}: {res.error}")
    table = format_table(rows, names, first_seed, scenes_per_condition)
    if failures:
        table += "\nfailed scenes:\n" + "\n".join(failures)
    if plot_path is not None and rows:
        plot_distribution(plot_path, rows, names)
        table += f"\nerror distribution per condition: {plot_path}"
    return table


def format_table(
    rows: list[dict[str, Any]], names: list[str], first_seed: int, per_condition: int
) -> str:
    """Per condition and method: mean / worst-scene mean / final errors, frames not measured,
    aperture MAE and events, ms per frame; then the default's scenes one per line."""
    lines = [
        f"randomized perception suite: {per_condition} fresh scenes per condition, seeds from "
        f"{first_seed} (position cm, rotation deg; means over scenes of per-frame means)",
        f"{'condition':<29} {'method':<13} {'pos':>6} {'worst':>6} {'final':>6} {'rot':>6} "
        f"{'worst':>6} {'final':>6} {'unmeas%':>7} {'apMAE':>6} {'ev±2':>7} {'spur':>4} "
        f"{'ms/fr':>6}",
    ]
    for name in names:
        for method in METHODS:
            rs = [r for r in rows if r["condition"] == name and r["method"] == method]
            if not rs:
                continue

            def col(key: str, rs: list[dict[str, Any]] = rs) -> np.ndarray:
                return np.array([r[key] for r in rs], float)

            lines.append(
                f"{name:<29} {method:<13} {col('pos_mean').mean():6.2f} "
                f"{col('pos_mean').max():6.2f} {col('pos_final').mean():6.2f} "
                f"{col('rot_mean').mean():6.2f} {col('rot_mean').max():6.2f} "
                f"{col('rot_final').mean():6.2f} {100 * col('not_measured').mean():7.1f} "
                f"{np.nanmean(col('aperture_mae_mm')):6.1f} "
                f"{_event_share(rs):>7s} {sum(r.get('spurious', 0) for r in rs):4d} "
                f"{col('ms').mean():6.0f}"
            )
    lines.append("default per scene (pos mean cm / rot mean deg / not measured %):")
    for r in rows:
        if r["method"] == "default":
            lines.append(
                f"  {r['condition']:<29} seed {r['seed']:<10} {r['pos_mean']:6.2f} "
                f"{r['rot_mean']:6.2f} {100 * r['not_measured']:5.1f}"
            )
    return "\n".join(lines)


def _event_share(rows: list[dict[str, Any]]) -> str:
    """True events found within +-2 frames / all scenes' true events ("-" without events)."""
    total = sum(r["events"] for r in rows)
    if not total:
        return "-"
    hits = sum(r["events_ok"] * r["events"] for r in rows if r["events"])
    return f"{round(hits)}/{total}"


def plot_distribution(path: Path, rows: list[dict[str, Any]], names: list[str]) -> Path:
    """Box plots of the default's per-frame position and rotation errors per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(12, 8), sharex=True)
    for ax, key, label in (
        (axes[0], "pos_cm", "position error (cm)"),
        (axes[1], "rot_deg", "rotation error (deg)"),
    ):
        data = [
            np.concatenate(
                [r[key] for r in rows if r["condition"] == n and r["method"] == "default"]
                or [[0.0]]
            )
            for n in names
        ]
        ax.boxplot(data, whis=(5, 95), showfliers=False)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].set_xticks(range(1, len(names) + 1), names, rotation=20, ha="right")
    axes[0].set_title("default pipeline, per-frame errors over the fresh scenes (5-95 % whiskers)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
