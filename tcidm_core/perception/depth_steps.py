"""A tool's pose at one frame from that frame's metric depth (H, W m; base frame poses), for
the paths `perceive` hands off: the refinement of the robust solver (the tool model's, or the
arm's joint fit while the tracks are gone), and the benchmark's baselines (`solver="topk"`,
`solver="centroid"`)."""

from __future__ import annotations

import numpy as np

from tcidm_core.perception.depth.imaging import sample_at
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.arm_depth import ArmDepthFit
from tcidm_core.perception.solve.rigid import apply, kabsch, rigid_top_k
from tcidm_core.perception.tracking.multistart import refine_multistart
from tcidm_core.perception.tracking.tracker import ToolTracker


def refine_with_depth(
    tr: ToolTracker,
    T_tracks: np.ndarray | None,
    depth: np.ndarray,
    settings: PerceptionSettings,
    arm: ArmDepthFit | None,
) -> tuple[np.ndarray, bool, float]:
    """This frame's pose from the depth: the tool's own refinement (`refine_multistart`), or,
    while its tracks are gone, the arm's joint fit when the depth confirms the arm. The arm
    follows every pose confirmed from the tracks."""
    if arm is not None and T_tracks is None:
        T = arm.fit(depth, tr.level)
        if arm.support >= settings.arm_depth_support:
            tr.choose_level(T, depth)
            return T, True, 0.0
    T, ok, res = refine_multistart(tr, T_tracks, depth, settings)
    if arm is not None and ok and T_tracks is not None:
        arm.follow(T, tr.level)
    return T, ok, res


def baseline_step(
    tr: ToolTracker, depth: np.ndarray | None, settings: PerceptionSettings
) -> tuple[np.ndarray, float, int, bool]:
    """Paper-faithful chained top-K Kabsch, or the centroid-only 2D-tracker baseline."""
    if depth is None or tr.uv.shape[0] < 3:
        return tr.T, np.nan, 0, False
    z = sample_at(depth, tr.uv.astype(np.float64))
    ok = z > 0
    x = tr.camera.to_base(tr.camera.backproject(tr.uv[ok].astype(np.float64), z[ok]))
    prev_x = apply(tr.T, tr.anchor[ok])  # anchors hold the previous frame's observations
    if settings.solver == "centroid":
        T = tr.T.copy()
        T[:3, 3] += x.mean(0) - prev_x.mean(0)
        res = 0.0
        n_inl = int(ok.sum())
    else:
        idx = rigid_top_k(prev_x, x, settings.top_k)
        dT = kabsch(prev_x[idx], x[idx])
        T = dT @ tr.T
        res = float(np.sqrt(np.mean(np.sum((apply(dT, prev_x[idx]) - x[idx]) ** 2, 1))))
        n_inl = len(idx)
    tr.uv = tr.uv[ok]
    tr.anchor = apply(np.linalg.inv(T), x)  # re-anchor: each step is relative to the last
    return T, res, n_inl, True
