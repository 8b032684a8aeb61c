"""`tcidm bench pick-place --suite randomized`: pick-and-place from video on fresh randomized scenes.

Each scene (a seed drawn fresh per run, from the clock; `--first-seed` repeats a run) is a whole
plan of `tcidm render --scene randomized` with 1 % correlated relative depth. It is perceived
once and executed beside the cube in MuJoCo four times: as shipped, with the heads' own aperture
(no held check, no timing by rests), with the timing alone, and with the true aperture on the
same perceived TCP. Success: the cube lifted and placed within 2 cm. Scenes are episodes of
`tcidm_core.parallel.map_tasks` (local processes or Ray).
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.bench.perception import pose_errors
from tcidm_core.bench.randomized import fresh_first_seed


@dataclass(frozen=True)
class PickPlaceSpec:
    """One episode of the randomized pick-and-place suite: a whole plan video of one scene."""

    embodiment: str
    seed: int
    width: int
    height: int
    folder: str
    overrides: tuple[str, ...] = ()


def pick_place_scene(spec: PickPlaceSpec) -> dict[str, Any]:
    """Render a randomized scene's whole plan with 1 % correlated relative depth, perceive it
    (the configured aperture head), solve IK and execute beside the cube in MuJoCo; success is
    the cube lifted and placed within 2 cm, from the video alone."""
    from tcidm_core.bench.collisions import check_bench_plan
    from tcidm_core.bench.pick_place import with_aperture
    from tcidm_core.demos.pick_place import run_pick_place
    from tcidm_core.effector import GripperState
    from tcidm_core.heads.timing import align_to_rest
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.registry import load_registry
    from tcidm_core.render import GroundTruth, plan_scene, render_bundle
    from tcidm_core.render.depth_conditions import render_options_for
    from tcidm_core.render.ground_truth import FILENAME as GT_FILENAME

    t_episode = time.perf_counter()
    embodiment = load_registry().create(spec.embodiment, overrides=list(spec.overrides))
    options = render_options_for(
        "affine_depth_1pct",
        seed=spec.seed,
        width=spec.width,
        height=spec.height,
        scene="randomized",
        gt_masks=False,
    )
    folder = Path(spec.folder)
    render_bundle(embodiment, folder, options)
    variation = plan_scene(embodiment, options).variation
    bundle = load_bundle(folder)
    truth = GroundTruth.load(folder / GT_FILENAME)
    result = perceive(bundle, embodiment)
    dp, dr = pose_errors(result.plan.tools[0].T_base_tcp, truth.T_base_tcp)
    assert bundle.q0 is not None

    checks: dict[str, Any] = {}
    check_s = [0.0]

    def execute(plan: Any, name: str) -> Any:
        out = run_pick_place(
            embodiment, variation.task, plan=plan, q0=bundle.q0, obstacles=variation.distractors
        )
        start = time.perf_counter()
        checks[name] = check_bench_plan(embodiment, bundle, plan, out.joint_plan)
        check_s[0] += time.perf_counter() - start
        return out

    outcome = execute(result.plan, "collisions")
    # The same perceived TCP with the heads' own aperture (no held check, no timing by rests),
    # with the timing alone, and with the true aperture.
    track = result.plan.tools[0]
    stroke = float(embodiment.gripper_stroke_m(track.name) or 0.0)
    heads = result.effector_heads[track.name]
    raw = heads.get("held", heads.get("timing", {})).get("aperture_before")
    if raw is None:
        assert isinstance(track.effector, GripperState)
        raw = track.effector.aperture
    raw = np.asarray(raw, dtype=np.float64)
    lag_s = embodiment.config.gripper_head.rest_align_s
    timed, _ = align_to_rest(raw, track.T_base_tcp, result.plan.fps, lag_s)
    own = execute(with_aperture(result.plan, raw, stroke), "collisions_own")
    timing_only = execute(with_aperture(result.plan, timed, stroke), "collisions_timing_only")
    true_aperture = execute(
        with_aperture(result.plan, truth.aperture, stroke), "collisions_true_aperture"
    )
    return {
        "seed": spec.seed,
        "success": bool(outcome.success),
        "success_own": bool(own.success),
        "success_timing_only": bool(timing_only.success),
        "success_true_aperture": bool(true_aperture.success),
        "final_error_cm": float(outcome.final_error_m * 100),
        "pos_mean": float(dp.mean()),
        "rot_mean": float(dr.mean()),
        "frames": int(dp.size),
        "ms": result.ms_per_frame,
        **checks,
        "collision_s": check_s[0],
        "episode_s": time.perf_counter() - t_episode,
    }


def run_pick_place_suite(
    embodiment: str,
    scenes: int = 20,
    first_seed: int | None = None,
    width: int = 640,
    height: int = 480,
    workers: int | None = None,
    address: str | None = None,
    overrides: tuple[str, ...] = (),
    results_path: Path | None = None,
) -> str:
    """Success of pick-and-place from video over fresh randomized scenes (one line each, with
    the shipped plan's `collision wp`); `overrides`: `--set` keys of the embodiment's config;
    the scenes' rows (with every executed plan's collision check) go to `results_path` (JSON)."""
    from tcidm_core.bench.collisions import write_results
    from tcidm_core.collision.summary import wp_cell
    from tcidm_core.parallel import map_tasks

    if first_seed is None:
        first_seed = fresh_first_seed()
    with tempfile.TemporaryDirectory() as tmp:
        specs = [
            PickPlaceSpec(
                embodiment, first_seed + k, width, height, str(Path(tmp) / f"s{k}"), overrides
            )
            for k in range(scenes)
        ]
        results = map_tasks(
            pick_place_scene, specs, workers=workers, address=address, progress="scenes"
        )
    lines = [
        f"randomized pick-and-place from video: {embodiment}, {scenes} fresh scenes from seed "
        f"{first_seed}, {width}x{height}, relative depth with 1 % correlated error",
        f"{'seed':>10} {'result':>7} {'placed cm':>9} {'TCP cm':>7} {'deg':>6} {'ms/fr':>6} "
        f"{'heads':>6} {'timing':>6} {'true ap.':>8} {'collision wp':>12}",
    ]
    ok = own = timing_only = true_ap = 0
    done = [r.value for r in results if r.ok and r.value is not None]
    for spec, res in zip(specs, results, strict=True):
        if not res.ok or res.value is None:
            lines.append(f"{spec.seed:>10} {'ERROR':>7} {res.error}")
            continue
        r = res.value
        ok += r["success"]
        own += r["success_own"]
        timing_only += r["success_timing_only"]
        true_ap += r["success_true_aperture"]
        lines.append(
            f"{r['seed']:>10} {'ok' if r['success'] else 'FAIL':>7} {r['final_error_cm']:9.1f} "
            f"{r['pos_mean']:7.2f} {r['rot_mean']:6.2f} {r['ms']:6.0f} "
            f"{'ok' if r['success_own'] else 'FAIL':>6} "
            f"{'ok' if r['success_timing_only'] else 'FAIL':>6} "
            f"{'ok' if r['success_true_aperture'] else 'FAIL':>8} "
            f"{wp_cell([r.get('collisions')]):>12}"
        )
    lines.append(
        f"success: {ok}/{scenes} as shipped; with the heads' own aperture (no held check, no "
        f"timing by rests): {own}/{scenes}; with the timing alone: {timing_only}/{scenes}; with "
        f"the true aperture on the perceived TCP: {true_ap}/{scenes}"
    )
    check_s, episode_s = (sum(r[k] for r in done) for k in ("collision_s", "episode_s"))
    lines.append(
        f"collision wp (all four plans of every scene): "
        f"{wp_cell(r[k] for r in done for k in r if k.startswith('collisions'))}; check "
        f"{check_s:.1f} s of {episode_s:.0f} s of episodes ({100 * check_s / max(episode_s, 1e-9):.1f} %)"
    )
    if results_path is not None:
        write_results(results_path, done)
        lines.append(f"results: {results_path}")
    return "\n".join(lines)
