"""Whether the gripper holds something, from what moves with the tool between its fingers.

An aperture head reads the fingers' look; this reads physics. Between the pads (`GapBox`, in the
TCP frame) the image shows either what the gripper holds, which moves rigidly with the tool, or
the scene behind an open gripper, which stays where it is (a static camera). While the tool
moves, the two hypotheses predict different pixels in a later frame. Each box pixel of frame t
is compared with frame t + s at the same place (static) and where the tool's motion takes it
(carried); it votes for the hypothesis that matches better by more than `NOISE_FLOOR`, and a
frame's score is the share of carried votes, scaled to [-1, 1]. The comparison runs both ways
(t -> t + s and t + s -> t): a tool moving along its approach axis covers the box's old place in
one direction and uncovers it in the other. No training and no appearance model: it works
whatever the object's or the gripper's colour. It is blind where the box is hidden (behind the
tool's own fingers or palm: seen edge-on or along the approach axis; behind a static occluder of
the frame-0 depth) and where the scene behind the gap looks like what would be held.

The held object's depth is unknown: each pixel is lifted to planes facing the camera at the TCP
and up to 3.6 cm in front of it (`SURFACE_NEARER_M`), and the best carried match counts; the
compared frames are at most `MAX_TURN_RAD` apart in rotation, so that the remaining depth error
shifts the warped pixels by a pixel or two. Pixels on the open tool's silhouette at either frame
are dropped (they move with the tool whether it holds anything or not). Pairs never span a rest
of the tool, where the grip may change.

`motions` judges each stretch between two rests held, empty or unknown; `carry` extends a held
judgement to the unjudged stretches after it while the head reads no release (a grip changes
only at a rest, and a head that misread one stretch misreads the next alike);
`apply_held` makes an aperture agree with the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.geometry import rotation_angle_rad
from tcidm_core.heads.metrics import MIN_EVENT_RANGE
from tcidm_core.heads.timing import runs

MIN_SHIFT_BOXES = 0.4
"""How far (box diameters in the image, mean over its corners) the box must move between the
compared frames."""
MIN_SHIFT_PX = 8.0
"""... and at least this far (px)."""
MAX_GAP_S = 1.5
"""Longest time (s) between the compared frames."""
MAX_TURN_RAD = 0.35
"""Largest rotation of the tool between the compared frames: the held object's surface is off the
TCP's plane by up to its size, which a rotation turns into a shift of the warped pixels."""
SURFACE_NEARER_M = (0.0, 0.012, 0.024, 0.036)
"""Depths (m in front of the TCP) tried for the held object's visible surface; the best wins."""
MIN_PIXELS = 12
"""Fewest visible box pixels for a comparison."""
OCCLUDER_M = 0.05
"""Static scene this far (m) in front of the TCP hides the gap."""
NOISE_FLOOR = 6.0
"""Colour difference (8-bit RGB, Euclidean) below which residuals count as equal."""


@dataclass(frozen=True)
class GapBox:
    """The region between a parallel gripper's pads in the TCP frame (m): x across the fingers'
    width, y along the closing axis, z along the approach axis (+z towards the fingertips)."""

    half_x: float
    half_y: float
    z_min: float
    z_max: float

    @classmethod
    def for_stroke(cls, stroke_m: float) -> GapBox:
        """A box within the pads of a parallel gripper of `stroke_m` (m): a held object fills at
        least its middle; an open gripper's pads lie far outside it."""
        return cls(0.3 * stroke_m, 0.12 * stroke_m, -0.3 * stroke_m, 0.15 * stroke_m)

    def grid_tcp(self, n: int = 5) -> np.ndarray:
        """(n^3, 3) points filling the box (TCP frame, m)."""
        xs = np.linspace(-self.half_x, self.half_x, n)
        ys = np.linspace(-self.half_y, self.half_y, n)
        zs = np.linspace(self.z_min, self.z_max, n)
        return np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)


@dataclass(frozen=True)
class HeldEvidence:
    """Per frame t: `score` in [-1, 1] (+1: what is in the gap moved with the tool to frame
    `later[t]`; -1: it stayed; 0 / NaN: no comparison) and the visible box pixels used."""

    score: np.ndarray
    later: np.ndarray
    pixels: np.ndarray


def _box_pixels(camera: PinholeCamera, T: np.ndarray, box: GapBox) -> tuple[np.ndarray, float]:
    """Integer pixels (M, 2) inside the projected box at pose T and its diameter (px)."""
    pts = box.grid_tcp(2) @ T[:3, :3].T + T[:3, 3]
    uv, z = camera.project(pts)
    empty = np.zeros((0, 2), dtype=np.int32)
    if np.any(z <= 1e-3) or not np.all(np.isfinite(uv)):
        return empty, 0.0
    lo = np.maximum(np.floor(uv.min(axis=0)).astype(int), 0)
    hi = np.minimum(np.ceil(uv.max(axis=0)).astype(int), [camera.width - 1, camera.height - 1])
    if np.any(hi < lo):
        return empty, 0.0
    roi = np.zeros((hi[1] - lo[1] + 1, hi[0] - lo[0] + 1), dtype=np.uint8)
    hull = cv2.convexHull(np.round((uv - lo) * 4).astype(np.int32))
    cv2.fillConvexPoly(roi, hull, 1, lineType=cv2.LINE_8, shift=2)
    v, u = np.nonzero(roi)
    diameter = float(np.linalg.norm(uv.max(axis=0) - uv.min(axis=0)))
    return np.column_stack([u + lo[0], v + lo[1]]).astype(np.int32), diameter


def _warp(
    camera: PinholeCamera, uv: np.ndarray, T_a: np.ndarray, T_b: np.ndarray, nearer_m: float = 0.0
) -> np.ndarray:
    """Pixels `uv` (M, 2) at frame a, lifted to the plane facing the camera `nearer_m` (m) in
    front of the TCP and carried rigidly by the tool from pose `T_a` to `T_b`: their pixels
    (M, 2) at frame b."""
    _, z = camera.project(T_a[None, :3, 3])
    p_cam = camera.backproject(uv.astype(np.float64), np.full(uv.shape[0], z[0] - nearer_m))
    p_base = camera.to_base(p_cam)
    p_tcp = (p_base - T_a[:3, 3]) @ T_a[:3, :3]
    uv_b, _ = camera.project(p_tcp @ T_b[:3, :3].T + T_b[:3, 3])
    return uv_b


def _sample(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear RGB samples (M, 3) of a float32 image at pixels `uv` (M, 2)."""
    m = uv.astype(np.float32).reshape(-1, 1, 2)
    out = cv2.remap(image, m[..., 0], m[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.asarray(out).reshape(-1, 3)


def held_evidence(
    frames_rgb: np.ndarray,
    camera: PinholeCamera,
    T_base_tcp: np.ndarray,
    fps: float,
    box: GapBox,
    tool_mask: Callable[[np.ndarray], np.ndarray],
    depth0_m: np.ndarray | None = None,
    rest: np.ndarray | None = None,
) -> HeldEvidence:
    """Co-motion evidence per frame from the video (N, H, W, 3) uint8, the perceived TCP poses
    (N, 4, 4; base frame, m) and `tool_mask(T_base_tcp) -> (H, W) bool`, the open tool's
    silhouette. Pixels where the frame-0 depth `depth0_m` (H, W; m, 0 = unknown) shows the static
    scene in front of the TCP are dropped (an occluder hides the gap)."""
    n = frames_rgb.shape[0]
    score = np.full(n, np.nan)
    later = np.full(n, -1, dtype=np.int64)
    pixels = np.zeros(n, dtype=np.int64)
    max_gap = max(int(round(MAX_GAP_S * fps)), 1)
    _, tcp_z = camera.project(T_base_tcp[:, :3, 3])
    grid = box.grid_tcp(2)
    corners = np.stack(
        [camera.project(grid @ T[:3, :3].T + T[:3, 3])[0] for T in T_base_tcp]
    )  # (N, 8, 2): the box's corners in each frame
    depth0 = np.zeros((camera.height, camera.width)) if depth0_m is None else depth0_m
    blurred: dict[int, np.ndarray] = {}
    masks: dict[int, np.ndarray] = {}

    def image(i: int) -> np.ndarray:
        if i not in blurred:
            blurred[i] = cv2.GaussianBlur(frames_rgb[i].astype(np.float32), (0, 0), 1.0)
        return blurred[i]

    def mask(i: int) -> np.ndarray:
        if i not in masks:
            masks[i] = cv2.dilate(tool_mask(T_base_tcp[i]).astype(np.uint8), np.ones((5, 5)))
        return masks[i].astype(bool)

    boxes: dict[int, tuple[np.ndarray, float]] = {}

    def box_at(i: int) -> tuple[np.ndarray, float]:
        if i not in boxes:
            boxes[i] = _box_pixels(camera, T_base_tcp[i], box)
        return boxes[i]

    def votes(a: int, b: int) -> tuple[int, int]:
        """(pixels that moved with the tool, pixels that stayed) of the box at frame a, seen
        again at frame b."""
        uv, _ = box_at(a)
        if uv.shape[0] < MIN_PIXELS:
            return 0, 0
        moved = _warp(camera, uv, T_base_tcp[a], T_base_tcp[b])
        others = [_warp(camera, uv, T_base_tcp[a], T_base_tcp[b], d) for d in SURFACE_NEARER_M[1:]]
        ub = np.round(moved).astype(int)
        ok = (ub[:, 0] >= 0) & (ub[:, 0] < w) & (ub[:, 1] >= 0) & (ub[:, 1] < h)
        ok &= ~mask(a)[uv[:, 1], uv[:, 0]] & ~mask(b)[uv[:, 1], uv[:, 0]]
        ok[ok] &= ~mask(b)[ub[ok, 1], ub[ok, 0]]
        d_here = depth0[uv[:, 1], uv[:, 0]]
        ok &= (d_here <= 0) | (d_here > min(tcp_z[a], tcp_z[b]) - OCCLUDER_M)
        d_there = depth0[ub[ok, 1], ub[ok, 0]]
        ok[ok] &= (d_there <= 0) | (d_there > tcp_z[b] - OCCLUDER_M)
        if ok.sum() < MIN_PIXELS:
            return 0, 0
        ref = image(a)[uv[ok, 1], uv[ok, 0]]
        static = np.linalg.norm(image(b)[uv[ok, 1], uv[ok, 0]] - ref, axis=1)
        carried = np.min(
            [np.linalg.norm(_sample(image(b), m[ok]) - ref, axis=1) for m in [moved, *others]],
            axis=0,
        )
        decisive = np.abs(static - carried) > NOISE_FLOOR
        n_carried = int(np.sum(decisive & (carried < static)))
        return n_carried, int(decisive.sum()) - n_carried

    h, w = camera.height, camera.width
    for t in range(n - 1):
        for cache in (blurred, masks, boxes):
            cache.pop(t - 1, None)  # pairs start at t from here on
        _, diameter = box_at(t)
        if diameter <= 0.0:
            continue
        need = max(MIN_SHIFT_BOXES * diameter, MIN_SHIFT_PX)
        stop = min(t + 1 + max_gap, n)
        shift = np.mean(np.linalg.norm(corners[t + 1 : stop] - corners[t], axis=2), axis=1)
        far = np.flatnonzero(shift >= need)
        if far.size == 0:
            continue
        b = t + 1 + int(far[0])
        if rotation_angle_rad(T_base_tcp[b], T_base_tcp[t]) > MAX_TURN_RAD:
            continue
        if rest is not None and rest[t + 1 : b].any():
            continue  # a grip change may happen at rest: compare within one motion
        # Both ways: a tool moving along its approach axis covers (or uncovers) the box's old
        # place, which the other direction sees.
        c1, s1 = votes(t, b)
        c2, s2 = votes(b, t)
        if c1 + s1 + c2 + s2 < MIN_PIXELS:
            continue
        score[t] = 2.0 * (c1 + c2) / (c1 + s1 + c2 + s2) - 1.0
        later[t] = b
        pixels[t] = c1 + s1 + c2 + s2
    return HeldEvidence(score, later, pixels)


HELD_SCORE = 0.3
"""Score above which a frame's comparison says held (below minus this: empty)."""
AGREE_SHARE = 0.8
"""Share of a motion's scored frames that must agree for the motion to count as held or empty."""
MIN_SCORED = 3
"""Fewest scored frames for a motion to be judged."""
CLOSED_BELOW = 0.75
OPEN_ABOVE = 0.85
"""Normalised apertures read as closed / open when filling a motion's level."""


@dataclass(frozen=True)
class Motion:
    """A stretch [start, end) of frames between two rests of the tool, as judged by the
    co-motion evidence: `held`, `empty` or `unknown`; `scored` frames gave evidence."""

    start: int
    end: int
    state: str
    scored: int
    changed: int = 0
    carried: bool = False
    """Whether `state` was carried over from a judged neighbour (`carry`), not judged here."""


def motions(rest: np.ndarray, evidence: HeldEvidence) -> list[Motion]:
    """The moving stretches of `rest` (N,) bool and what the evidence says of each."""
    out: list[Motion] = []
    for a, b in runs(~np.asarray(rest, dtype=bool)):
        s = evidence.score[a:b]
        s = s[np.isfinite(s)]
        state = "unknown"
        if s.size >= MIN_SCORED and np.mean(s > HELD_SCORE) >= AGREE_SHARE:
            state = "held"
        elif s.size >= MIN_SCORED and np.mean(s < -HELD_SCORE) >= AGREE_SHARE:
            state = "empty"
        out.append(Motion(int(a), int(b), state, int(s.size)))
    return out


CARRY_MARGIN = 0.3
"""How far (share of the head's 5-95 % range) the head's median reading may move towards the
other grip state before a carried judgement stops: beyond it the head read a grip change."""


def carry(aperture: np.ndarray, judged: list[Motion]) -> list[Motion]:
    """`judged` with each unknown motion after a motion judged held also judged held (`carried`)
    until the head's median reading of `aperture` (N,) over a motion rises `CARRY_MARGIN` above the
    most closed median seen since (the head read the release). Only held is carried, and only
    forward: the heads' common misread is an object between the fingers read as open; an empty
    judgement carried over a grasp the head missed, or a held one carried back over it, would
    close or open the gripper at the wrong time."""
    a = np.asarray(aperture, dtype=np.float64)
    if not judged:
        return []
    lo, hi = np.percentile(a, [5.0, 95.0])
    span = max(float(hi - lo), MIN_EVENT_RANGE)
    out: list[Motion] = []
    closed_ref: float | None = None  # the most closed median since the last held judgement
    for m in judged:
        med = float(np.median(a[m.start : m.end]))
        if m.state != "unknown":
            closed_ref = med if m.state == "held" else None
        elif closed_ref is not None and med - closed_ref <= CARRY_MARGIN * span:
            closed_ref = min(closed_ref, med)
            m = Motion(m.start, m.end, "held", m.scored, m.changed, carried=True)
        else:
            closed_ref = None
        out.append(m)
    return out


def apply_held(aperture: np.ndarray, judged: list[Motion]) -> tuple[np.ndarray, list[Motion]]:
    """(aperture, motions with the frames changed): within a motion judged `held` (and the rest
    before it, if the motion before was held too) every frame read open takes the closed level;
    within one judged `empty` every frame read closed takes the open level. The levels are the
    head's own median readings of closed (open) frames in such motions, else 0.5 (1.0)."""
    a = np.asarray(aperture, dtype=np.float64).copy()
    held = np.zeros(a.size, dtype=bool)
    empty = np.zeros(a.size, dtype=bool)
    for m in judged:
        (held if m.state == "held" else empty if m.state == "empty" else np.zeros(0))[
            m.start : m.end
        ] = True
    closed_reads = a[held & (a < CLOSED_BELOW)]
    open_reads = a[empty & (a > OPEN_ABOVE)]
    closed_level = float(np.median(closed_reads)) if closed_reads.size >= 5 else 0.5
    open_level = float(np.median(open_reads)) if open_reads.size >= 5 else 1.0
    out: list[Motion] = []
    prev_end, prev_held = 0, False
    for m in judged:
        # A rest between two held motions holds too (no release was seen on either side).
        seg = a[(prev_end if prev_held and m.state == "held" else m.start) : m.end]
        prev_end, prev_held = m.end, m.state == "held"
        if m.state == "held":
            wrong = seg >= CLOSED_BELOW
            seg[wrong] = closed_level
        elif m.state == "empty":
            wrong = seg <= OPEN_ABOVE
            seg[wrong] = open_level
        else:
            wrong = np.zeros(seg.size, dtype=bool)
        out.append(Motion(m.start, m.end, m.state, m.scored, int(wrong.sum()), m.carried))
    return a, out
