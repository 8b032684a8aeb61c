"""Grip timing from the tool's motion: a gripper opens and closes while the tool is at rest.

Both aperture heads read a change of the opening late more often than early: the learned head
holds its last reading while the fingers close around an object (the crop looks alike open and
closed), and the tool-model fit follows the opening only as fast as its prior lets it. A close
read 0.7 s late on a real arm happens during the lift, after the object was left behind.

The TCP trajectory carries the timing the heads miss: a scripted or teleoperated grasp waits at
the object while the fingers move, then lifts. So a transition of the aperture that is read
while the tool moves, less than `max_lag_s` after a rest (an interval of at least `MIN_REST_S`
with the TCP slower than `REST_SPEED_M_S` and `REST_RATE_RAD_S`), or a close read in a rest less
than `MARGIN_S` before it ends, is moved earlier so that it crosses the mid-level `MARGIN_S`
(an open: `OPEN_MARGIN_S`) before that rest ends. An open read at rest stays, however near the
rest's end: the heads read a close late (the fingers closing on an object look alike open and
closed) but an open on time (the fingers leave the object). Other transitions read at rest, or
with no rest before them, stay where they are. The levels are kept: the stretch up to the next
transition moves earlier whole (frames of the old level dropped before it) and its last reading
repeats.
"""

from __future__ import annotations

import numpy as np

from tcidm_core.geometry import rotation_angle_rad
from tcidm_core.heads.fusion import smooth
from tcidm_core.heads.metrics import MIN_EVENT_RANGE, events

REST_SPEED_M_S = 0.02
"""TCP speed (m/s, smoothed over `SMOOTH_S`) below which the tool is at rest."""
REST_RATE_RAD_S = 0.15
"""TCP angular speed (rad/s) below which the tool is at rest."""
SMOOTH_S = 0.1
"""Gaussian sigma (s) of the position / rotation smoothing before differentiating."""
MIN_REST_S = 0.25
"""Shortest rest (s) that can hold a grip change."""
MARGIN_S = 0.3
"""How long (s) before the end of the rest a moved close crosses the mid-level: the grip must
hold before the lift."""
OPEN_MARGIN_S = 0.1
"""How long (s) before the end of the rest a moved open crosses the mid-level: the fingers only
need to leave the object before the tool retreats."""
LEAD_S = 0.4
"""How long (s) before its mid-level crossing a transition is taken to start."""
MIN_MOTION_S = 0.15
"""Shortest motion (s) between two rests: a shorter one is the perceived pose's jitter, and the
rests on either side are one."""
BLIP_S = 1.0
"""A grip change that reverts within this long (s) while the tool moves throughout is a misread."""
END_HOLD_S = 0.3
"""A grip change read less than this long (s) before the clip ends that reverts an earlier one is
not seen to hold: the head's reading sagging back across the mid-level, not a grip change."""
JITTER_M = 0.01
"""A motion between two rests that never takes the TCP (smoothed) farther than this (m) from
where the first rest ended, nor turns it by `JITTER_RAD`, is the perceived pose's jitter."""
JITTER_RAD = 0.1
"""Largest turn (rad) of a motion between two rests that is the perceived pose's jitter."""


def rest_mask(T_base_tcp: np.ndarray, fps: float) -> np.ndarray:
    """(N,) bool: frames where the TCP (N, 4, 4; metres) is at rest."""
    T = np.asarray(T_base_tcp, dtype=np.float64)
    n = T.shape[0]
    if n < 3:
        return np.ones(n, dtype=bool)
    sigma = max(SMOOTH_S * fps, 1.0)
    p = np.stack([smooth(T[:, i, 3], sigma) for i in range(3)], axis=1)
    speed = np.linalg.norm(np.gradient(p, axis=0), axis=1) * fps
    # Angle between consecutive rotations (trace formula), then smoothed like the positions.
    step = rotation_angle_rad(T[1:], T[:-1])
    rate = smooth(np.concatenate([step[:1], step]), sigma) * fps
    rest = np.asarray((speed < REST_SPEED_M_S) & (rate < REST_RATE_RAD_S))
    for a, b in runs(~rest):  # motions between two rests that are the pose's jitter
        if a == 0 or b == n:
            continue
        short = b - a < MIN_MOTION_S * fps
        far = np.linalg.norm(p[a:b] - p[a - 1], axis=1).max()
        turn = rotation_angle_rad(T[a:b], T[a - 1])
        if short or (far < JITTER_M and turn.max() < JITTER_RAD):
            rest[a:b] = True
    return rest


def runs(mask: np.ndarray, min_frames: int = 1) -> list[tuple[int, int]]:
    """[start, end) frame intervals where `mask` (N,) is True, at least `min_frames` long."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_frames]


def _level_before(a: np.ndarray, start: int, fallback: int) -> float:
    """The reading just before frame `start` (mean of up to 3 frames; `a[fallback]` at 0)."""
    return float(a[max(start - 3, 0) : start].mean()) if start > 0 else float(a[fallback])


def remove_blips(
    aperture: np.ndarray, rest: np.ndarray, threshold: float, blip_frames: int
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """(aperture without blips, [(start, end) frames] removed): a change of the grip state
    (across `threshold`) that reverts within `blip_frames` while the tool never rests is a misread
    of a moving tool (a carried object seen between the fingers); its frames take the level
    before it."""
    a = np.asarray(aperture, dtype=np.float64).copy()
    removed: list[tuple[int, int]] = []
    found = events(a, threshold)
    for first, second in zip(found, found[1:]):
        start, end = first.frame, second.frame
        if end - start > blip_frames or rest[start:end].any():
            continue
        if removed and start < removed[-1][1]:
            continue
        a[start:end] = _level_before(a, start, end)
        removed.append((start, end))
    return a, removed


def drop_unheld_end(aperture: np.ndarray, threshold: float, hold_frames: int) -> np.ndarray:
    """`aperture` with a grip change (across `threshold`) read in its last `hold_frames` frames
    undone when it reverts an earlier change: those frames take the level of the 3 frames
    before it. A clip's only change, read late, stays (to be timed like any other)."""
    a = np.asarray(aperture, dtype=np.float64).copy()
    found = events(a, threshold)
    if len(found) > 1 and a.size - found[-1].frame < hold_frames:
        start = found[-1].frame
        a[start:] = _level_before(a, start, start)
    return a


def align_to_rest(
    aperture: np.ndarray, T_base_tcp: np.ndarray, fps: float, max_lag_s: float
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """(aperture with late transitions moved, [(from frame, to frame)] per move) for a
    normalised `aperture` (N,) along `T_base_tcp` (N, 4, 4) sampled at `fps` (Hz)."""
    a = np.asarray(aperture, dtype=np.float64).copy()
    if max_lag_s <= 0.0 or a.size < 3:
        return a, []
    lo, hi = np.percentile(a, [5.0, 95.0])
    if hi - lo < MIN_EVENT_RANGE:
        return a, []
    threshold = 0.5 * (lo + hi)
    rest = rest_mask(T_base_tcp, fps)
    a = drop_unheld_end(a, threshold, int(round(END_HOLD_S * fps)))
    a, _ = remove_blips(a, rest, threshold, int(round(BLIP_S * fps)))
    rests = runs(rest, max(int(round(MIN_REST_S * fps)), 2))
    margin = int(round(MARGIN_S * fps))
    open_margin = int(round(OPEN_MARGIN_S * fps))
    lead = int(round(LEAD_S * fps))
    moves: list[tuple[int, int]] = []
    floor = 0  # a move never reaches back past the previous transition
    found = events(a, threshold)
    for k, event in enumerate(found):
        c = event.frame
        # The rest the transition belongs to: for a close, the one it is read in, if it
        # crosses there less than `margin` before the rest ends (it completes in the motion
        # after); else the last one that ended at most `max_lag_s` before it, if it is read
        # while moving. An open read at rest stays: the fingers leaving the object show it.
        late_in = event.kind == "close"
        within = [(s, e) for s, e in rests if late_in and s <= c < e and e - c < margin]
        before = [(s, e) for s, e in rests if e <= c and c - e <= max_lag_s * fps]
        if within:
            start, end = within[0]
        elif rest[c] or not before:
            floor = c
            continue
        else:
            start, end = before[-1]
        back = margin if event.kind == "close" else open_margin
        target = max(end - back, start + lead, floor + lead)
        shift = c - target
        if shift <= 0:
            floor = c
            continue
        # The stretch up to the next transition moves earlier whole; its last level repeats.
        stop = found[k + 1].frame if k + 1 < len(found) else a.size
        window = np.arange(max(target - lead, 0), stop)
        a[window] = a[np.minimum(window + shift, stop - 1)]
        moves.append((c, target))
        floor = target
    return a, moves
