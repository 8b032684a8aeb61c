"""`tcidm bench parallel`: episodes per minute on Ray with 1 vs 2 workers (and in-process).

An episode is a scripted pick-and-place on the embodiment (IK + MuJoCo physics, no video) with the
cube and target drawn from the episode's seed: CPU-bound, deterministic, independent. All modes
run the same episodes; the bench checks that their results are identical.
"""

from __future__ import annotations

import functools
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.parallel import TaskResult, map_tasks, ray_session


@dataclass(frozen=True)
class EpisodeSpec:
    embodiment: str
    seed: int


@functools.lru_cache(maxsize=4)
def _robot(name: str) -> Embodiment:
    """One embodiment per worker process (built on its first episode)."""
    from tcidm_core.registry import load_registry

    return load_registry().create(name)


def pick_place_episode(spec: EpisodeSpec) -> dict[str, Any]:
    """One scripted pick-and-place; cube / target xy (m, base frame) and cube yaw from `seed`."""
    from tcidm_core.demos.pick_place import PickPlaceTask, run_pick_place

    cpu_start_s = time.process_time()
    rng = np.random.default_rng(spec.seed)
    task = PickPlaceTask(
        cube_xy=(float(rng.uniform(0.45, 0.55)), float(rng.uniform(-0.2, -0.1))),
        target_xy=(float(rng.uniform(0.4, 0.5)), float(rng.uniform(0.15, 0.25))),
        cube_yaw_rad=float(rng.uniform(-0.4, 0.4)),
    )
    outcome = run_pick_place(_robot(spec.embodiment), task)
    return {
        "success": bool(outcome.success),
        "final_error_m": outcome.final_error_m,
        "lifted_m": outcome.lifted_m,
        "cpu_s": time.process_time() - cpu_start_s,
    }


def _outcomes(results: list[TaskResult[Any]]) -> list[dict[str, Any]]:
    """The deterministic part of each result (all but the CPU time)."""
    return [{k: v for k, v in (r.value or {}).items() if k != "cpu_s"} for r in results]


def _timed(specs: list[EpisodeSpec], **kwargs: Any) -> tuple[float, list[TaskResult[Any]]]:
    start = time.perf_counter()
    results = map_tasks(
        pick_place_episode, specs, labels=[f"seed {s.seed}" for s in specs], **kwargs
    )
    failed = [r for r in results if not r.ok]
    if failed:
        error = failed[0].error
        raise TcidmError(
            f"bench parallel: {len(failed)} episode(s) failed, e.g. {failed[0].label}: "
            f"{error.one_line() if error else '?'}"
        )
    return time.perf_counter() - start, results


def run(embodiment: str, episodes: int, first_seed: int = 0, address: str | None = None) -> str:
    """Time `episodes` episodes in-process, then on Ray with 1 and 2 workers; the table."""
    if episodes < 2:
        raise TcidmError(f"--episodes {episodes}: expected >= 2")
    load_start = os.getloadavg()[0]
    specs = [EpisodeSpec(embodiment, first_seed + k) for k in range(episodes)]
    _robot(embodiment)  # in-process: build the robot before the clock starts, like a warm worker
    rows: list[tuple[str, float, list[TaskResult[Any]]]] = []
    rows.append(("in-process (serial)", *_timed(specs, serial=True, progress="serial")))
    start = time.perf_counter()
    with ray_session(workers=2, address=address):
        started_s = time.perf_counter() - start
        start = time.perf_counter()
        _timed(specs[:2], workers=2, progress="warm-up")  # each worker imports and builds once
        warm_s = time.perf_counter() - start
        for workers in (1, 2):
            rows.append(
                (f"ray, {workers} worker(s)", *_timed(specs, workers=workers, progress=None))
            )
    reference = _outcomes(rows[0][2])
    same = all(_outcomes(results) == reference for _, _, results in rows)
    one_worker_s = rows[1][1]
    lines = [
        f"Parallel episodes: {episodes} scripted pick-and-place episodes on {embodiment} "
        f"(seeds {first_seed}..{first_seed + episodes - 1}, IK + MuJoCo, no video)",
        f"Ray {'joined ' + address if address else 'local, 2 CPUs'}: started in {started_s:.1f} s, "
        f"worker warm-up (imports, robot build) {warm_s:.1f} s, both outside the timings",
        "",
        f"load average (1 min) of the shared machine: {load_start:.1f} before, "
        f"{os.getloadavg()[0]:.1f} after",
        "",
        "| mode | wall s | episodes/min | vs ray 1 worker | cores used (episode CPU s / wall s) |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, wall_s, results in rows:
        cpu_s = sum(float((r.value or {})["cpu_s"]) for r in results)
        lines.append(
            f"| {name} | {wall_s:.1f} | {episodes / wall_s * 60:.1f} | "
            f"{one_worker_s / wall_s:.2f}x | {cpu_s / wall_s:.2f} |"
        )
    successes = sum(bool(r.value["success"]) for r in rows[0][2] if r.value)
    lines += [
        "",
        f"task success {successes}/{episodes}; results identical in every mode: "
        f"{'yes' if same else 'NO'}",
    ]
    return "\n".join(lines)
