"""`tcidm bench pick-place` / `tcidm bench gripper-head`: the aperture heads on held-out renders.

Each scene (seed >= 1000: never used to train the shipped head) is rendered like the demo's plan
video (relative depth with 0.5 % flicker), or with `scene="randomized"` from the randomized family
(`tcidm render --scene randomized`, relative depth with 1 % correlated error; seeds outside the
head's training seeds 5000-5039), its TCP trajectory perceived once, and the aperture
read by each head side by side on that same trajectory: the learned head, the geometric head
(articulated tool-model fit), the two fused, and the ground truth. Each head's transitions are
timed by the tool's rests (`heads.timing`, the configured `rest_align_s`); `fused untimed` is
the fused head with its own timing. `pick-place` then executes each in MuJoCo and counts
successes (cube lifted, placed within 2 cm); `gripper-head` only scores the apertures.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.heads.aperture import load_gripper_head, median5
from tcidm_core.heads.fusion import closing_axis_visibility, fuse_apertures
from tcidm_core.heads.metrics import EVENT_WINDOW, ApertureScore, score_aperture
from tcidm_core.heads.timing import align_to_rest
from tcidm_core.tool_plan import ToolPlan

HEADS = ("learned", "geometric", "fused", "fused untimed", "ground truth")
FIRST_SEED = 1000
"""Held-out scenes start here: the shipped head trained on seeds 100-119 and 200-219 (demo
scenes) and 5000-5039 (randomized scenes)."""
RANDOMIZED_TRAINING_SEEDS = range(5000, 5040)


@dataclass
class Scene:
    seed: int
    plan: ToolPlan
    apertures: dict[str, np.ndarray]
    truth: np.ndarray
    learned_fps: float
    task: Any
    distractors: Any
    q0: np.ndarray
    bundle: Any = None
    """The scene's `PlanBundle` (its frame 0 for the collision check)."""


def _texture(seed: int, scene: str = "demo") -> str:
    if scene == "randomized":
        return "random"
    return "textured" if seed % 3 == 2 else "dark"


def scene_options(
    seed: int, width: int, height: int, flicker: float, scene: str, duration_s: float | None = None
) -> Any:
    """The render options of a bench scene: the demo's (relative depth with `flicker`, dark or
    textured gripper by seed) or the randomized family's (1 % correlated affine depth error);
    `duration_s`: the plan's first seconds only (default: all of it)."""
    from tcidm_core.render import RenderOptions
    from tcidm_core.render.depth_conditions import render_options_for

    if scene == "randomized":
        return render_options_for(
            "affine_depth_1pct",
            seed=seed,
            width=width,
            height=height,
            scene="randomized",
            gt_masks=False,
            duration_s=duration_s,
        )
    return RenderOptions(
        duration_s=duration_s,
        seed=seed,
        width=width,
        height=height,
        relative_depth=True,
        flicker=flicker,
        gt_masks=False,
        gripper_texture=_texture(seed),  # type: ignore[arg-type]
    )


def perceive_scene(
    embodiment: Embodiment,
    cache: Path,
    seed: int,
    width: int,
    height: int,
    flicker: float,
    scene: str = "demo",
    duration_s: float | None = None,
) -> Scene:
    """Render (or reuse) the scene's bundle, perceive it, and read the aperture with each head."""
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.render import GroundTruth, plan_scene, render_bundle
    from tcidm_core.render.ground_truth import FILENAME

    options = scene_options(seed, width, height, flicker, scene, duration_s)
    prefix = "randomized_" if scene == "randomized" else ""
    clip = f"_{duration_s:g}s" if duration_s is not None else ""
    folder = cache / f"{prefix}seed{seed}_{width}x{height}{clip}"
    if not (folder / FILENAME).is_file():
        render_bundle(embodiment, folder, options, progress=False)
    variation = plan_scene(embodiment, options).variation
    bundle = load_bundle(folder)
    gt = GroundTruth.load(folder / FILENAME)
    result = perceive(bundle, embodiment)
    track = result.plan.tools[0]
    config = dataclasses.replace(embodiment.config.gripper_head, source="learned")
    learned = load_gripper_head(config, embodiment, track.name)
    start = time.perf_counter()
    raw = learned.predict(bundle.frames, bundle.camera, track.T_base_tcp)
    fps = bundle.n_frames / (time.perf_counter() - start)
    assert isinstance(track.effector, GripperState)
    # The embodiment is configured with source = geometric: its aperture before the timing.
    timing = result.effector_heads[track.name].get("timing", {})
    geometric = np.asarray(timing.get("aperture_before", track.effector.aperture))
    visibility = closing_axis_visibility(bundle.camera, track.T_base_tcp)
    fused = fuse_apertures(median5(raw), geometric, visibility)
    lag_s = embodiment.config.gripper_head.rest_align_s

    def timed(aperture: np.ndarray) -> np.ndarray:
        return align_to_rest(aperture, track.T_base_tcp, bundle.fps, lag_s)[0]

    return Scene(
        seed,
        result.plan,
        {
            "learned": timed(median5(raw)),
            "geometric": timed(geometric),
            "fused": timed(fused),
            "fused untimed": fused,
            "ground truth": gt.aperture,
        },
        gt.aperture,
        fps,
        variation.task,
        variation.distractors,
        np.asarray(json.loads((folder / "meta.json").read_text())["q0"]),
        bundle,
    )


def with_aperture(plan: ToolPlan, aperture: np.ndarray, stroke_m: float) -> ToolPlan:
    track = dataclasses.replace(
        plan.tools[0], effector=GripperState.from_metres(aperture * stroke_m, stroke_m)
    )
    return dataclasses.replace(plan, tools=(track,))


def run(
    embodiment: Embodiment,
    scenes: int,
    width: int,
    height: int,
    cache: Path,
    execute: bool = True,
    flicker: float = 0.005,
    first_seed: int = FIRST_SEED,
    scene: str = "demo",
    results: Path | None = None,
    duration_s: float | None = None,
) -> str:
    """`embodiment` must be configured with `[effector].source = "geometric"`; scenes are seeds
    `first_seed` onwards, of the demo's family or (`scene="randomized"`) the randomized one.
    Each executed plan's collision check (`bench.collisions`) goes to `results` (JSON, one row
    per scene and head) and its `collision wp` into the table's cells."""
    seeds = range(first_seed, first_seed + scenes)
    if first_seed < FIRST_SEED or (
        scene == "randomized" and set(seeds) & set(RANDOMIZED_TRAINING_SEEDS)
    ):
        raise ConfigError(
            f"--first-seed {first_seed}: seeds below {FIRST_SEED} and randomized seeds "
            f"{RANDOMIZED_TRAINING_SEEDS.start}-{RANDOMIZED_TRAINING_SEEDS.stop - 1} are the "
            f"aperture head's training scenes; use >= {FIRST_SEED}, outside that range"
        )
    from tcidm_core.bench.collisions import check_bench_plan, write_results
    from tcidm_core.collision.summary import wp_cell
    from tcidm_core.demos.pick_place import run_pick_place
    from tcidm_core.render.expert import gripper_tool

    tool = gripper_tool(embodiment)
    stroke = float(embodiment.gripper_stroke_m(tool) or 0.0)
    scores: dict[str, list[ApertureScore]] = {h: [] for h in HEADS}
    outcomes: dict[str, list[tuple[bool, float]]] = {h: [] for h in HEADS}
    rates = []
    rows = []
    records: list[dict[str, Any]] = []
    check_s = episode_s = 0.0
    for k in range(scenes):
        seed = first_seed + k
        t_scene = time.perf_counter()
        scene_k = perceive_scene(embodiment, cache, seed, width, height, flicker, scene, duration_s)
        rates.append(scene_k.learned_fps)
        cells = [f"{seed:>5d} {_texture(seed, scene):>8s}"]
        for head in HEADS:
            scores[head].append(score_aperture(scene_k.apertures[head], scene_k.truth, stroke))
            if execute:
                plan = with_aperture(scene_k.plan, scene_k.apertures[head], stroke)
                out = run_pick_place(
                    embodiment,
                    scene_k.task,
                    plan=plan,
                    q0=scene_k.q0,
                    obstacles=scene_k.distractors,
                )
                outcomes[head].append((out.success, out.final_error_m))
                t_check = time.perf_counter()
                collisions = check_bench_plan(embodiment, scene_k.bundle, plan, out.joint_plan)
                check_s += time.perf_counter() - t_check
                records.append(
                    {
                        "seed": seed,
                        "head": head,
                        "success": bool(out.success),
                        "final_error_cm": float(out.final_error_m * 100),
                        "collisions": collisions,
                    }
                )
                mark = "ok  " if out.success else "FAIL"
                cells.append(
                    f"{mark} {out.final_error_m * 100:5.1f} cm {wp_cell([collisions]):>7s}"
                )
        episode_s += time.perf_counter() - t_scene
        rows.append(" | ".join(cells))
    depth = "1 % correlated error" if scene == "randomized" else f"{flicker * 100:g} % flicker"
    lines = [
        f"pick-place benchmark: {embodiment.name}, {scenes} held-out {scene} scenes (seeds "
        f"{first_seed}-{first_seed + scenes - 1}), {width}x{height}, relative depth with "
        f"{depth}; TCP perceived once per scene, aperture from each head"
    ]
    if execute:
        wp = {h: wp_cell(r["collisions"] for r in records if r["head"] == h) for h in HEADS}
        lines += [
            "per head: result, placed cm, collision wp (colliding waypoints / checked, or 0)",
            " seed  texture | " + " | ".join(f"{h:<21s}" for h in HEADS),
            *rows,
            "success       | "
            + " | ".join(f"{sum(s for s, _ in outcomes[h]):>2d}/{scenes:<18d}" for h in HEADS),
            "collision wp  | " + " | ".join(f"{wp[h]:<21s}" for h in HEADS),
            f"collision check: {check_s:.1f} s of {episode_s:.0f} s "
            f"({100 * check_s / max(episode_s, 1e-9):.1f} %)",
        ]
        if results is not None:
            write_results(results, records)
            lines.append(f"results: {results}")
    lines.append("")
    lines.append(
        "head          | aperture MAE mm (mean, worst scene) | events within +-2 frames | "
        "worst event error (frames) | spurious events | frames/s"
    )
    for head in HEADS:
        mae = np.array([s.mae_m for s in scores[head]]) * 1e3
        errs = np.array([e for s in scores[head] for e in s.event_errors])
        within = int((errs <= EVENT_WINDOW).sum())
        worst = float(errs.max()) if errs.size else 0.0
        spurious = sum(s.spurious_events for s in scores[head])
        rate = f"{np.median(rates):9.0f}" if head == "learned" else "        -"
        lines.append(
            f"{head:<13s} | {mae.mean():12.2f} {mae.max():10.2f}            | "
            f"{within:>3d}/{errs.size:<20d} | {worst:>26.0f} | {spurious:>15d} | {rate}"
        )
    lines.append(
        "events: crossings of the mid-level between the truth's open and closed apertures, "
        "held for 3 frames; frames/s: learned head (crop + HOG + its MLPs), batched, this CPU"
    )
    lines += ["", "event errors per scene (frames, in the truth's order; -: missed; +N: spurious)"]
    lines.append(" seed | " + " | ".join(f"{h:<12s}" for h in HEADS[:4]))
    for k in range(scenes):
        cells = [_event_cell(scores[h][k]) for h in HEADS[:4]]
        lines.append(f"{first_seed + k:>5d} | " + " | ".join(f"{c:<12s}" for c in cells))
    return "\n".join(lines)


def _event_cell(score: ApertureScore) -> str:
    errors = " ".join("-" if np.isinf(e) else f"{e:.0f}" for e in score.event_errors)
    return errors + (f" +{score.spurious_events}" if score.spurious_events else "")
