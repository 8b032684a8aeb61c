"""Whole-arm silhouette tracking in joint space, for videos without per-frame depth.

A tool 60-100 px across fixes its range along the line of sight poorly from its own silhouette:
0.4 px of edge error is 0.5 cm at 1.3 m, and the error chains from frame to frame. The arm that
carries the tool is several times larger and hangs from a base whose pose in the camera is known
(`T_base_camera`). Fitting the arm's joint positions to the silhouette of everything that arm
moves (links, wrist, tool) gives the tool's range through the kinematic chain, with no drift.

The measurements are those of `silhouette.py` (where the colour posterior puts the contour along
correspondence lines normal to the model's contour), read in each body's local colour histograms
(`local_colours.py`); inner lines cover the contours inside the silhouette where the tool passes
in front of the links or behind them. The unknowns are the arm's joint angles (rad), with each
contour generator's Jacobian from MuJoCo. Lines that a static occluder (seen in the frame-0 depth
in front of the model) or the image border cut are dropped.

Frames: points in the base frame (m); the camera is OpenCV optical; pixel sizes are for 640 px
wide frames and scale with the width.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.depth.imaging import dilate
from tcidm_core.perception.solve.arm_chain import ArmModel, huber_weights
from tcidm_core.perception.solve.colour_model import ColourModel
from tcidm_core.perception.solve.depth_term import DepthMeasurement, DepthSamples
from tcidm_core.perception.solve.depth_term import normal_equations as depth_normal_equations
from tcidm_core.perception.solve.depth_term import sample_pixels as sample_depth_pixels
from tcidm_core.perception.solve.joint_filter import JointFilter
from tcidm_core.perception.solve.local_colours import LocalColours
from tcidm_core.perception.solve.projection import (
    contour_points,
    line_positions,
    pixel_jacobian,
    sample_offsets,
)
from tcidm_core.perception.solve.silhouette import (
    ContourLines,
    SilhouetteOptions,
    SilhouetteRefiner,
)
from tcidm_core.perception.solve.tool_model import ToolModel
from tcidm_core.perception.tracking.tracker import ToolTracker


@dataclass(frozen=True)
class ArmOptions:
    """Line schedule and weights of the arm fit (see `SilhouetteOptions`); `accel_rad_s2`:
    standard deviation of each joint's acceleration in the joint filter (`joint_filter.py`);
    `line_info`: the share of the fit's information (the normal matrix of its contour lines and
    tracks) that the filter takes, since neighbouring lines share their errors;
    `velocity0_rad_s`: the joints' velocity uncertainty at frame 0; `occluder_m`: how far in
    front of the model the frame-0 depth must lie to cut a line; `track_weight`: the tool's point
    tracks against the contour (the tracks hold the pose from frame to frame, but
    their anchors carry the previous frame's error); `supersample`: sub-pixels per pixel of the
    drawn silhouette; `max_step_rad`: largest joint change per Gauss-Newton step;
    `colour_bins`: colour histogram bins per RGB channel (16 merged the dark gripper with the dark
    floor and wall); `local_global_weight`: the global colour model's weight against each body's
    local one (`local_colours.py`; None: the global model alone); `local_reach_px`: how far from
    the contour the local histograms learn; `inner_points`: most lines on the contours inside
    the silhouette, where the tool passes in front of the arm's links or behind them (read in
    local histograms only; 0: none); `robust_steps`: the Huber knee of the contour offsets, in
    line steps (a line that finds the contour farther off, where the colours mislead it, pulls no
    harder than one at the knee; None: least squares); `opening_sd_m`: the effector's opening is
    fitted with the joints, between the model levels (11 mm apart on the 2F-85; fingers 3 mm
    wider than they are roll the fit by 1 deg), against the last frame's opening with this
    standard deviation per frame (m; None: at the model level whose silhouette best explains the
    colour posterior, `SilhouetteRefiner.choose_level`)."""

    supersample: int = 4
    lines: SilhouetteOptions = SilhouetteOptions(steps_px=(4.0, 2.0, 1.0, 1.0), points=600)
    accel_rad_s2: float = 18.0
    line_info: float = 0.1
    velocity0_rad_s: float = 0.6
    occluder_m: float = 0.03
    max_step_rad: float = 0.05
    track_weight: float = 0.1
    colour_bins: int = 64
    local_global_weight: float | None = 1.0
    local_reach_px: float = 4.0
    inner_points: int = 600
    robust_steps: float | None = 0.75
    opening_sd_m: float | None = 0.01
    seen_share: float = 0.15
    """A frame's tool counts as measured when its agreeing line weight is at least this share
    of its running mean over the measured frames."""
    reacquire_rad: float = 0.25
    """Offsets (rad) of the wrist joints' starts in the search that re-acquires a lost tool."""
    reacquire_every: int = 3
    """While the tool is lost, the search runs on every n-th frame (7 fits each time), and on
    the first frame where it is measured again."""
    depth_pixels: int = 300
    """Samples of the arm's surface at which a frame's depth is read (when there is one)."""
    depth_margin_px: float = 4.0
    """Mask erosion (px) before depth look-ups: learned depth smears at silhouettes."""


@dataclass
class ArmFrame:
    """One video frame as the fit reads it: its colour bins (H, W, `ColourModel.bin_image`), the
    colour model with this frame's surroundings blended in, and that model's P(robot | colour)
    (H, W float32; 0.5 away from the model)."""

    bins: np.ndarray
    colours: ColourModel
    posterior: np.ndarray


@dataclass
class _LineGroup:
    """Lines of one kind: contour points (N, 2) px, outward normals (N, 2), generators (N, 3,
    base frame), bodies (N,), local-histogram slots (N,) and the silhouette they belong to
    (supersampled, in the lines' box)."""

    uv: np.ndarray
    n: np.ndarray
    X: np.ndarray
    body: np.ndarray
    slot: np.ndarray
    fine: np.ndarray


@dataclass
class ArmLines(ContourLines):
    """`ContourLines` with the body (N,) that each generator lies on."""

    body: np.ndarray


class ArmSilhouetteRefiner:
    """Per-tool state of the joint-space silhouette fit through a video: the joint filter (the
    arm's joints, their velocities and covariance), the colour models (the robot against its
    surroundings, and each body's local histograms; learnt at frame 0, blended on), the contour
    bias at frame 0 and the static occluders' depth."""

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
        self.options = options or ArmOptions()
        self.arm = ArmModel(embodiment, tool, tool_models)
        self.camera = camera
        self.scale = camera.width / 640.0
        self.band_px = band_px * self.scale
        self.rate = rate
        self.q = np.asarray(q0, float)[self.arm.joint_index].copy()
        o = self.options
        self.filter = JointFilter(self.q, dt_s, o.accel_rad_s2, o.velocity0_rad_s)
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
        self.status = "measured"
        """How the last `refine` placed the tool: measured, reacquired or extrapolated (its
        own lines agreed with less than `ArmOptions.seen_share` of their usual weight)."""
        self.q_measured = self.q.copy()
        self.lost_frames = 0
        self.rng = np.random.default_rng(7)
        self.levels: list[float] = []
        """The fitted effector level (fractional, `ArmModel.set`) of every `refine` so far."""
        self.opening = float(level)
        """The last fit's effector level (fractional)."""
        self.arm.set(self.q, level)
        mask0 = self._full_mask()
        self.colours = ColourModel.from_mask(rgb0, mask0, self.band_px, o.colour_bins)
        self.local = LocalColours(o.colour_bins, o.local_reach_px * self.scale)
        # Static occluders: frame-0 depth, except where the robot itself was (unknown behind it).
        occ = np.where(depth0_m > 0, depth0_m, np.inf).astype(np.float32)
        occ[dilate(mask0, 4 * self.scale)] = np.inf
        self.occluder_depth = occ
        for step in self._steps()[1:]:
            self._learn_local(rgb0, step, 0.5)
        frame = self.frame(rgb0)
        self.bias_px: list[float] = []
        """Per step: the lines' mean offset (px) at frame 0, read as every later frame is."""
        for step in self._steps():
            self.bias_px.append(self._mean_offset(self._lines(frame, step), step))
        self.tool_weight: float | None = None
        """The tool's agreeing line weight (px^-2) in measured frames (a running mean from the
        first fitted frame: frame 0's own colours, learnt on it, would agree too well)."""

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
        cam = self.camera
        return self.arm.mask(cam, (0, 0, cam.width, cam.height)) > 0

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
        self._learn_local(rgb, self._steps()[-1], self.rate)

    def _learn_local(self, rgb: np.ndarray, step_px: float, rate: float) -> None:
        """Blend the colours along the lines (`step_px` apart samples) of the model as posed now
        into the local histograms."""
        o = self.options
        box = self.arm.box(self.camera, (o.lines.half + 2) * step_px)
        if o.local_global_weight is None or box is None:
            return
        bins = self.colours.bin_image(rgb)
        k_px = np.arange(-o.lines.half, o.lines.half + 1) * step_px
        for g in self._groups(box, step_px):
            if g.uv.shape[0]:
                pos = line_positions(g.uv, g.n, step_px, o.lines.half)
                model = self._own_samples(g.fine, box, pos)
                self.local.learn(bins, pos, model, g.slot, k_px, rate)

    def _border_clear(self, uv: np.ndarray, step_px: float) -> np.ndarray:
        """Which contour points (N, 2) px have lines that the image border does not cut."""
        reach = self.options.lines.half * step_px + 1.0
        w, h = self.camera.width, self.camera.height
        return (
            (uv[:, 0] > reach)
            & (uv[:, 0] < w - 1 - reach)
            & (uv[:, 1] > reach)
            & (uv[:, 1] < h - 1 - reach)
        )

    def _occluder_clear(
        self, uv: np.ndarray, n: np.ndarray, X: np.ndarray, step_px: float
    ) -> np.ndarray:
        """Which lines no static occluder crosses (the model is hidden where one does)."""
        if uv.shape[0] == 0:
            return np.zeros(0, bool)
        _, z = self.camera.project(X)
        pos = line_positions(uv, n, step_px, self.options.lines.half).astype(np.float32)
        occ = cv2.remap(self.occluder_depth, pos[..., 0], pos[..., 1], cv2.INTER_NEAREST)
        return occ.min(axis=1) > z - self.options.occluder_m

    def _outer(
        self, fine: np.ndarray, box: tuple[int, int, int, int], step_px: float
    ) -> tuple[np.ndarray, ...]:
        """Contour points, normals, generators and bodies of the union silhouette `fine`, as many
        on the tool as on the rest of the arm (the tool's own lines fix its rotation)."""
        o = self.options.lines
        uv, n = contour_points(fine, box[:2], self.options.supersample)
        inside = self._border_clear(uv, step_px)
        uv, n = uv[inside], n[inside]
        if uv.shape[0] < 20:
            return uv[:0], n[:0], np.zeros((0, 3)), np.zeros(0, int)
        pick = np.linspace(0, uv.shape[0] - 1, min(4 * o.points, uv.shape[0])).astype(int)
        uv, n = uv[pick], n[pick]
        X, body, _ = self.arm.raycast(self.camera, uv - self.scale * n)
        on_tool = self.arm.tool_body[body] & (body >= 0)
        keep = np.zeros(uv.shape[0], bool)
        for part in (on_tool, ~on_tool & (body >= 0)):
            idx = np.flatnonzero(part)
            keep[idx[np.linspace(0, idx.size - 1, min(o.points // 2, idx.size)).astype(int)]] = (
                idx.size > 0
            )
        return uv[keep], n[keep], X[keep], body[keep]

    def _inner(
        self,
        part: np.ndarray,
        other: np.ndarray,
        box: tuple[int, int, int, int],
        step_px: float,
        tool: bool,
    ) -> tuple[np.ndarray, ...]:
        """Contour points, normals, generators and bodies of a part's silhouette `part` (the
        tool's when `tool`, else the links'; supersampled in `box`) where the `other` part's
        silhouette lies just outside and `part` is in front."""
        sub = self.options.supersample
        uv, n = contour_points(part, box[:2], sub)
        inside = self._border_clear(uv, step_px)
        uv, n = uv[inside], n[inside]
        out = np.rint(((uv + 2.0 * self.scale * n - box[:2]) + 0.5) * sub - 0.5).astype(int)
        h, w = other.shape
        ok = (out[:, 0] >= 0) & (out[:, 0] < w) & (out[:, 1] >= 0) & (out[:, 1] < h)
        ok[ok] = other[out[ok, 1], out[ok, 0]] > 0
        uv, n = uv[ok], n[ok]
        if uv.shape[0] == 0:
            return uv, n, np.zeros((0, 3)), np.zeros(0, int)
        pick = np.linspace(0, uv.shape[0] - 1, min(2 * self.options.inner_points, uv.shape[0]))
        uv, n = uv[pick.astype(int)], n[pick.astype(int)]
        X, body, _ = self.arm.raycast(self.camera, uv - self.scale * n)
        keep = np.flatnonzero((body >= 0) & (self.arm.tool_body[body] == tool))
        keep = keep[
            np.linspace(0, keep.size - 1, min(self.options.inner_points, keep.size)).astype(int)
        ]
        return uv[keep], n[keep], X[keep], body[keep]

    def _groups(self, box: tuple[int, int, int, int], step_px: float) -> list[_LineGroup]:
        """The model's line groups as posed now, clear of static occluders: the union
        silhouette's (outer) lines, then the inner lines of the tool over the links and of the
        links over the tool."""
        o = self.options
        inner = o.inner_points > 0 and o.local_global_weight is not None
        if not inner:
            fine = self.arm.mask(self.camera, box, o.supersample)
            found = [(self._outer(fine, box, step_px), 0, fine)]
        else:
            tool = self.arm.mask(self.camera, box, o.supersample, self.arm.tool_geoms)
            link = self.arm.mask(self.camera, box, o.supersample, self.arm.link_geoms)
            fine = np.maximum(tool, link)
            nb = self.arm.model.nbody
            found = [
                (self._outer(fine, box, step_px), 0, fine),
                (self._inner(tool, link, box, step_px, True), nb, tool),
                (self._inner(link, tool, box, step_px, False), nb, link),
            ]
        groups = []
        for (uv, n, X, body), offset, mask in found:
            clear = self._occluder_clear(uv, n, X, step_px)
            groups.append(
                _LineGroup(uv[clear], n[clear], X[clear], body[clear], body[clear] + offset, mask)
            )
        return groups

    def _own_samples(
        self, fine: np.ndarray, box: tuple[int, int, int, int], pos: np.ndarray
    ) -> np.ndarray:
        """The model's own silhouette `fine` (drawn in `box`) read at line samples `pos`."""
        x0, y0, x1, y1 = box
        own = np.zeros((self.camera.height, self.camera.width), np.float32)
        own[y0:y1, x0:x1] = cv2.resize(
            fine.astype(np.float32), (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA
        )
        p = pos.astype(np.float32)
        return cv2.remap(own, p[..., 0], p[..., 1], cv2.INTER_LINEAR)

    def _read(
        self,
        frame: ArmFrame,
        box: tuple[int, int, int, int],
        g: _LineGroup,
        step_px: float,
        inner: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Offsets (N,) px and weights (N,) px^-2 of a group's lines read in `frame`, cut where
        they cross the group's own silhouette `g.fine` (drawn in `box`) again. Inner lines read
        their local histograms alone (both sides are robot to the global model)."""
        o = self.options
        pos = line_positions(g.uv, g.n, step_px, o.lines.half)
        if o.local_global_weight is None:
            p = pos.astype(np.float32)
            P = cv2.remap(frame.posterior, p[..., 0], p[..., 1], cv2.INTER_LINEAR)
        else:
            colours = None if inner else frame.colours
            P = self.local.posterior(frame.bins, pos, g.slot, colours, o.local_global_weight)
        mean, var, contrast = sample_offsets(
            P.astype(np.float64), self._own_samples(g.fine, box, pos), step_px, o.lines.half
        )
        min_var = o.lines.min_var_px2 * self.scale**2
        weight = np.clip(contrast - o.lines.min_contrast, 0.0, None) ** 2 / np.maximum(var, min_var)
        return mean, weight

    def _lines(self, frame: ArmFrame, step_px: float) -> ArmLines | None:
        """The correspondence lines of the model as posed now, read in `frame`; None when fewer
        than 20 are left."""
        o = self.options
        box = self.arm.box(self.camera, (o.lines.half + 2) * step_px)
        if box is None:
            return None
        groups = self._groups(box, step_px)
        if groups[0].uv.shape[0] < 20:
            return None
        parts = []
        for i, g in enumerate(groups):
            if g.uv.shape[0]:
                offset, weight = self._read(frame, box, g, step_px, inner=i > 0)
                parts.append((g.uv, g.n, g.X, offset, weight, g.body))
        return ArmLines(*(np.concatenate(c) for c in zip(*parts)))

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
            lines = self._lines(frame, step)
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
                static = self.occluder_depth[px[:, 1], px[:, 0]]  # frame 0's scene in front
                hit = (body >= 0) & (static > z_model - o.occluder_m)
                Jd = np.zeros((X.shape[0], 3, n))
                Jd[hit] = self.arm.point_jacobians(X[hit], body[hit])
                Ad, bd, self.depth_used = depth_normal_equations(
                    self.camera, samples, X, normals, hit, Jd, depth
                )
                A[:n, :n] += Ad / o.line_info
                b[:n] += bd / o.line_info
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
