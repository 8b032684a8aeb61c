"""One frame's joint-space fit of the whole arm's silhouette, for videos without per-frame depth.

A tool 60-100 px across fixes its range along the line of sight poorly from its own silhouette:
0.4 px of edge error is 0.5 cm at 1.3 m, and the error chains from frame to frame. The arm that
carries the tool is several times larger and hangs from a base whose pose in the camera is known
(`T_base_camera`). Fitting the arm's joint positions to the silhouette of everything that arm
moves (links, wrist, tool) gives the tool's range through the kinematic chain, with no drift.

The measurements are those of `silhouette.py` (where the colour posterior puts the contour along
correspondence lines normal to the model's contour; `arm_lines.py`), the tool's point tracks and,
when there is one, the frame's depth (`depth_term.py`). The unknowns are the arm's joint angles
(rad), with each contour generator's Jacobian from MuJoCo, and the effector's opening.
`arm_silhouette.py` carries the fit through a video.

Frames: points in the base frame (m); the camera is OpenCV optical; pixel sizes are for 640 px
wide frames and scale with the width.
"""

from __future__ import annotations

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.depth.imaging import dilate
from tcidm_core.perception.solve.arm_chain import ArmModel, huber_weights
from tcidm_core.perception.solve.arm_lines import ArmFrame, ArmLineReader, ArmLines
from tcidm_core.perception.solve.arm_options import ArmOptions
from tcidm_core.perception.solve.colour_model import ColourModel
from tcidm_core.perception.solve.depth_term import DepthMeasurement, DepthSamples
from tcidm_core.perception.solve.depth_term import normal_equations as depth_normal_equations
from tcidm_core.perception.solve.depth_term import sample_pixels as sample_depth_pixels
from tcidm_core.perception.solve.local_colours import LocalColours
from tcidm_core.perception.solve.projection import SUPERSAMPLE, pixel_jacobian
from tcidm_core.perception.solve.tool_model import ToolModel


class ArmJointFit:
    """The joint-space silhouette fit of one frame: the arm model posed at joints `q`, the colour
    models (the robot against its surroundings, and each body's local histograms; learnt at
    frame 0, blended on), the contour bias at frame 0 and the static occluders' depth
    (`ArmLineReader`)."""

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
    ) -> None:
        self.options = options or ArmOptions()
        self.arm = ArmModel(embodiment, tool, tool_models)
        self.camera = camera
        self.scale = camera.width / 640.0
        self.band_px = band_px * self.scale
        self.rate = rate
        self.q = np.asarray(q0, float)[self.arm.joint_index].copy()
        o = self.options
        self.info = np.zeros((self.q.size, self.q.size))
        """The last fit's information about the joints (rad^-2), before `line_info`."""
        self.seen = False
        """Whether the last fit had contour lines."""
        self.depth_used = 0
        """Depth samples the last fit used."""
        self.agreement = 0.0
        self.tool_agreement = 0.0
        """The last fit's weight (px^-2) of the lines that agree with the model (within 1.5
        line steps): all of them, and the tool's."""
        self.rng = np.random.default_rng(7)
        self.opening = float(level)
        """The last fit's effector level (fractional)."""
        self.arm.set(self.q, level)
        self.R_hold = self.arm.T_base_tcp()[:3, :3].copy()
        """The TCP's orientation at frame 0 (base frame), which `hold_rotation_sd_rad` holds."""
        mask0 = self._full_mask()
        self.colours = ColourModel.from_mask(rgb0, mask0, self.band_px, o.colour_bins)
        local = LocalColours(o.colour_bins, o.local_reach_px * self.scale)
        # Static occluders: frame-0 depth, except where the robot itself was seen (unknown
        # behind it); where the depth lies in front of the posed model, it is the occluder's.
        occ = np.where(depth0_m > 0, depth0_m, np.inf).astype(np.float32)
        seen = mask0 & ~self._in_front(depth0_m, mask0, o.occluder_m)
        occ[dilate(seen, 4 * self.scale)] = np.inf
        self.line_reader = ArmLineReader(self.arm, camera, o, occ, local)
        """The lines of the model as posed now; holds the static occluders' depth."""
        self.static_depth_m = np.where(np.isfinite(occ), occ, 0.0).astype(np.float32)
        """Frame 0's scene without the robot (H, W; m, 0 where the robot hid it): the static
        occluders."""
        for step in self._steps()[1:]:
            self.line_reader.learn_local(rgb0, self.colours, step, 0.5)
        frame = self.frame(rgb0)
        self.bias_px: list[float] = []
        """Per step: the lines' mean offset (px) at frame 0, read as every later frame is."""
        for step in self._steps():
            self.bias_px.append(self._mean_offset(self.line_reader.lines(frame, step), step))

    def _in_front(self, depth_m: np.ndarray, mask: np.ndarray, margin_m: float) -> np.ndarray:
        """(H, W) bool: pixels of the model's silhouette `mask` (as posed now) where `depth_m`
        lies over `margin_m` in front of the model's surface (something hides the robot)."""
        v, u = np.nonzero(mask)
        X, body, _ = self.arm.raycast(self.camera, np.column_stack([u, v]).astype(np.float64))
        _, z_model = self.camera.project(X)
        d = depth_m[v, u]
        front = (body >= 0) & (d > 0) & (d < z_model - margin_m)
        out = np.zeros(mask.shape, dtype=bool)
        out[v[front], u[front]] = True
        return out

    def _mean_offset(self, lines: ArmLines | None, step_px: float) -> float:
        """The lines' weighted mean offset (px; 0 without lines), under the fit's Huber loss
        when `robust_steps` is set (a few reweighting passes from the plain mean)."""
        if lines is None or lines.weight.sum() <= 0:
            return 0.0
        mean = float(np.sum(lines.weight * lines.offset) / lines.weight.sum())
        if self.options.robust_steps is not None:
            for _ in range(5):
                w = lines.weight * huber_weights(
                    lines.offset - mean, self.options.robust_steps * step_px
                )
                mean = float(np.sum(w * lines.offset) / w.sum())
        return mean

    def _steps(self) -> list[float]:
        return [max(0.5, s * self.scale) for s in self.options.lines.steps_px]

    def _full_mask(self) -> np.ndarray:
        """The posed model's pixels (H, W bool): those whose centre it covers, drawn with
        `SUPERSAMPLE` sub-pixels per pixel. The colour models learn from this mask; one drawn
        at pixel resolution takes every pixel the model touches, half a pixel outside its
        outline on average, and put the background's colours there into the robot's
        histogram: the lines read the contour 0.4-1.4 px outside it on a clean render (0.05-0.2
        px from this mask), more than the frame-0 bias (`bias_px`) removed in later frames."""
        cam = self.camera
        full = np.zeros((cam.height, cam.width), bool)
        box = self.arm.box(cam, 2.0)
        if box is None:
            return full
        x0, y0, x1, y1 = box
        n = SUPERSAMPLE**2
        fine = cv2.multiply(self.arm.mask(cam, box, SUPERSAMPLE), n)
        cover = cv2.resize(fine, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        full[y0:y1, x0:x1] = cover > n // 2
        return full

    def frame(self, rgb: np.ndarray) -> ArmFrame:
        """This frame's colours read about the model as posed now (its surroundings are blended
        into the background)."""
        colours = self.colours.with_surroundings(rgb, self._full_mask(), self.band_px)
        posterior = np.full(rgb.shape[:2], 0.5, np.float32)
        box = self.arm.box(self.camera, 2.0 * self.band_px)
        if box is not None:
            x0, y0, x1, y1 = box
            posterior[y0:y1, x0:x1] = colours.posterior(rgb[y0:y1, x0:x1])
        return ArmFrame(colours.bin_image(rgb), colours, posterior)

    def learn(self, rgb: np.ndarray) -> None:
        """Blend this frame's colours, read at the model's pose, into the colour models."""
        self.colours.update(rgb, self._full_mask(), self.band_px, self.rate)
        self.line_reader.learn_local(rgb, self.colours, self._steps()[-1], self.rate)

    def fit(
        self,
        q: np.ndarray,
        level: float,
        frame: ArmFrame,
        tracks_uv: np.ndarray,
        anchors_tcp: np.ndarray,
        q_prior: np.ndarray,
        prior_info: np.ndarray,
        depth: DepthMeasurement | None = None,
        tool_lines: bool = True,
    ) -> np.ndarray:
        """Gauss-Newton on the arm's joints (rad), and on the effector's opening from `level`
        (fractional; also its prior) when `opening_sd_m` is set: contour lines read in
        `frame`, tool tracks (M, 2 px) on their anchors (M, 3, TCP frame), weighed by `line_info`
        against the prediction `q_prior` with information `prior_info` (n, n) rad^-2, and this
        frame's `depth` as a measurement of the arm's surface (`depth_term.py`); without
        `tool_lines` the tool's own lines are left out (it is not seen). Sets `info`
        (the joints' information, the opening marginalised), `seen` and `opening` (level)."""
        o = self.options
        sig = o.lines.track_sigma_px * self.scale
        tcp_body = int(self.arm.model.site_bodyid[self.arm.tcp_site])
        n = q.size
        top = len(self.arm.level_qpos) - 1
        sd_m = o.opening_sd_m if self.arm.level_spacing_m > 0 else None
        a = float(level)
        P = np.zeros((n + 1, n + 1))
        P[:n, :n] = prior_info
        P[n, n] = 1.0 if sd_m is None else (self.arm.level_spacing_m / sd_m) ** 2  # levels^-2
        x_prior = np.r_[q_prior, float(level)]
        self.seen = False
        samples = self._depth_samples(depth) if depth is not None else None
        self.depth_used = 0
        for i, step in enumerate(self._steps()):
            self.arm.set(q, a)
            lines = self.line_reader.lines(frame, step)
            if lines is None:
                break
            self.seen = True
            _, Jp = pixel_jacobian(self.camera, lines.X)
            J = np.zeros((lines.X.shape[0], n + 1))
            J[:, :n] = np.einsum(
                "ni,nij,njk->nk", lines.normals, Jp, self.arm.point_jacobians(lines.X, lines.body)
            )
            if sd_m is not None:  # the opening's column (zero when it is held)
                dX = self.arm.opening_jacobians(lines.X, lines.body, a)
                J[:, n] = np.einsum("ni,nij,nj->n", lines.normals, Jp, dX)
            r = lines.offset - self.bias_px[i]
            w = lines.weight
            if o.robust_steps is not None:
                w = w * huber_weights(r, o.robust_steps * step)
            agree = w * (np.abs(r) < 1.5 * step)
            on_tool = self.arm.tool_body[lines.body]
            self.agreement = float(agree.sum())
            self.tool_agreement = float(agree[on_tool].sum())
            if not tool_lines:
                w = np.where(on_tool, 0.0, w)
            A = (J * w[:, None]).T @ J
            b = (J * w[:, None]).T @ r
            if anchors_tcp.shape[0]:
                T = self.arm.T_base_tcp()
                X = anchors_tcp @ T[:3, :3].T + T[:3, 3]
                proj, Jt = pixel_jacobian(self.camera, X)
                Jt = (Jt @ self.arm.point_jacobians(X, np.full(X.shape[0], tcp_body))).reshape(
                    -1, n
                )
                e = tracks_uv - proj
                hub = np.minimum(1.0, 2.0 * sig / np.maximum(np.linalg.norm(e, axis=1), 1e-9))
                wt = o.track_weight * np.repeat(hub, 2) / sig**2
                A[:n, :n] += (Jt * wt[:, None]).T @ Jt
                b[:n] += (Jt * wt[:, None]).T @ e.reshape(-1)
            if samples is not None and depth is not None:
                X, body, normals = self.arm.raycast(self.camera, samples.uv)
                _, z_model = self.camera.project(X)
                px = np.rint(samples.uv).astype(int)
                static = self.line_reader.occluder_depth[px[:, 1], px[:, 0]]  # frame 0's scene
                hit = (body >= 0) & (static > z_model - o.occluder_m)
                Jd = np.zeros((X.shape[0], 3, n))
                Jd[hit] = self.arm.point_jacobians(X[hit], body[hit])
                Ad, bd, self.depth_used = depth_normal_equations(
                    self.camera, samples, X, normals, hit, Jd, depth
                )
                A[:n, :n] += Ad / o.line_info
                b[:n] += bd / o.line_info
            if o.hold_rotation_sd_rad is not None:
                Ah, bh = self._rotation_hold(o.hold_rotation_sd_rad)
                A[:n, :n] += Ah / o.line_info
                b[:n] += bh / o.line_info
            # The joints' information with the opening marginalised out (Schur complement).
            a_aa = A[n, n] + P[n, n] / o.line_info
            self.info = A[:n, :n] - np.outer(A[:n, n], A[n, :n]) / a_aa
            x = np.r_[q, a]
            dx = np.linalg.solve(o.line_info * A + P, o.line_info * b + P @ (x_prior - x))
            q = np.clip(
                q + np.clip(dx[:n], -o.max_step_rad, o.max_step_rad), self.arm.lower, self.arm.upper
            )
            a = float(np.clip(a + np.clip(dx[n], -0.5, 0.5), 0.0, top))
        self.opening = a
        return q

    def _rotation_hold(self, sd_rad: float) -> tuple[np.ndarray, np.ndarray]:
        """Normal equations (n, n) rad^-2 and (n,) rad^-1 of the TCP's orientation as posed now
        against frame 0's (`R_hold`): the base-frame rotation vector of R_hold R^T, weighed by
        1 / sd_rad^2 about each axis, through the TCP's angular Jacobian."""
        R = self.arm.T_base_tcp()[:3, :3]
        err, _ = cv2.Rodrigues(self.R_hold @ R.T)
        J = self.arm.tcp_jacobian()[3:]
        return J.T @ J / sd_rad**2, J.T @ err.ravel() / sd_rad**2

    def _depth_samples(self, depth: DepthMeasurement) -> DepthSamples | None:
        """The pixels of the model as posed now at which this frame's depth is read."""
        box = self.arm.box(self.camera, 2.0)
        if box is None:
            return None
        return sample_depth_pixels(
            self.arm.mask(self.camera, box),
            box,
            depth,
            self.options.depth_margin_px * self.scale,
            self.options.depth_pixels,
            self.rng,
        )
