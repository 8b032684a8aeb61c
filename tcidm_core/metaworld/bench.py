"""`tcidm bench metaworld`: Meta-World's own success for the expert, oracle replay and tcidm.

Per episode (task, seed, camera): Meta-World's scripted expert solves the task while it is
filmed (`film.py`); then, each in a fresh environment of the same seed, through the same plugin
(`sawyer_metaworld`) and tracking controller (`replay.py`):
- `oracle`: the true TCP trajectory and gripper state at the video's frames;
- `tcidm`: the ToolPlan perceived from the video with the embodiment's perception settings;
- `paper`: the paper-faithful perception variant (`solver = "topk"`) on the same bundle;
- `franka_oracle`, `franka_tcidm`: the oracle and the `tcidm` plan executed by the Franka +
  2F-85 in the task's scene with the Sawyer removed (`cross.py`, `cross_replay.py`).
Each perceived plan's TCP error against the truth is reported (mean over frames, cm / deg).
Each executed joint plan is collision-checked (`collisions.py`: self, Meta-World's table, the
bundle's frame 0): `{method}_collisions` (colliding waypoints, the worst pair and its depth in
mm), `collision_s` the episode's time spent on it.
Episodes are independent: `run_episode(spec)` is a picklable top-level function over
`EpisodeSpec`s, run in this process (`--workers 1`, the default) or as Ray tasks
(`tcidm_core.parallel`: a local Ray of `--workers` CPUs, or a cluster with `--address`).
"""

from __future__ import annotations

import dataclasses
import json
import time
import traceback
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.geometry import rotation_angle_rad
from tcidm_core.metaworld.env import CAMERAS
from tcidm_core.metaworld.film import (
    DEFAULT_DEPTH_MODEL,
    DEPTH_MODES,
    FilmOptions,
    T_hand_tcp,
    film_expert,
)
from tcidm_core.metaworld.replay import replay_plan
from tcidm_core.metaworld.report import METHODS, VIDEO_METHODS, format_table, plot
from tcidm_core.metaworld.tasks import difficulty, parse_tasks
from tcidm_core.render.depth_conditions import DEPTH_CONDITIONS

EMBODIMENT = "sawyer_metaworld"
CROSS_EMBODIMENT = "franka_2f85"


@dataclass(frozen=True)
class EpisodeSpec:
    """One benchmark episode; `out_dir` receives its bundle (or ground truth) and plans."""

    task: str
    seed: int
    camera: str
    depth: str
    out_dir: str
    methods: tuple[str, ...] = METHODS
    width: int = 480
    height: int = 480
    overrides: tuple[str, ...] = ()
    """`--set KEY=VALUE` overrides of the Sawyer plugin's config (not of the Franka's)."""
    depth_model: str = DEFAULT_DEPTH_MODEL
    """The relative-depth stand-in of `depth` "rel" (a name of `DEPTH_CONDITIONS`)."""


@lru_cache(maxsize=4)
def _embodiment(overrides: tuple[str, ...] = ()) -> Embodiment:
    from tcidm_core.registry import load_registry

    return load_registry().create(EMBODIMENT, overrides=list(overrides))


@lru_cache(maxsize=1)
def _cross_embodiment() -> Embodiment:
    from tcidm_core.registry import load_registry

    return load_registry().create(CROSS_EMBODIMENT)


def run_episode(spec: EpisodeSpec) -> dict[str, Any]:
    """Film the expert, replay the truth and the perceived plans; a failure is recorded in
    `error` (with the traceback's last line), never raised."""
    start = time.perf_counter()
    row: dict[str, Any] = {**dataclasses.asdict(spec), "level": difficulty(spec.task)}
    try:
        row.update(_episode(spec))
    except Exception as exc:  # one failed episode must not stop the others
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=3)
    row["wall_s"] = time.perf_counter() - start
    return row


def _episode(spec: EpisodeSpec) -> dict[str, Any]:
    from tcidm_core.metaworld.collisions import check_plan, episode_scene
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.perception.settings import perception_settings
    from tcidm_core.render.ground_truth import GroundTruth
    from tcidm_core.tool_plan import ToolPlan

    robot = _embodiment(spec.overrides)
    out = Path(spec.out_dir)
    video = any(m in (*VIDEO_METHODS, "franka_tcidm") for m in spec.methods)
    options = FilmOptions(
        camera=spec.camera,
        width=spec.width,
        height=spec.height,
        depth=spec.depth,
        video=video,
        depth_model=spec.depth_model,
    )
    expert = film_expert(robot, spec.task, spec.seed, out / "bundle", options)
    row: dict[str, Any] = {"expert": expert.success, "expert_step": expert.success_step}
    truth = GroundTruth.load(out / "bundle")
    bundle = load_bundle(out / "bundle") if video else None
    t0 = time.perf_counter()
    moved = truth.scene.get("moved_objects_m")
    scene = episode_scene(spec.task, spec.seed, robot, bundle, moved)
    row["collision_s"] = time.perf_counter() - t0

    def check(method: str, joint_plan: Any, tool_plan: Any, T_base: Any = None) -> None:
        """`{method}_collisions` of the row (`collisions.check_plan`), its time in `collision_s`."""
        t = time.perf_counter()
        target = robot if T_base is None else _cross_embodiment()
        row[f"{method}_collisions"] = check_plan(target, joint_plan, tool_plan, scene, T_base)
        row["collision_s"] += time.perf_counter() - t

    T_ht = T_hand_tcp(robot)
    tool = truth.tool
    stroke = robot.gripper_stroke_m(tool) or 1.0
    from tcidm_core.effector import GripperState

    if {"oracle", "franka_oracle"} & set(spec.methods):
        plan = ToolPlan.single(
            tool,
            truth.times,
            truth.T_base_tcp,
            GripperState.from_metres(np.clip(truth.aperture_m, 0.0, stroke), stroke),
        )
        if "oracle" in spec.methods:
            rep = replay_plan(robot, spec.task, spec.seed, plan, truth.q[0], T_ht)
            row.update(_replay_row("oracle", rep))
            check("oracle", rep.joint_plan, plan)
        if "franka_oracle" in spec.methods:
            row.update(_cross("franka_oracle", spec, plan, check))
    if not video:
        return row
    assert bundle is not None
    base = perception_settings(robot.config.table("perception"))
    variants = {"tcidm": base, "paper": dataclasses.replace(base, solver="topk")}
    for method, settings in variants.items():
        cross = method == "tcidm" and "franka_tcidm" in spec.methods
        if method not in spec.methods and not cross:
            continue
        t0 = time.perf_counter()
        result = perceive(bundle, robot, settings)
        row[f"{method}_perceive_s"] = time.perf_counter() - t0
        result.plan.save(out / f"tool_plan_{method}.json")
        T = result.plan.tools[0].T_base_tcp
        row[f"{method}_err_cm"] = float(
            100 * np.linalg.norm(T[:, :3, 3] - truth.T_base_tcp[:, :3, 3], axis=1).mean()
        )
        row[f"{method}_err_deg"] = float(np.mean(_angle_deg(T, truth.T_base_tcp)))
        if cross:
            row.update(_cross("franka_tcidm", spec, result.plan, check))
        if method in spec.methods:
            q0 = bundle.q0 if bundle.q0 is not None else robot.home_q
            rep = replay_plan(robot, spec.task, spec.seed, result.plan, q0, T_ht)
            row.update(_replay_row(method, rep))
            check(method, rep.joint_plan, result.plan)
    return row


def _cross(method: str, spec: EpisodeSpec, plan: Any, check: Any) -> dict[str, Any]:
    """The Franka's columns; `check(method, joint_plan, plan, T_world_base)` adds its check."""
    from tcidm_core.metaworld.cross import T_world_base
    from tcidm_core.metaworld.cross_replay import cross_row, execute_cross

    ex = execute_cross(_cross_embodiment(), spec.task, spec.seed, plan)
    check(method, ex.joint_plan, plan, T_world_base())
    return cross_row(method, ex)


def _replay_row(method: str, rep: Any) -> dict[str, Any]:
    ex = rep.execution
    return {
        method: ex.success,
        f"{method}_step": ex.success_step,
        f"{method}_track_mm": float(ex.tcp_err_m.mean() * 1e3) if ex.tcp_err_m.size else None,
        f"{method}_unreachable": rep.unreachable,
    }


def _angle_deg(T: np.ndarray, T_ref: np.ndarray) -> np.ndarray:
    return np.rad2deg(rotation_angle_rad(T, T_ref))


def episode_specs(
    tasks: list[str],
    seeds: list[int],
    cameras: list[str],
    depth: str,
    out: Path,
    methods: tuple[str, ...] = METHODS,
    overrides: tuple[str, ...] = (),
    depth_model: str = DEFAULT_DEPTH_MODEL,
) -> list[EpisodeSpec]:
    for cam in cameras:
        if cam not in CAMERAS:
            raise ConfigError(f"--cameras: unknown camera {cam!r}; valid: {list(CAMERAS)}")
    if depth not in DEPTH_MODES:
        raise ConfigError(f"--depth {depth!r}; valid: {list(DEPTH_MODES)}")
    if depth_model not in DEPTH_CONDITIONS:
        raise ConfigError(f"--depth-model {depth_model!r}; valid: {list(DEPTH_CONDITIONS)}")
    label = depth if depth == "f0" else f"{depth}_{depth_model}"
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise ConfigError(f"--methods: unknown {unknown}; valid: {list(METHODS)}")
    return [
        EpisodeSpec(
            task,
            seed,
            cam,
            depth,
            str(out / f"{task}_s{seed}_{cam}_{label}"),
            methods,
            overrides=tuple(overrides),
            depth_model=depth_model,
        )
        for task in tasks
        for seed in seeds
        for cam in cameras
    ]


def run_episodes(
    specs: list[EpisodeSpec], workers: int = 1, address: str | None = None
) -> list[dict[str, Any]]:
    """`run_episode` over `specs`, in order: in this process for `workers` <= 1 without an
    `address`, else one Ray task each; a crashed worker is recorded in the episode's `error`."""
    from tcidm_core.parallel import map_tasks

    labels = [f"{s.task} seed {s.seed} {s.camera}" for s in specs]
    results = map_tasks(
        run_episode,
        specs,
        labels=labels,
        workers=max(workers, 1),
        address=address,
        progress="episodes",
        serial=workers <= 1 and address is None,
    )
    rows = []
    for spec, res in zip(specs, results, strict=True):
        if res.ok and res.value is not None:
            rows.append(res.value)
            continue
        row: dict[str, Any] = {**dataclasses.asdict(spec), "level": difficulty(spec.task)}
        row["error"] = f"{res.error.type}: {res.error.message}" if res.error else "no result"
        rows.append(row)
    return rows


def parse_seeds(text: str) -> list[int]:
    """`0`, `0,1,2` or `0-4`."""
    try:
        if "-" in text.strip("-"):
            lo, hi = (int(v) for v in text.split("-"))
            return list(range(lo, hi + 1))
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--seeds {text!r}: expected N, N,M,... or N-M") from None


def run(
    tasks: str,
    seeds: str,
    cameras: str,
    depth: str,
    methods: str,
    workers: int,
    out: Path,
    address: str | None = None,
    overrides: tuple[str, ...] = (),
    depth_model: str = DEFAULT_DEPTH_MODEL,
) -> str:
    """The benchmark: episodes, then `results.json`, `table.md` and `success.png` in `out`;
    `overrides`: `KEY=VALUE` settings of the Sawyer plugin (`--set`)."""
    method_list = tuple(m.strip() for m in methods.split(",") if m.strip())
    if overrides:
        _embodiment(tuple(overrides))  # a bad key or value fails here, not in every episode
    specs = episode_specs(
        parse_tasks(tasks),
        parse_seeds(seeds),
        [c.strip() for c in cameras.split(",") if c.strip()],
        depth,
        out / "episodes",
        method_list,
        overrides,
        depth_model,
    )
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows = run_episodes(specs, workers, address)
    wall = time.perf_counter() - start
    (out / "results.json").write_text(json.dumps(rows, indent=2, default=str) + "\n")
    header = (
        f"Meta-World bench: tasks {tasks}, seeds {seeds}, cameras {cameras}, depth {depth}"
        + (f" ({depth_model})" if depth == "rel" else "")
        + ", "
        + (f"--set {' '.join(overrides)}, " if overrides else "")
        + f"{len(specs)} episodes in {wall:.0f} s "
        f"({address or (f'{workers} Ray worker(s)' if workers > 1 else 'serial')})\n"
    )
    table = header + "\n" + format_table(rows, method_list)
    (out / "table.md").write_text(table + "\n")
    plot(rows, method_list, out / "success.png")
    return f"{table}\n\nresults: {out / 'results.json'}, plot: {out / 'success.png'}"
