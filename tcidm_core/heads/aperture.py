"""Gripper aperture per frame from the head the embodiment's `[effector]` table chooses.

- `learned`: the `GripperHead` on aligned crops of the video at the perceived TCP poses.
- `geometric`: the articulated tool-model fit of the perception branch (finger opening that best
  explains the tool's depth pixels, or the arm silhouette fit's opening with frame-0 depth); without
  such a per-frame measurement it holds frame 0.
- `fused`: both, weighed by what each sees (`tcidm_core.heads.fusion`); with depth at frame 0
  only and no arm fit it is the learned head.
- `scripted`: the bundle's own `ground_truth.npz` (rendered bundles only; for tests).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tcidm_core.effector import GripperState
from tcidm_core.errors import ConfigError, MissingFileError
from tcidm_core.geometry import pose_errors
from tcidm_core.heads.config import SOURCES, GripperHeadConfig
from tcidm_core.heads.fusion import closing_axis_visibility, fuse_apertures
from tcidm_core.heads.timing import align_to_rest, rest_mask

if TYPE_CHECKING:
    from tcidm_core.embodiment import Embodiment
    from tcidm_core.heads.gripper_head import GripperHead
    from tcidm_core.perception.bundle import PlanBundle


def median5(values: np.ndarray) -> np.ndarray:
    """Running median over 5 frames (edges repeated): removes single-frame outliers, no lag."""
    padded = np.pad(values, 2, mode="edge")
    return np.median(np.lib.stride_tricks.sliding_window_view(padded, 5), axis=1)


@lru_cache(maxsize=8)
def _load_head(path: str, encoder: str, checkpoint: str) -> GripperHead:
    from tcidm_core.heads.gripper_head import GripperHead

    head = GripperHead.load(path, {"checkpoint": checkpoint} if checkpoint else None)
    if head.info.encoder != encoder:
        raise ConfigError(
            f"[effector].encoder = {encoder!r}, but the weights {path} were trained with the "
            f"{head.info.encoder!r} encoder; set encoder = {head.info.encoder!r} or other weights"
        )
    return head


def head_weights(config: GripperHeadConfig, embodiment: Embodiment, tool: str) -> Path:
    """The weights file: `[effector].weights`, else the one the plugin ships for `tool`."""
    if config.weights:
        path = Path(config.weights).expanduser()
        if not path.is_file():
            raise MissingFileError(f"[effector].weights: no such file {path}")
        return path
    shipped = embodiment.gripper_head_weights(tool)
    if shipped is None or config.encoder != "hog":
        raise ConfigError(
            f"[effector].weights: {embodiment.name} ships no {config.encoder} gripper-head "
            f"weights for tool {tool!r}; train some (`tcidm train gripper-head`) and set the path"
        )
    return shipped


def load_gripper_head(config: GripperHeadConfig, embodiment: Embodiment, tool: str) -> GripperHead:
    path = head_weights(config, embodiment, tool)
    return _load_head(str(path.resolve()), config.encoder, config.checkpoint)


@dataclass(frozen=True)
class ApertureInputs:
    """What an aperture source reads: the bundle, the robot, the tool's name, its perceived
    `T_base_tcp` (N, 4, 4; as frame 0's camera sees it), the arm / tool-model fit's opening per
    frame (m; `fitted_ok`: whether it was measured at every frame)."""

    bundle: PlanBundle
    embodiment: Embodiment
    tool: str
    T_base_tcp: np.ndarray
    fitted_aperture_m: np.ndarray
    fitted_ok: bool


def estimate_aperture(
    bundle: PlanBundle,
    embodiment: Embodiment,
    tool: str,
    T_base_tcp: np.ndarray,
    fitted_aperture_m: np.ndarray,
    depth_per_frame: bool,
) -> tuple[GripperState, dict[str, Any], list[str]]:
    """(state, what ran, warnings) for a gripper `tool` along its perceived `T_base_tcp`."""
    stroke = embodiment.gripper_stroke_m(tool)
    if stroke is None:
        raise ConfigError(f"{embodiment.name}: tool {tool!r} is not a gripper")
    config = embodiment.config.gripper_head
    info: dict[str, Any] = config.describe()
    warnings: list[str] = []
    n = bundle.n_frames
    start = time.perf_counter()
    fitted = np.asarray(fitted_aperture_m, dtype=np.float64)
    fitted_ok = depth_per_frame and fitted.shape == (n,) and bool(np.all(np.isfinite(fitted)))
    source = embodiment.config.aperture_source
    if source is None and config.source not in SOURCES:
        raise ConfigError(
            f"[effector].source: {config.source!r} is not a built-in source {list(SOURCES)} and "
            "no plugin's source was resolved for it (build the robot with Registry.create)"
        )
    if source is not None:
        inputs = ApertureInputs(bundle, embodiment, tool, T_base_tcp, fitted, fitted_ok)
        aperture_m, extra, source_warnings = source(inputs)
        aperture_m = np.asarray(aperture_m, dtype=np.float64)
        if aperture_m.shape != (n,) or not np.all(np.isfinite(aperture_m)):
            raise ConfigError(
                f"[effector].source {config.source!r}: returned an aperture of shape "
                f"{aperture_m.shape} (finite: {bool(np.all(np.isfinite(aperture_m)))}); expected "
                f"({n},) finite metres"
            )
        info.update(extra)
        warnings += list(source_warnings)
        state = GripperState.from_metres(aperture_m, stroke)
    elif config.source in ("learned", "fused"):
        head = load_gripper_head(config, embodiment, tool)
        aperture = median5(head.predict(bundle.frames, bundle.camera, T_base_tcp))
        info["weights"] = str(head.path)
        if config.source == "fused" and fitted_ok:
            visibility = closing_axis_visibility(bundle.camera, T_base_tcp)
            aperture = fuse_apertures(aperture, median5(fitted) / stroke, visibility)
        elif config.source == "fused":
            warnings.append(
                f"tool {tool!r}: the fused head needs depth at every frame for its geometric "
                "part; the aperture is the learned head's alone"
            )
        state = GripperState.from_metres(aperture * stroke, stroke)
    elif config.source == "scripted":
        from tcidm_core.render.ground_truth import FILENAME, GroundTruth

        gt_path = bundle.path / FILENAME
        if not gt_path.is_file():
            raise MissingFileError(
                f"[effector].source = 'scripted' reads the bundle's {FILENAME}, which "
                f"{bundle.path} lacks (only rendered bundles have it; it is for tests)"
            )
        gt = GroundTruth.load(gt_path)
        state = GripperState.from_metres(gt.aperture_m[:n], stroke)
        warnings.append(f"tool {tool!r}: aperture from the bundle's ground truth (scripted)")
    elif fitted_ok:
        state = GripperState.from_metres(median5(fitted), stroke)
    else:
        state0 = bundle.effector0.get(tool) or bundle.effector0.get("") or {"aperture": 1.0}
        held = float(state0.get("aperture", 1.0)) * stroke
        state = GripperState.from_metres(np.full(n, held), stroke)
        warnings.append(
            f"tool {tool!r}: the geometric head needs depth at every frame; aperture held "
            "from frame 0 (use source = 'learned')"
        )
    if config.source != "scripted" and config.held_check and _camera_moves(bundle):
        warnings.append(
            f"tool {tool!r}: held_check skipped: the bundle's camera_poses move, and the check "
            "compares what is between the fingers with a static scene"
        )
    elif config.source != "scripted" and config.held_check:
        state, info["held"], held_warnings = _held(
            state, bundle, embodiment, tool, T_base_tcp, stroke
        )
        warnings += [f"tool {tool!r}: {w}" for w in held_warnings]
    if config.source != "scripted" and config.rest_align_s > 0.0:
        state, info["timing"], timing_warnings = _timed(
            state, T_base_tcp, bundle.fps, config, stroke
        )
        warnings += [f"tool {tool!r}: {w}" for w in timing_warnings]
    info["ms_per_frame"] = 1e3 * (time.perf_counter() - start) / max(n, 1)
    return state, info, warnings


def _timed(
    state: GripperState,
    T_base_tcp: np.ndarray,
    fps: float,
    config: GripperHeadConfig,
    stroke_m: float,
) -> tuple[GripperState, dict[str, Any], list[str]]:
    """`state` with its late transitions moved into the tool's rests (`heads.timing`), what
    moved (frames) and the head's own aperture before, for `report.json`."""
    before = np.asarray(state.aperture, dtype=np.float64)
    aligned, moves = align_to_rest(before, T_base_tcp, fps, config.rest_align_s)
    info = {
        "moved": [{"from_frame": a, "to_frame": b} for a, b in moves],
        "aperture_before": [round(float(v), 4) for v in before],
    }
    warnings = [
        f"grip change read at frame {a} while the tool moved; moved to frame {b}, in the rest "
        "before it"
        for a, b in moves
    ]
    return GripperState.from_metres(aligned * stroke_m, stroke_m), info, warnings


def _camera_moves(bundle: PlanBundle) -> bool:
    """Whether the bundle's per-frame camera poses (if any) move by over 1 mm or 0.1 deg."""
    poses = bundle.camera_poses
    if poses is None or len(poses) < 2:
        return False
    dp, dr = pose_errors(poses, np.broadcast_to(poses[0], poses.shape))
    return bool(np.max(dp) > 1e-3 or np.max(dr) > np.deg2rad(0.1))


def _held(
    state: GripperState,
    bundle: PlanBundle,
    embodiment: Embodiment,
    tool: str,
    T_base_tcp: np.ndarray,
    stroke: float,
) -> tuple[GripperState, dict[str, Any], list[str]]:
    """`state` corrected where the video shows the gap between the fingers moving with the tool
    (held) or staying (empty) while the tool moves (`tcidm_core.heads.held`), what was judged per
    motion, and a warning per corrected motion."""
    from tcidm_core.heads.held import GapBox, apply_held, carry, held_evidence, motions
    from tcidm_core.perception.solve.tool_model import ToolModel

    open_tool = ToolModel(embodiment, tool, stroke)
    rest = rest_mask(T_base_tcp, bundle.fps)
    evidence = held_evidence(
        bundle.frames,
        bundle.camera,
        T_base_tcp,
        bundle.fps,
        GapBox.for_stroke(stroke),
        lambda T: open_tool.mask(bundle.camera, T),
        bundle.depth0_m,
        rest,
    )
    before = np.asarray(state.aperture, dtype=np.float64)
    aperture, judged = apply_held(before, carry(before, motions(rest, evidence)))
    info = {
        "aperture_before": [round(float(v), 4) for v in before],
        "motions": [
            {
                "start": m.start,
                "end": m.end,
                "state": m.state,
                "scored": m.scored,
                "changed": m.changed,
                "carried": m.carried,
            }
            for m in judged
        ],
    }
    warnings = [
        f"frames {m.start}-{m.end - 1}: "
        + ("unseen, and the head reads no grip change from a motion where " if m.carried else "")
        + "what is between the fingers "
        + (
            "moved with the tool; the aperture read open there is set closed"
            if m.state == "held"
            else "stayed while the tool moved; the aperture read closed there is set open"
        )
        + f" ({m.changed} frames)"
        for m in judged
        if m.changed
    ]
    return GripperState.from_metres(aperture * stroke, stroke), info, warnings
