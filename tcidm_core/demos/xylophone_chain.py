"""The xylophone chain: plan video of a scripted performance -> perception of both mallets ->
`Embodiment.solve` -> MuJoCo execution -> onsets scored against the intended notes.

Writes into `out`: `bundle/` (the plan video), `tool_plan.json`, `joint_plan.npz`,
`execution.mp4` (the replay from the bundle's camera), `side_by_side.mp4` (plan | execution),
`timeline.png` (intended vs detected notes per bar) and `report.json`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from tcidm_core.demos.collisions import check_xylophone_plan
from tcidm_core.demos.melody import Note, score_onsets
from tcidm_core.demos.xylophone import Performance, play, strike_plan, xylophone_scene
from tcidm_core.demos.xylophone_bundle import (
    XyloRenderOptions,
    default_camera,
    render_xylophone_bundle,
)
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError, TcidmError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import PerceptionResult, perceive, perception_settings
from tcidm_core.render.scene import CAMERA
from tcidm_core.sim.side_by_side import side_by_side
from tcidm_core.sim.xylophone import Xylophone

TARGETS = {"f1_min": 0.95, "median_onset_error_ms_max": 30.0}


def xylophone_of(embodiment: Embodiment) -> Xylophone:
    xylo = getattr(embodiment, "xylophone", None)
    if not isinstance(xylo, Xylophone):
        raise ConfigError(
            f"{embodiment.name} has no xylophone workcell; use an embodiment that plays one "
            "(e.g. ur5_dual_mallets)"
        )
    return xylo


def head_radius_of(embodiment: Embodiment) -> float:
    radius = getattr(embodiment, "mallet_head_radius_m", None)
    if not isinstance(radius, float):
        raise ConfigError(f"{embodiment.name} does not carry mallets (mallet_head_radius_m)")
    return radius


@dataclass
class XylophoneOutcome:
    notes: tuple[Note, ...]
    expert: Performance
    perception: PerceptionResult
    joint_plan: JointPlan
    execution: Performance
    score: dict[str, Any]
    perception_error_mm: dict[str, dict[str, float]]
    timings_s: dict[str, float]
    expert_unreachable: list[int]
    collisions: dict[str, Any] | None = None
    """`report.json`'s `collisions` (`demos.collisions.check_xylophone_plan`); None: not checked."""

    @property
    def success(self) -> bool:
        s = self.score
        return bool(
            s["f1"] >= TARGETS["f1_min"]
            and s["median_abs_onset_error_ms"] <= TARGETS["median_onset_error_ms_max"]
            and s["wrong_bar_hits"] == 0
            and self.execution.contacts["arm_arm_steps"] == 0
            and sum(self.execution.violations.values()) == 0
        )

    def report(self) -> dict[str, Any]:
        jp = self.joint_plan
        return {
            "success": self.success,
            "targets": {**TARGETS, "wrong_bar_hits": 0, "arm_arm_contacts": 0, "violations": 0},
            "score": self.score,
            "expert_score": score_onsets(self.notes, self.expert.played),
            "expert_unreachable_waypoints": self.expert_unreachable,
            "intended": [{"time_s": n.time_s, "note": n.note, "tool": n.tool} for n in self.notes],
            "played": [
                {"time_s": o.time_s, "note": o.note, "speed_m_s": o.speed_m_s}
                for o in self.execution.onsets
            ],
            "contacts": self.execution.contacts,
            "limit_violations": self.execution.violations,
            "ik": {
                "waypoints": jp.n_waypoints,
                "unreachable": jp.unreachable_waypoints.tolist(),
                "pos_err_mm_max": float(jp.ik_pos_err_m.max() * 1e3),
            },
            "collisions": self.collisions,
            "perception": {
                **self.perception.report(),
                "error_vs_render_mm": self.perception_error_mm,
            },
            "sim": self.execution.replay.summary(),
            "timings_s": self.timings_s,
        }


def _gt_errors(bundle: Path, result: PerceptionResult) -> dict[str, dict[str, float]]:
    """Perceived vs rendered TCP positions (mm): mean, max per tool."""
    gt = np.load(bundle / "ground_truth.npz", allow_pickle=False)
    errors = {}
    for track in result.plan.tools:
        key = f"T_base_tcp/{track.name}"
        if key in gt:
            e = np.linalg.norm(track.T_base_tcp[:, :3, 3] - gt[key][:, :3, 3], axis=1) * 1e3
            errors[track.name] = {"mean": float(e.mean()), "max": float(e.max())}
    return errors


def run_xylophone_from_video(
    embodiment: Embodiment,
    notes: Sequence[Note],
    out: Path,
    width: int = 640,
    height: int = 480,
    seed: int = 0,
    video: bool = True,
    plan_embodiment: Embodiment | None = None,
    instruction: str = "play the notes on the xylophone",
) -> XylophoneOutcome:
    """The whole chain for `notes`; `plan_embodiment` (default: `embodiment`) is the robot in the
    plan video. Writes every output into `out` (created)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seen = plan_embodiment or embodiment
    xylo = xylophone_of(embodiment)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    # The expert is rendered at the video's frame rate: the imagined plan, not a robot command.
    expert = seen.solve(
        strike_plan(seen, xylophone_of(seen), notes, head_radius_of(seen)),
        seen.home_q,
        retime=False,
    )
    if expert.reachable.mean() < 0.9:
        raise TcidmError(
            f"the scripted performance is unreachable for {seen.name} at "
            f"{int((~expert.reachable).sum())} of {expert.n_waypoints} waypoints, e.g. "
            f"{expert.unreachable_waypoints.tolist()[:10]}"
        )
    options = XyloRenderOptions(width=width, height=height, seed=seed)
    camera = default_camera(width, height, xylo)
    bundle_dir, expert_perf = render_xylophone_bundle(
        seen, xylophone_of(seen), expert, out / "bundle", options, instruction, camera
    )
    timings["render"] = time.perf_counter() - start
    start = time.perf_counter()
    bundle = load_bundle(bundle_dir)
    result = perceive(bundle, seen, perception_settings(seen.config.table("perception")))
    result.plan.save(out / "tool_plan.json")
    timings["perception"] = time.perf_counter() - start
    start = time.perf_counter()
    q0 = bundle.q0 if seen is embodiment else None
    joint_plan = embodiment.solve(result.plan, q0=q0)
    joint_plan.save(out / "joint_plan.npz")
    timings["ik"] = time.perf_counter() - start
    start = time.perf_counter()
    collisions = check_xylophone_plan(
        embodiment, xylo, seen, xylophone_of(seen), bundle, result.plan, joint_plan
    )
    timings["collision_check"] = time.perf_counter() - start
    start = time.perf_counter()
    spec = xylophone_scene(embodiment, xylo)
    spec.visual.quality.shadowsize = 2048
    camera.add_to_spec(spec, CAMERA)
    execution = play(
        embodiment,
        xylo,
        joint_plan,
        video_path=out / "execution.mp4" if video else None,
        camera=CAMERA,
        spec=spec,
    )
    timings["execution"] = time.perf_counter() - start
    score = score_onsets(notes, execution.played)
    if video:
        side_by_side(
            bundle_dir / "video.mp4",
            out / "execution.mp4",
            out / "side_by_side.mp4",
            result.plan.fps,
            labels=("plan video", "execution (MuJoCo)"),
        )
    write_timeline(out / "timeline.png", xylo, notes, execution.played, expert_perf.played)
    outcome = XylophoneOutcome(
        tuple(notes),
        expert_perf,
        result,
        joint_plan,
        execution,
        score,
        _gt_errors(bundle_dir, result),
        timings,
        expert.unreachable_waypoints.tolist(),
        collisions,
    )
    (out / "report.json").write_text(json.dumps(outcome.report(), indent=2) + "\n")
    return outcome


def write_timeline(
    path: Path,
    xylo: Xylophone,
    notes: Sequence[Note],
    played: Sequence[tuple[float, str]],
    expert: Sequence[tuple[float, str]] = (),
) -> Path:
    """Note timeline: one row per bar in its colour; intended notes as rings, the executed
    detections as filled dots, the plan video's (expert's) detections as small ticks."""
    rows = list(reversed(xylo.notes))
    t_end = max([n.time_s for n in notes] + [t for t, _ in played] + [0.0]) + 0.5
    left, top, row_h, width = 70, 40, 36, 1100
    height = top + row_h * len(rows) + 50
    img = np.full((height, width, 3), 255, np.uint8)

    def x_of(t: float) -> int:
        return int(left + (width - left - 20) * t / t_end)

    for i, note in enumerate(rows):
        y = top + row_h * i + row_h // 2
        r, g, b, _ = xylo.bar(note).rgba
        colour = (int(b * 255), int(g * 255), int(r * 255))
        cv2.rectangle(img, (8, y - 12), (30, y + 12), colour, -1)
        cv2.putText(img, note, (34, y + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
        cv2.line(img, (left, y), (width - 20, y), (220, 220, 220), 1)
    y_axis = top + row_h * len(rows) + 5
    for k in range(int(t_end / 0.5) + 1):
        x = x_of(0.5 * k)
        cv2.line(img, (x, top), (x, y_axis), (235, 235, 235), 1)
        cv2.putText(
            img,
            f"{0.5 * k:.1f}",
            (x - 10, y_axis + 18),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4,
            (0, 0, 0),
            1,
        )

    def y_of(note: str) -> int:
        return top + row_h * rows.index(note) + row_h // 2

    for n in notes:
        cv2.circle(img, (x_of(n.time_s), y_of(n.note)), 9, (0, 0, 0), 2)
    for t, note in expert:
        cv2.line(img, (x_of(t), y_of(note) - 14), (x_of(t), y_of(note) - 8), (120, 120, 120), 2)
    for t, note in played:
        cv2.circle(img, (x_of(t), y_of(note)), 5, (30, 30, 200), -1)
    legend = (
        "ring: intended   red dot: detected in execution   tick: detected in plan video   time (s)"
    )
    cv2.putText(img, legend, (left, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    if not cv2.imwrite(str(path), img):
        raise TcidmError(f"cannot write {path}")
    return path
