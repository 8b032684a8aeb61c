"""Options of the whole-arm silhouette fit (`arm_fit.py`, `arm_silhouette.py`): its line
schedule, weights, joint filter, re-acquisition and depth sampling.

Pixel sizes are for 640 px wide frames and scale with the width.
"""

from __future__ import annotations

from dataclasses import dataclass

from tcidm_core.perception.solve.silhouette import SilhouetteOptions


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
    hold_rotation_sd_rad: float | None = None
    """An arm whose controller holds its tool's orientation (a position-only interface, such as
    Meta-World's mocap-welded Sawyer) declares it: each frame's TCP orientation is then also a
    measurement of frame 0's, with this standard deviation (rad) about each axis; the wrist
    joints, which a small tool's silhouette hardly tells apart, follow it. None: no such prior."""


def line_steps_px(first_px: float, iterations: int = 4) -> tuple[float, ...]:
    """Contour-line steps (px at 640 wide) of a frame's `iterations` Gauss-Newton steps: halving
    from `first_px` down to 1 px, then 1 px (4: 4, 2, 1, 1; 8: 8, 4, 2, 1)."""
    return tuple(max(first_px / 2.0**k, 1.0) for k in range(iterations))
