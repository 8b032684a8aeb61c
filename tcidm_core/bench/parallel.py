"""`tcidm bench parallel`: episodes per minute on Ray with 1 vs 2 workers (and in-process).

An episode is a scripted pick-and-place on the embodiment (IK + MuJoCo physics, no video) with the
cube and target drawn from the episode's seed: CPU-bound, deterministic, independent. All modes
run the same episodes; the bench checks that their results are identical. A plain process pool
(`concurrent.futures`, no Ray) runs them with 1 and 2 processes too: its speed-up is what the
machine itself gives two CPU-bound processes (shared caches, memory bandwidth, a virtual
machine's CPUs), the ceiling for Ray's.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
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


def _pool_timed(specs: list[EpisodeSpec], processes: int) -> tuple[float, list[dict[str, Any]]]:
    """Wall seconds and results of `specs` in a fresh pool of `processes` spawned processes,
    each warmed up (imports, robot build) before the clock starts."""
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=processes, mp_context=context) as pool:
        list(pool.map(pick_place_episode, specs[:processes]))
        start = time.perf_counter()
        values = list(pool.map(pick_place_episode, specs))
        return time.perf_counter() - start, values


def run(
    embodiment: str,
    episodes: int,
    first_seed: int = 0,
    address: str | None = None,
    repeats: int = 2,
) -> str:
    """Time `episodes` episodes in-process once, then on Ray with 1 and 2 workers alternately,
    `repeats` times each (the best run counts: the machine is shared); the table."""
    if episodes < 2 or repeats < 1:
        raise TcidmError(f"--episodes {episodes}, --repeats {repeats}: expected >= 2 and >= 1")
    load_start = os.getloadavg()[0]
    specs = [EpisodeSpec(embodiment, first_seed + k) for k in range(episodes)]
    _robot(embodiment)  # in-process: build the robot before the clock starts, like a warm worker
    runs: dict[str, list[tuple[float, list[TaskResult[Any]]]]] = {
        "in-process (serial)": [_timed(specs, serial=True, progress="serial")],
        "ray, 1 worker": [],
        "ray, 2 workers": [],
    }
    start = time.perf_counter()
    with ray_session(workers=2, address=address):
        started_s = time.perf_counter() - start
        start = time.perf_counter()
        _timed(specs[:2], workers=2, progress="warm-up")  # each worker imports and builds once
        warm_s = time.perf_counter() - start
        for _ in range(repeats):
            for workers, mode in ((1, "ray, 1 worker"), (2, "ray, 2 workers")):
                runs[mode].append(_timed(specs, workers=workers, progress=mode))
    pools: dict[str, list[tuple[float, list[dict[str, Any]]]]] = {
        "process pool, 1 process": [],
        "process pool, 2 processes": [],
    }
    for _ in range(repeats):
        for processes, mode in ((1, "process pool, 1 process"), (2, "process pool, 2 processes")):
            pools[mode].append(_pool_timed(specs, processes))
    reference = _outcomes(runs["in-process (serial)"][0][1])
    same = all(_outcomes(results) == reference for r in runs.values() for _, results in r)
    same = same and all(
        [{k: v for k, v in value.items() if k != "cpu_s"} for value in values] == reference
        for timed in pools.values()
        for _, values in timed
    )
    one_worker_s = min(wall_s for wall_s, _ in runs["ray, 1 worker"])
    lines = [
        f"Parallel episodes: {episodes} scripted pick-and-place episodes on {embodiment} "
        f"(seeds {first_seed}..{first_seed + episodes - 1}, IK + MuJoCo, no video)",
        f"Ray {'joined ' + address if address else 'local, 2 CPUs'}: started in {started_s:.1f} s, "
        f"worker warm-up (imports, robot build) {warm_s:.1f} s, both outside the timings; "
        f"1 and 2 workers alternate, {repeats} run(s) each, the best counts",
        f"load average (1 min) of the machine: {load_start:.1f} before, "
        f"{os.getloadavg()[0]:.1f} after",
        "",
        "| mode | wall s (best) | episodes/min | vs ray 1 worker | cores used | every run, s |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for mode, timed in runs.items():
        wall_s, results = min(timed, key=lambda run: run[0])
        cpu_s = sum(float((r.value or {})["cpu_s"]) for r in results)
        lines.append(
            f"| {mode} | {wall_s:.1f} | {episodes / wall_s * 60:.1f} | "
            f"{one_worker_s / wall_s:.2f}x | {cpu_s / wall_s:.2f} | "
            f"{', '.join(f'{w:.1f}' for w, _ in timed)} |"
        )
    for mode, pool_timed in pools.items():
        wall_s, values = min(pool_timed, key=lambda run: run[0])
        cpu_s = sum(float(v["cpu_s"]) for v in values)
        lines.append(
            f"| {mode} | {wall_s:.1f} | {episodes / wall_s * 60:.1f} | "
            f"{one_worker_s / wall_s:.2f}x | {cpu_s / wall_s:.2f} | "
            f"{', '.join(f'{w:.1f}' for w, _ in pool_timed)} |"
        )
    ray_gain = one_worker_s / min(w for w, _ in runs["ray, 2 workers"])
    pool_gain = min(w for w, _ in pools["process pool, 1 process"]) / min(
        w for w, _ in pools["process pool, 2 processes"]
    )
    successes = sum(bool(v["success"]) for v in reference)
    lines += [
        "",
        f"2 vs 1: Ray {ray_gain:.2f}x, the plain process pool {pool_gain:.2f}x (the machine's own "
        f"ceiling for two CPU-bound processes): Ray reaches {ray_gain / pool_gain:.0%} of it",
        "cores used: the episodes' CPU seconds over the wall seconds (2 = both cores busy)",
        f"task success {successes}/{episodes}; results identical in every run: "
        f"{'yes' if same else 'NO'}",
    ]
    return "\n".join(lines)
