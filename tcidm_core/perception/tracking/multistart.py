"""Re-acquiring a tool against per-frame depth: model refinement from several starts.

The arm_fusion = false path of the per-frame-depth pipeline: each frame's pose is the tool
model's point-to-plane refinement against the aligned depth (`refinement.refine_depth`),
started from the track solve, the motion prediction, the last pose and, while nothing is
confirmed, poses about the prediction; the best-supported plausible result wins. Frames: base
frame, metres.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import cv2
import numpy as np

from tcidm_core.geometry import pose_errors
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.tracking.refinement import refine_depth
from tcidm_core.perception.tracking.tracker import ToolTracker


def refine_multistart(
    tr: ToolTracker, T_tracks: np.ndarray | None, depth: np.ndarray, settings: PerceptionSettings
) -> tuple[np.ndarray, bool, float]:
    """Model refinement from the track solve; when that result is doubtful (little support or
    an implausible jump), also from the motion prediction. Without a track solve (the tracks
    died, e.g. behind an occluder) also from the last pose (the tool may have stopped), and
    while nothing is confirmed (on every `restart_every`-th lost frame) from poses about the
    prediction turned by `restart_rad` and moved by `restart_m`. Keeps the best-supported
    plausible result.

    The refinement's motion prior is the prediction (the last pose for the hold start): it holds
    what an occluded tool's visible part leaves free. Returns (pose, confirmed, residual m). An
    unconfirmed pose is the motion prediction.
    """
    T_pred = tr.predict()
    level = tr.level
    min_support = settings.min_support
    if tr.support_ref is not None:
        min_support = max(min_support, tr.support_ref - settings.max_support_drop)
    best: tuple[float, np.ndarray, float, int] | None = None
    starts = [(T_tracks, T_pred)] if T_tracks is not None else [(T_pred, T_pred), (tr.T, tr.T)]
    if T_tracks is not None:
        starts.append((T_pred, T_pred))
    search = tr.unconfirmed % settings.restart_every == 0  # 12 refinements: not every lost frame
    restarts = ((T, T_pred) for T in _perturbed(T_pred, settings) if search)
    for k, (start, prior) in enumerate(itertools.chain(starts, restarts)):
        if k >= len(starts) and best is not None and best[0] >= 0:
            break  # the restarts are for re-acquisition only
        tr.level = level
        T, res = refine_depth(tr, start, depth, prior)
        support = tr.support
        if tr.choose_level(T, depth):
            T_lvl, res_lvl = refine_depth(tr, T, depth, prior)
            if tr.support >= support - 0.02:  # within the support's frame-to-frame noise
                T, res = T_lvl, res_lvl
            else:  # the new opening explains the depth worse: keep the old one
                tr.level, tr.opening_fit_m, tr.support = level, None, support
        good = (
            np.isfinite(res)
            and res < 0.01
            and tr.support >= min_support
            and _plausible_step(T_pred, T, settings)
        )
        score = tr.support if good else -1.0
        if best is None or score > best[0]:
            best = (score, T, float(res), tr.level)
        if good and tr.support >= 0.6 and T_tracks is not None:
            break  # confidently confirmed from the tracks: no second start needed
    assert best is not None
    score, T, res, tr.level = best
    if score < 0:
        tr.level = level
        return T_pred, False, res
    ref = score if tr.support_ref is None else tr.support_ref
    tr.support_ref = ref + 0.2 * (score - ref)
    return T, True, res


def _perturbed(T: np.ndarray, settings: PerceptionSettings) -> Iterator[np.ndarray]:
    """`T` turned by +-`restart_rad` about each TCP axis, then moved by +-`restart_m` along each
    base axis."""
    for axis in range(3):
        for sign in (1.0, -1.0):
            rvec = np.zeros(3)
            rvec[axis] = sign * settings.restart_rad
            dR, _ = cv2.Rodrigues(T[:3, :3] @ rvec)
            Tp = T.copy()
            Tp[:3, :3] = dR @ T[:3, :3]
            yield Tp
    for axis in range(3):
        for sign in (1.0, -1.0):
            Tp = T.copy()
            Tp[axis, 3] += sign * settings.restart_m
            yield Tp


def _plausible_step(T_pred: np.ndarray, T: np.ndarray, settings: PerceptionSettings) -> bool:
    """Whether `T` is within one frame's plausible motion of the prediction `T_pred`."""
    dp, angle = pose_errors(T_pred, T)
    return bool(dp <= settings.max_step_m and angle <= settings.max_step_rad)
