"""The arm's correspondence lines: where the model's contours lie, and the offsets at which a
frame's colours put them.

Outer lines sit on the union silhouette of everything the arm moves, as many on the tool as on
the links; inner lines sit on the contours inside it, where the tool passes in front of the links
or behind them (read in each body's local histograms alone, `local_colours.py`). Lines that the
image border or a static occluder (the frame-0 depth in front of the model) cuts are dropped.

Frames: generators in the base frame (m); the camera is OpenCV optical; pixel sizes are for
640 px wide frames and scale with the width.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.perception.solve.arm_chain import ArmModel
from tcidm_core.perception.solve.arm_options import ArmOptions
from tcidm_core.perception.solve.colour_model import ColourModel
from tcidm_core.perception.solve.local_colours import LocalColours
from tcidm_core.perception.solve.projection import contour_points, line_positions, sample_offsets
from tcidm_core.perception.solve.silhouette import ContourLines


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


class ArmLineReader:
    """The correspondence lines of `arm` as posed now, read in one frame: cut by the image
    border and by static occluders (`occluder_depth`, H x W m; inf where none is known), read in
    the frame's colours and in each body's `local` histograms."""

    def __init__(
        self,
        arm: ArmModel,
        camera: PinholeCamera,
        options: ArmOptions,
        occluder_depth: np.ndarray,
        local: LocalColours,
    ) -> None:
        self.arm = arm
        self.camera = camera
        self.options = options
        self.scale = camera.width / 640.0
        self.occluder_depth = occluder_depth
        self.local = local

    def learn_local(
        self, rgb: np.ndarray, colours: ColourModel, step_px: float, rate: float
    ) -> None:
        """Blend the colours of `rgb` (binned by the global model `colours`) along the lines
        (`step_px` apart samples) of the model as posed now into the local histograms."""
        o = self.options
        box = self.arm.box(self.camera, (o.lines.half + 2) * step_px)
        if o.local_global_weight is None or box is None:
            return
        bins = colours.bin_image(rgb)
        k_px = np.arange(-o.lines.half, o.lines.half + 1) * step_px
        for g in self.groups(box, step_px):
            if g.uv.shape[0]:
                pos = line_positions(g.uv, g.n, step_px, o.lines.half)
                model = self.own_samples(g.fine, box, pos)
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

    def groups(self, box: tuple[int, int, int, int], step_px: float) -> list[_LineGroup]:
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

    def own_samples(
        self, fine: np.ndarray, box: tuple[int, int, int, int], pos: np.ndarray
    ) -> np.ndarray:
        """The model's own silhouette `fine` (drawn in `box`) read at line samples `pos`."""
        x0, y0, x1, y1 = box
        n = self.options.supersample**2  # sub-pixels per pixel: a pixel's mean counts them
        own = cv2.resize(cv2.multiply(fine, n), (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        own = own.astype(np.float32) / np.float32(n)  # the covered share, as INTER_AREA in float
        p = pos.astype(np.float32)  # 0 outside the box, as outside the silhouette
        return cv2.remap(
            own, p[..., 0] - np.float32(x0), p[..., 1] - np.float32(y0), cv2.INTER_LINEAR
        )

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
            P.astype(np.float64), self.own_samples(g.fine, box, pos), step_px, o.lines.half
        )
        min_var = o.lines.min_var_px2 * self.scale**2
        weight = np.clip(contrast - o.lines.min_contrast, 0.0, None) ** 2 / np.maximum(var, min_var)
        return mean, weight

    def lines(self, frame: ArmFrame, step_px: float) -> ArmLines | None:
        """The correspondence lines of the model as posed now, read in `frame`; None when fewer
        than 20 are left."""
        o = self.options
        box = self.arm.box(self.camera, (o.lines.half + 2) * step_px)
        if box is None:
            return None
        groups = self.groups(box, step_px)
        if groups[0].uv.shape[0] < 20:
            return None
        parts = []
        for i, g in enumerate(groups):
            if g.uv.shape[0]:
                offset, weight = self._read(frame, box, g, step_px, inner=i > 0)
                parts.append((g.uv, g.n, g.X, offset, weight, g.body))
        return ArmLines(*(np.concatenate(c) for c in zip(*parts)))
