"""Whole-arm silhouette tracking in joint space through a video without per-frame depth.

Each frame's joints come from the joint fit (`arm_fit.py`) weighed against the joint filter's
prediction (`joint_filter.py`); the fit's information updates the filter. A frame whose tool
lines agree with less than `ArmOptions.seen_share` of their usual weight is extrapolated (the
links alone place the arm); while the tool is lost, a search from several joint starts
re-acquires it. The colour models learn each frame's colours at confirmed poses only.

Frames: TCP poses in the base frame (m); joints in rad.
"""

from __future__ import annotations

import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.solve.arm_fit import ArmJointFit
from tcidm_core.perception.solve.arm_lines import ArmFrame
from tcidm_core.perception.solve.arm_options import ArmOptions
from tcidm_core.perception.solve.depth_term import DepthMeasurement
from tcidm_core.perception.solve.joint_filter import JointFilter
from tcidm_core.perception.solve.silhouette import SilhouetteRefiner
from tcidm_core.perception.solve.tool_model import ToolModel
from tcidm_core.perception.tracking.tracker import ToolTracker


class ArmSilhouetteRefiner(ArmJointFit):
    """Per-tool state of the joint-space silhouette fit through a video: the joint fit
    (`ArmJointFit`: the model, colour models, contour bias and static occluders), the joint
    filter (the arm's joints, their velocities and covariance) and whether the tool is seen."""

    def __init__(
        self,
        embodiment: Embodiment,
        tool: str,
        tool_models: list[ToolModel],
        camera: PinholeCamera,
        q0: np.ndarray,
        level: int,
        rgb0: np.ndarray,
        depth0_m: np.ndarray,
        options: ArmOptions | None = None,
        band_px: float = 10.0,
        rate: float = 0.1,
        dt_s: float = 1 / 30,
    ) -> None:
        super().__init__(
            embodiment,
            tool,
            tool_models,
            camera,
            q0,
            level,
            rgb0,
            depth0_m,
            options,
            band_px,
            rate,
        )
        o = self.options
        self.filter = JointFilter(self.q, dt_s, o.accel_rad_s2, o.velocity0_rad_s)
        self.status = "measured"
        """How the last `refine` placed the tool: measured, reacquired or extrapolated (its
        own lines agreed with less than `ArmOptions.seen_share` of their usual weight)."""
        self.q_measured = self.q.copy()
        self.lost_frames = 0
        self.levels: list[float] = []
        """The fitted effector level (fractional, `ArmModel.set`) of every `refine` so far."""
        self.tool_weight: float | None = None
        """The tool's agreeing line weight (px^-2) in measured frames (a running mean from the
        first fitted frame: frame 0's own colours, learnt on it, would agree too well)."""

    def _fit_frame(
        self,
        tracker: ToolTracker,
        frame: ArmFrame,
        uv: np.ndarray,
        q_start: np.ndarray,
        q_prior: np.ndarray,
        prior_info: np.ndarray,
        depth: DepthMeasurement | None,
    ) -> np.ndarray:
        """The joints fitted to one frame from `q_start`; sets the tracker's effector level."""
        if self.options.opening_sd_m is not None:
            q = self.fit(
                q_start, self.opening, frame, uv, tracker.anchor, q_prior, prior_info, depth
            )
            tracker.level = int(round(self.opening))
            if self.arm.level_spacing_m > 0:
                levels = np.arange(self.arm.level_opening_m.size)
                tracker.opening_fit_m = float(
                    np.interp(self.opening, levels, self.arm.level_opening_m)
                )
            return q
        q = q_start  # the level that best explains the posterior, one level a frame
        for _ in range(2):
            q = self.fit(q, tracker.level, frame, uv, tracker.anchor, q_prior, prior_info, depth)
            self.arm.set(q, tracker.level)
            T = self.arm.T_base_tcp()
            if not SilhouetteRefiner.choose_level(tracker, T, frame.posterior):
                break
        return q

    def _reacquisition_starts(self, q_pred: np.ndarray) -> list[np.ndarray]:
        """Joint starts for re-acquiring a lost tool: the last measured joints, and the
        prediction with each of the three wrist joints turned by +-`reacquire_rad`."""
        starts = [self.q_measured.copy()]
        for j in range(max(0, q_pred.size - 3), q_pred.size):
            for sign in (-1.0, 1.0):
                q = q_pred.copy()
                q[j] += sign * self.options.reacquire_rad
                starts.append(np.clip(q, self.arm.lower, self.arm.upper))
        return starts

    def smoothed_poses(self) -> np.ndarray:
        """The TCP poses (k, 4, 4, base frame) of every `refine` so far from the joints smoothed
        over the whole sequence (`JointFilter.smoothed`)."""
        q_smooth = self.filter.smoothed()
        out = np.empty((len(self.levels), 4, 4))
        for k, (q, level) in enumerate(zip(q_smooth, self.levels)):
            self.arm.set(np.clip(q, self.arm.lower, self.arm.upper), level)
            out[k] = self.arm.T_base_tcp()
        self.arm.set(self.q, self.levels[-1] if self.levels else 0)
        return out

    def refine(
        self, tracker: ToolTracker, rgb: np.ndarray, depth: DepthMeasurement | None = None
    ) -> np.ndarray:
        """This frame's TCP pose (4x4, base frame) from the joint fit (with this frame's `depth`
        when there is one); sets the tracker's effector level (and opening) to the fit's, and the
        colour model learns this frame's colours at the fitted pose."""
        q_pred, info_pred = self.filter.predict()
        q_pred = np.clip(q_pred, self.arm.lower, self.arm.upper)
        self.arm.set(q_pred, self.opening)
        frame = self.frame(rgb)
        uv = tracker.uv.astype(np.float64)
        lost = self.status == "extrapolated"
        opening0 = self.opening
        q = self._fit_frame(tracker, frame, uv, q_pred, q_pred, info_pred, depth)
        if self.tool_weight is None:  # the first frame after frame 0, where the tool is seen
            self.tool_weight = self.tool_agreement
        measured = self.seen and self.tool_agreement >= self.options.seen_share * self.tool_weight
        self.lost_frames = self.lost_frames + 1 if lost else 0
        search = lost and (measured or self.lost_frames % self.options.reacquire_every == 1)
        if search and self.tool_agreement < self.tool_weight:
            best = (self.tool_agreement + 1e-3 * self.agreement, q, self.opening)
            for start in self._reacquisition_starts(q_pred):
                self.opening = opening0
                q_try = self._fit_frame(tracker, frame, uv, start, q_pred, 0.1 * info_pred, depth)
                score = self.tool_agreement + 1e-3 * self.agreement
                if score > best[0]:
                    best = (score, q_try, self.opening)
            _, q, self.opening = best
            self.arm.set(q, self.opening)
            self.fit(q, self.opening, frame, uv, tracker.anchor, q, info_pred, depth)
            measured = (
                self.seen and self.tool_agreement >= self.options.seen_share * self.tool_weight
            )
        if measured:
            self.status = "reacquired" if lost else "measured"
            self.tool_weight += 0.1 * (self.tool_agreement - self.tool_weight)
            self.q_measured = q.copy()
        else:  # the tool is not seen: its lines carry nothing, the links still place the arm
            self.status = "extrapolated"
            self.opening = opening0
            q = self.fit(
                q_pred,
                opening0,
                frame,
                uv[:0],
                tracker.anchor[:0],
                q_pred,
                info_pred,
                depth,
                tool_lines=False,
            )
        self.arm.set(q, self.opening)
        self.filter.update(q_pred, q, self.options.line_info * self.info if self.seen else None)
        if self.status == "reacquired":
            self.filter.stop(self.options.velocity0_rad_s)
        elif self.status == "extrapolated":
            self.filter.v *= 0.7  # the motion must not run away unseen
            self.filter.record()
        self.levels.append(self.opening)
        self.q = q
        if self.status != "extrapolated":  # colours read at an unconfirmed pose would mislead
            self.learn(rgb)
        return self.arm.T_base_tcp()
