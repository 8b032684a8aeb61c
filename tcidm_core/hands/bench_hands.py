"""`tcidm bench hands`: hand perception and retargeting per hand and task on fresh scenes.

Part 1 (`bench_scenes.run_scene`, per task and scene seed): MediaPipe's detection rate, 3D
keypoint error (wrist and camera frame), wrist pose error, and each robot hand's task success
with the perceived keypoints beside the oracle's. Part 2: the retargeters side by side on the
same keypoint sequences (the scenes' MediaPipe keypoints, and the synthetic open/close motions of
`tcidm bench retarget`): the learned one, the optimisation (mink QP) one, and dex-retargeting's
vector and DexPilot optimisers on the hand's generated URDF (`dexretarget.py`): fingertip error
against the shared targets (mm), joint jitter (mean |second difference| of the commands,
rad/frame^2) and ms per frame, one frame at a time in sequence.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.errors import ConfigError
from tcidm_core.registry import Registry

TUNED_SEEDS = frozenset((0, 1, 2, 3, 100, 101, 102))
"""Scene seeds looked at while tuning the render and perception: never evaluation seeds."""
RETARGETERS = ("learned", "optimisation", "dex-vector", "dex-dexpilot")


def _names(text: str | None, valid: list[str], option: str, default: list[str]) -> list[str]:
    names = [n for n in (text or "").split(",") if n] or default
    bad = [n for n in names if n not in valid]
    if bad:
        raise ConfigError(f"{option} {','.join(bad)}: unknown; valid: {','.join(valid)}")
    return names


def _seeds(first: int, n: int) -> list[int]:
    seeds = list(range(first, first + n))
    if TUNED_SEEDS & set(seeds):
        raise ConfigError(
            f"--first-seed {first}: seeds {sorted(TUNED_SEEDS & set(seeds))} were tuned on; "
            "evaluate on others (default: drawn from the clock)"
        )
    return seeds


def retargeter_rows(emb: Any, sequences: dict[str, list[np.ndarray]]) -> list[dict[str, Any]]:
    """Every retargeter of one hand embodiment on each named list of (N, 21, 3) sequences."""
    from tcidm_core.hands.dexretarget import INSTALL, DexRetargeter, dex_retargeting_available
    from tcidm_core.hands.learned import LearnedRetargeter
    from tcidm_core.hands.optimisation import OptimisationRetargeter
    from tcidm_core.hands.targets import tip_errors_m

    hand = emb.hand
    made: dict[str, Any] = {
        "learned": LearnedRetargeter(hand, emb.weights),
        "optimisation": OptimisationRetargeter(hand),
    }
    for opt in ("vector", "dexpilot"):
        made[f"dex-{opt}"] = DexRetargeter(hand, opt) if dex_retargeting_available() else None  # type: ignore[arg-type]
    made["learned"](sequences[next(iter(sequences))][0][:50])  # warm up torch
    rows = []
    for source, seqs in sequences.items():
        for name, fn in made.items():
            row: dict[str, Any] = {"hand": hand.name, "source": source, "retargeter": name}
            if fn is None:
                rows.append(row | {"error": f"not installed ({INSTALL})"})
                continue
            tips, jitter, seconds, frames = [], [], 0.0, 0
            for kp in seqs:
                start = time.perf_counter()
                if name == "learned":  # one frame per call, as a live stream would
                    ctrl = np.concatenate([fn(kp[k : k + 1]) for k in range(kp.shape[0])])
                else:
                    ctrl = fn(kp)  # frame by frame inside, each warm-started
                seconds += time.perf_counter() - start
                frames += kp.shape[0]
                tips.append(tip_errors_m(hand, ctrl, kp).ravel())
                jitter.append(np.abs(np.diff(ctrl, 2, axis=0)).mean())
            t = np.concatenate(tips) * 1e3
            rows.append(row | {
                "frames": frames, "tip_mm": float(t.mean()), "tip_p95_mm": float(np.percentile(t, 95)),
                "jitter": float(np.mean(jitter)), "ms_per_frame": seconds / frames * 1e3,
            })  # fmt: skip
    return rows


def _pct(values: list[bool]) -> float:
    return 100.0 * float(np.mean(values)) if values else float("nan")


def _fmt(v: float, spec: str = ".1f") -> str:
    return "-" if v is None or not np.isfinite(v) else format(v, spec)


def _check(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


SCENE_HEAD = (
    "| hand | task | scenes | detected | kp err wrist mm | kp err camera mm | wrist mm | "
    "wrist deg | wrist0 mm | success mediapipe | success oracle |"
)
METRICS = ("detection_rate", "kp_wrist_mm", "kp_camera_mm", "wrist_mm", "wrist_deg", "wrist0_mm")


def scene_table(rows: list[dict[str, Any]], hands: list[str], tasks: list[str],
                sources: list[str]) -> tuple[list[str], list[str]]:  # fmt: skip
    """Markdown rows per hand x task (means over the scenes) and the targets' verdicts."""
    out, checks = [SCENE_HEAD, "|" + "---|" * (SCENE_HEAD.count("|") - 1)], []
    for hand in hands:
        for task in tasks:
            rs = [r for r in rows if r["task"] == task]
            m = {k: float(np.nanmean([r.get(k, np.nan) for r in rs])) for k in METRICS}
            ok = {s: [r["runs"].get(hand, {}).get(s, {}).get("success", False) for r in rs]
                  for s in sources}  # fmt: skip
            succ = {s: f"{sum(v)}/{len(v)} ({_pct(v):.0f} %)" for s, v in ok.items()}
            cells = [hand, task, str(len(rs)), f"{_fmt(m['detection_rate'] * 100)} %",
                     *(_fmt(m[k]) for k in METRICS[1:]), succ.get("mediapipe", "-"),
                     succ.get("oracle", "-")]  # fmt: skip
            out.append("| " + " | ".join(cells) + " |")
            if "mediapipe" not in sources:
                continue
            rate, kp, p = m["detection_rate"] * 100, m["kp_wrist_mm"], _pct(ok["mediapipe"])
            verdict = [
                f"detection {rate:.1f} % (>= 95: {_check(rate >= 95)})",
                f"kp err wrist {kp:.1f} mm (<= 15: {_check(kp <= 15)})",
                f"success {p:.0f} % (>= 80: {_check(p >= 80)})",
            ]
            if "oracle" in sources:
                gap = _pct(ok["oracle"]) - p
                verdict.append(f"oracle - perceived {gap:+.0f} points (<= 10: {_check(gap <= 10)})")
            checks.append(f"{hand} {task}: " + "; ".join(verdict))
    return out, checks


def retarget_table(retarget: list[dict[str, Any]], hands: list[str]) -> tuple[list[str], list[str]]:
    """Markdown rows per hand x keypoint sequences x retargeter, and the targets' verdicts."""
    out = [
        "| hand | keypoints | retargeter | frames | tip err mm | tip p95 mm | jitter rad/frame^2 "
        "| ms / frame |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in retarget:
        head = f"| {r['hand']} | {r['source']} | {r['retargeter']} |"
        if "error" in r:
            out.append(f"{head} {r['error']} | | | | |")
        else:
            out.append(f"{head} {r['frames']} | {r['tip_mm']:.2f} | {r['tip_p95_mm']:.2f} | "
                       f"{r['jitter']:.4f} | {r['ms_per_frame']:.3f} |")  # fmt: skip
    checks = []
    for hand in hands:
        for source in dict.fromkeys(r["source"] for r in retarget):
            by = {r["retargeter"]: r for r in retarget
                  if r["hand"] == hand and r["source"] == source}  # fmt: skip
            dex = [r for k, r in by.items() if k.startswith("dex-") and "error" not in r]
            if not dex or "learned" not in by:
                continue
            best, learned = min(dex, key=lambda r: r["tip_mm"]), by["learned"]
            gap = learned["tip_mm"] - best["tip_mm"]
            speed = min(r["ms_per_frame"] for r in dex) / learned["ms_per_frame"]
            checks.append(
                f"{hand} {source}: learned - best dex-retargeting ({best['retargeter']}) tip "
                f"error {gap:+.2f} mm (<= 0: {_check(gap <= 0)}); {speed:.0f}x faster per frame "
                f"than the fastest (>= 10: {_check(speed >= 10)})"
            )
    return out, checks


def run(registry: Registry, hands: str | None, tasks: str | None, scenes: int,
        first_seed: int | None, keypoints: str | None, width: int, height: int,
        workers: int | None, out: Path) -> str:  # fmt: skip
    """The whole bench; writes `out/results.json` and returns the tables."""
    from tcidm_core.bench.randomized import fresh_first_seed
    from tcidm_core.demos.hand_tasks import TASKS
    from tcidm_core.hands.bench import open_close_sequences
    from tcidm_core.hands.bench_scenes import run_scene
    from tcidm_core.hands.commands import hand_embodiment, hand_names
    from tcidm_core.perception.hands.pipeline import KEYPOINT_SOURCES

    valid = hand_names(registry)
    hand_list = _names(hands, valid, "--hands", valid)
    task_list = _names(tasks, list(TASKS), "--tasks", list(TASKS))
    sources = _names(keypoints, list(KEYPOINT_SOURCES), "--keypoints", list(KEYPOINT_SOURCES))
    if scenes < 1:
        raise ConfigError(f"--scenes {scenes}: give at least 1")
    first = fresh_first_seed() if first_seed is None else first_seed
    seeds = _seeds(first, scenes)
    jobs = [(t, s, hand_list, sources, width, height, str(out)) for t in task_list for s in seeds]
    start = time.perf_counter()
    if (workers or 1) > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            rows = list(pool.map(run_scene, *zip(*jobs)))
    else:
        rows = []
        for job in jobs:
            rows.append(run_scene(*job))
            print(
                f"  scene {job[0]} {job[1]}: {time.perf_counter() - start:.0f} s", file=sys.stderr
            )
    scene_s = time.perf_counter() - start
    sequences: dict[str, list[np.ndarray]] = {}
    perceived = [r["keypoints"] for r in rows if r["keypoints"] is not None]
    if perceived:
        sequences["mediapipe"] = perceived
    sequences["open/close"] = list(open_close_sequences())
    retarget = [
        row for h in hand_list for row in retargeter_rows(hand_embodiment(registry, h), sequences)
    ]
    out.mkdir(parents=True, exist_ok=True)
    results = {
        "hands": hand_list, "tasks": task_list, "keypoints": sources, "seeds": seeds,
        "size": f"{width}x{height}", "scenes_s": scene_s,
        "scenes": [{k: v for k, v in r.items() if k != "keypoints"} for r in rows],
        "retargeters": retarget,
    }  # fmt: skip
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    scene_rows, scene_checks = scene_table(rows, hand_list, task_list, sources)
    retarget_rows, retarget_checks = retarget_table(retarget, hand_list)
    lines = [
        f"Hands benchmark: {scenes} randomized scene(s) per task, seeds {seeds[0]}-{seeds[-1]} "
        f"(--first-seed {first}), {width}x{height}, keypoints {','.join(sources)}; "
        f"{scene_s:.0f} s of scenes",
        "",
        *scene_rows,
        "",
        *retarget_rows,
        "",
        *scene_checks,
        *retarget_checks,
        "",
        "per scene (task seed: detected %, kp err wrist mm, wrist mm; per hand mediapipe/oracle "
        "success):",
    ]
    for r in rows:
        runs = " ".join(
            f"{h} " + "/".join("ok" if v.get("success") else "x" for v in per.values())
            for h, per in r["runs"].items()
        )
        lines.append(
            f"  {r['task']} {r['seed']}: {_fmt(r.get('detection_rate', np.nan) * 100, '.0f')} %, "
            f"{_fmt(r.get('kp_wrist_mm', np.nan))}, {_fmt(r.get('wrist_mm', np.nan))}; {runs}"
        )
    return "\n".join(lines + [f"results: {out / 'results.json'}"])
