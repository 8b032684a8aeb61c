"""Plan bundle -> `ToolPlan`: the geometry-grounded branch of TC-IDM.

Per tool: a mask from the tool's own model at its known frame-0 pose, Lucas-Kanade tracks with a
forward-backward check (re-seeded every frame inside the eroded predicted mask), 3D lifting, a
robust rigid solve of the absolute TCP pose against each track's TCP-frame anchor (Kabsch with
RANSAC when depth exists at frame t, PnP against the anchors otherwise), then model-based
point-to-plane refinement against the depth of frame t (`depth_steps.py`); without per-frame
depth, the whole arm's silhouette fitted in joint space from `q0` (`arm_silhouette.py`), or the
tool's own silhouette. Variants for the benchmark (`depth_steps.py`): `solver="topk"` is the
paper-faithful chain (top-K rigid tracks, per-step Kabsch, the frame-0 scale/shift applied to
every frame); `solver="centroid"` is a 2D-tracker baseline.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tcidm_core.effector import NoEffector
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import BundleError, JointMismatchError, UnknownToolError
from tcidm_core.heads.aperture import estimate_aperture
from tcidm_core.ik.base import pose_errors
from tcidm_core.perception.backends import apply_depth_backend, frame0_mask, point_tracker
from tcidm_core.perception.bundle import PlanBundle
from tcidm_core.perception.depth.alignment import (
    DepthSource,
    as_seen_by_first_camera,
    moving_cameras,
)
from tcidm_core.perception.depth.imaging import to_gray
from tcidm_core.perception.depth_steps import baseline_step, refine_with_depth
from tcidm_core.perception.settings import (
    DEPTH_MODES,
    SOLVERS,
    PerceptionSettings,
    perception_settings,
)
from tcidm_core.perception.solve.arm_depth import ArmDepthFit
from tcidm_core.perception.solve.arm_options import ArmOptions, line_steps_px
from tcidm_core.perception.solve.arm_silhouette import ArmSilhouetteRefiner
from tcidm_core.perception.solve.depth_term import DepthMeasurement
from tcidm_core.perception.solve.silhouette import SilhouetteRefiner
from tcidm_core.perception.solve.tool_model import ToolModel, articulated_models
from tcidm_core.perception.tracking.refinement import refine_edges
from tcidm_core.perception.tracking.tracker import ToolTrace, ToolTracker
from tcidm_core.registry import ComponentEntry
from tcidm_core.tool_plan import ToolPlan, ToolTrack

__all__ = [
    "PerceptionResult",
    "PerceptionSettings",
    "perceive",
    "perception_settings",
    "moving_cameras",
    "SOLVERS",
    "DEPTH_MODES",
]


@dataclass
class PerceptionResult:
    plan: ToolPlan
    traces: dict[str, ToolTrace]
    ms_per_frame: float
    warnings: list[str]
    effector_heads: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per tool: which effector head ran (source, encoder, weights) and its ms per frame."""

    def report(self) -> dict[str, Any]:
        tools = {}
        for t in self.plan.tools:
            trace = self.traces[t.name]
            statuses = t.status or ()
            tools[t.name] = {
                "valid_frames": int(t.valid.sum()),
                **{
                    f"{kind}_frames": [k for k, v in enumerate(statuses) if v == kind]
                    for kind in ("held", "extrapolated", "reacquired")
                },
                "residual_mm_mean": float(np.nanmean(t.residual_m) * 1e3),
                "tracked_points_mean": float(np.mean(trace.n_tracks)),
                "inliers_mean": float(np.mean(trace.n_inliers)),
            }
        return {
            "frames": self.plan.n_frames,
            "tools": tools,
            "ms_per_frame": self.ms_per_frame,
            "effector_heads": self.effector_heads,
            "warnings": self.warnings,
        }


FK_TOLERANCE = (0.005, 3.0)
"""How far (m, deg) a bundle's `T_base_tcp0` may lie from the forward kinematics of its `q0`."""


def _check_consistent(T_given: np.ndarray, T_fk: np.ndarray, what: str, robot: str) -> None:
    d_m, d_rad = pose_errors(T_given, T_fk)
    d_deg = float(np.degrees(d_rad))
    tol_m, tol_deg = FK_TOLERANCE
    if d_m > tol_m or d_deg > tol_deg:
        raise BundleError(
            f"meta.json {what} lies {d_m * 1e3:.1f} mm / {d_deg:.1f} deg from the forward "
            f"kinematics of q0 on {robot} (at most {tol_m * 1e3:g} mm / {tol_deg:g} deg): "
            "q0 and T_base_tcp0 disagree"
        )


def initial_poses(bundle: PlanBundle, embodiment: Embodiment) -> dict[str, np.ndarray]:
    """Frame-0 TCP pose per tool: from `T_base_tcp0`, else forward kinematics of `q0`."""
    tools = list(embodiment.config.tools)
    if bundle.q0 is not None:
        if bundle.joint_names and tuple(bundle.joint_names) != embodiment.joint_names:
            raise JointMismatchError(
                f"meta.json joint_names {list(bundle.joint_names)} do not match "
                f"{embodiment.name}'s joints {list(embodiment.joint_names)}"
            )
        embodiment.check_q(bundle.q0, "meta.json q0")
    poses: dict[str, np.ndarray] = {}
    given = bundle.T_base_tcp0
    if "" in given and len(tools) == 1:
        given = {tools[0]: given[""]}
    for what, names in (("T_base_tcp0", given), ("effector0", bundle.effector0)):
        if "" in names and len(tools) > 1:
            raise UnknownToolError(
                f"meta.json {what}: one value for {embodiment.name}'s {len(tools)} tools; "
                f"expected an object keyed by tool name {tools}"
            )
        unknown = sorted(set(names) - set(tools) - {""})
        if unknown:
            raise UnknownToolError(
                f"meta.json {what}: unknown tool(s) {unknown}; {embodiment.name}'s tools are "
                f"{tools}"
            )
    fk = embodiment.fk(bundle.q0) if bundle.q0 is not None else {}
    for tool in tools:
        if tool in given and tool in fk:
            _check_consistent(given[tool], fk[tool], f"T_base_tcp0[{tool!r}]", embodiment.name)
        if tool in given:
            poses[tool] = given[tool]
        elif tool in fk:
            poses[tool] = fk[tool]
    if not poses:
        raise JointMismatchError(
            "meta.json gives neither T_base_tcp0 nor q0: the tool's frame-0 pose is unknown"
        )
    return poses


def perceive(
    bundle: PlanBundle,
    embodiment: Embodiment,
    settings: PerceptionSettings | None = None,
    progress: Callable[[int], None] | None = None,
    backends: Mapping[str, ComponentEntry] | None = None,
) -> PerceptionResult:
    """Recover every tool's TCP trajectory (base frame) from a plan bundle.

    `settings`: default, the embodiment's `[perception]` table (with its `--set` overrides).
    `backends`: perception backends by "role:name" (default: those the plugins register).
    """
    if settings is None:
        settings = perception_settings(embodiment.config.table("perception"))
    bundle = apply_depth_backend(
        bundle, settings.depth, settings.backend_options.get(settings.depth, {}), backends
    )
    poses0 = initial_poses(bundle, embodiment)
    camera = bundle.camera
    if bundle.camera_poses is not None and settings.depth_fit != "frame0":
        # Frame t's pixels no longer see frame 0's background: fit scale/shift once (the paper).
        settings = dataclasses.replace(settings, depth_fit="frame0")
    depth_src = DepthSource(bundle, settings)
    cameras = None
    if bundle.camera_poses is not None:
        cameras = moving_cameras(camera, bundle.camera_poses, depth_src.frame0_scale())
    external = point_tracker(
        bundle,
        settings.tracker,
        settings.tracker_window,
        settings.backend_options.get(settings.tracker, {}),
        backends,
    )
    trackers = {}
    for tool, T0 in poses0.items():
        stroke = embodiment.gripper_stroke_m(tool)
        state0 = bundle.effector0.get(tool) or bundle.effector0.get("") or {}
        aperture0 = float(state0.get("aperture", 1.0)) * stroke if stroke else None
        models = (
            articulated_models(embodiment, tool)
            if settings.articulated
            else [ToolModel(embodiment, tool)]
        )
        tracker = ToolTracker(tool, models, camera, T0, bundle.depth0_m, settings, aperture0)
        tracker.mask0 = frame0_mask(
            bundle,
            settings.mask,
            settings.backend_options.get(settings.mask, {}),
            tracker.visible_mask(T0, bundle.depth0_m),
            backends,
        )
        trackers[tool] = tracker
    n = bundle.n_frames
    out_T = {tool: np.empty((n, 4, 4)) for tool in trackers}
    valid = {tool: np.zeros(n, dtype=bool) for tool in trackers}
    status = {tool: ["measured"] * n for tool in trackers}
    residual = {tool: np.zeros(n) for tool in trackers}
    gray0 = to_gray(bundle.frames[0])
    prev = gray0
    silhouettes: dict[str, SilhouetteRefiner] = {}
    arms: dict[str, ArmSilhouetteRefiner] = {}
    arm_frames: dict[str, list[int]] = {}
    warnings: list[str] = []
    use_arm = not depth_src.per_frame or settings.arm_fusion
    if settings.refine and settings.frame0_refine == "arm" and use_arm:
        if bundle.q0 is None or cameras is not None:
            why = "no q0 in meta.json" if bundle.q0 is None else "the camera moves"
            warnings.append(
                f"frame0_refine = 'arm' needs q0 and a static camera ({why}): the tool's own "
                "silhouette is fitted instead"
            )
        else:
            hold = settings.hold_orientation_sd_deg
            arm_options = ArmOptions(
                accel_rad_s2=settings.arm_accel_sd_rad_s2,
                opening_sd_m=settings.arm_opening_sd_m,
                colour_bins=settings.arm_colour_bins,
                hold_rotation_sd_rad=float(np.radians(hold)) if hold > 0 else None,
                lines=dataclasses.replace(
                    ArmOptions.lines, steps_px=line_steps_px(settings.arm_first_step_px)
                ),
            )
            for tool, tr in trackers.items():
                arms[tool] = ArmSilhouetteRefiner(
                    embodiment,
                    tool,
                    tr.models,
                    camera,
                    bundle.q0,
                    tr.level,
                    bundle.frames[0],
                    bundle.depth0_m,
                    arm_options,
                    dt_s=1.0 / bundle.fps,
                )
    arm_fits: dict[str, ArmDepthFit] = {}
    if settings.refine and settings.arm_depth and depth_src.per_frame and not arms:
        if bundle.q0 is not None and cameras is None:
            for tool, tr in trackers.items():
                arm_fits[tool] = ArmDepthFit(
                    embodiment, tool, tr.models, camera, bundle.q0, seed=settings.seed
                )
    start = time.perf_counter()
    for t in range(n):
        gray = to_gray(bundle.frames[t])
        moving = np.zeros(gray.shape, dtype=bool)
        for tr in trackers.values():
            x0, y0, x1, y1 = tr.roi(margin=40 * tr.scale)
            moving[y0:y1, x0:x1] = True
        focus = np.mean([tr.T[:3, 3] for tr in trackers.values()], axis=0)
        depth, fit = depth_src.metric(t, gray, gray0, moving, camera.project(focus[None])[0][0])
        measurement = (
            DepthMeasurement(
                depth,
                depth_src.sigma_rel,
                corr_px=depth_src.corr_px,
                frame_corr=depth_src.frame_corr,
            )
            if depth is not None and t > 0
            else None
        )
        if cameras is not None:
            for tr in trackers.values():
                tr.camera = cameras[t]
        for tool, tr in trackers.items():
            tr.trace.depth_scale_shift.append(fit)
            if t == 0:
                tr.aperture_m.append(tr.opening_m)
                tr.reseed(gray, tr.T, depth)
                out_T[tool][0], valid[tool][0] = tr.T, True
                tr.trace.n_tracks.append(tr.uv.shape[0])
                tr.trace.n_inliers.append(tr.uv.shape[0])
                tr.trace.tracks_uv.append(tr.uv.copy())
                continue
            if external is None:
                tr.track(prev, gray)
            else:
                tr.apply_tracks(*external.step(t, tr.uv))
            tr.trace.n_tracks.append(tr.uv.shape[0])
            if settings.solver == "robust":
                # With the arm fit, tracks are lifted on the fitted model, not on the depth
                # (whose correlated error would bend their anchors and so the fit).
                T, res, n_inl, ok = tr.solve(None if tool in arms else depth)
                if settings.refine and tool in arms:
                    T = arms[tool].refine(tr, bundle.frames[t], measurement)
                    arm_frames.setdefault(tool, []).append(t)
                    status[tool][t] = arms[tool].status
                    ok = arms[tool].status != "extrapolated"
                elif settings.refine and depth is not None:
                    T, ok, res = refine_with_depth(
                        tr, T if ok else None, depth, settings, arm_fits.get(tool)
                    )
                elif settings.refine and settings.frame0_refine != "edges":
                    if tool not in silhouettes:
                        silhouettes[tool] = SilhouetteRefiner(tr, bundle.frames[0])
                    T = silhouettes[tool].refine(tr, T if ok else tr.predict(), bundle.frames[t])
                elif settings.refine:
                    T, _ = refine_edges(tr, T if ok else tr.predict(), gray)
            else:
                T, res, n_inl, ok = baseline_step(tr, depth, settings)
            if ok or settings.solver == "robust":  # robust: T is the fallback when not ok
                tr.T_prev, tr.T = tr.T, T
                tr.unconfirmed = 0 if ok else tr.unconfirmed + 1
            out_T[tool][t], valid[tool][t], residual[tool][t] = tr.T, ok, res
            if not ok and status[tool][t] == "measured":
                status[tool][t] = "held"
            tr.trace.n_inliers.append(n_inl)
            tr.aperture_m.append(tr.opening_m)
            tr.trace.tracks_uv.append(tr.uv.copy())
            if tool in arms:  # anchored on the fitted model; occluders from frame 0's scene
                tr.reseed(gray, tr.T, None, arms[tool].static_depth_m)
            else:
                tr.reseed(gray, tr.T, depth)
        prev = gray
        if progress is not None:
            progress(1)
    for tool, frames in arm_frames.items():
        if settings.smooth_arm:
            out_T[tool][frames] = arms[tool].smoothed_poses()
    ms = 1e3 * (time.perf_counter() - start) / n
    tracks = []
    heads: dict[str, dict[str, Any]] = {}
    for tool in trackers:
        for kind in ("held", "extrapolated", "reacquired"):
            frames = [k for k, v in enumerate(status[tool]) if v == kind]
            if frames:
                warnings.append(f"tool {tool!r}: {len(frames)} of {n} frames {kind}: {frames}")
        residual_m = np.nan_to_num(residual[tool], nan=0.0)
        T_seen = out_T[tool] if cameras is None else as_seen_by_first_camera(cameras, out_T[tool])
        # The arm's silhouette fit measures the opening at every frame too (ArmOptions).
        measured = depth_src.per_frame or tool in arms
        effector, heads[tool], head_warnings = _effector(
            bundle, embodiment, tool, T_seen, trackers[tool].aperture_m, measured
        )
        warnings += head_warnings
        tracks.append(
            ToolTrack(tool, out_T[tool], valid[tool], residual_m, effector, tuple(status[tool]))
        )
    plan = ToolPlan(fps=bundle.fps, times=bundle.times, tools=tuple(tracks))
    traces = {t: tr.trace for t, tr in trackers.items()}
    return PerceptionResult(plan, traces, ms, warnings, heads)


def _effector(
    bundle: PlanBundle,
    embodiment: Embodiment,
    tool: str,
    T_base_tcp: np.ndarray,
    aperture_m: list[float],
    measured: bool,
) -> tuple[Any, dict[str, Any], list[str]]:
    """The effector state of `tool` from the head its embodiment's config chooses;
    `T_base_tcp` as frame 0's camera (`bundle.camera`) would see the tool."""
    if embodiment.gripper_stroke_m(tool) is None:
        return NoEffector(), {"source": "none"}, []
    return estimate_aperture(bundle, embodiment, tool, T_base_tcp, np.asarray(aperture_m), measured)
