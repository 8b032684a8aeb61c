"""Perception options (the `[perception]` table of an embodiment config)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from tcidm_core.errors import ConfigError
from tcidm_core.validate import finite_number

SOLVERS = ("robust", "topk", "centroid")
DEPTH_MODES = ("auto", "per_frame", "frame0")
FRAME0_REFINE = ("arm", "silhouette", "edges")


@dataclass(frozen=True)
class PerceptionSettings:
    """Pipeline options (the `[perception]` table). Pixel sizes are for 640 px wide frames and
    scale with the frame width."""

    solver: str = "robust"
    depth_mode: str = "auto"
    depth_fit: str = "per_frame"
    """per_frame: re-fit scale/shift of relative depth on static background every frame;
    frame0: fit once at frame 0 (the paper)."""
    refine: bool = True
    articulated: bool = True
    """Fit the effector opening too (a tool model per aperture level)."""
    top_k: int = 10
    max_points: int = 200
    edge_margin_px: float = 8.0
    fb_threshold_px: float = 1.0
    ransac_threshold_m: float = 0.006
    pnp_reprojection_px: float = 2.0
    refine_iterations: int = 6
    refine_margin_px: float = 4.0
    """Model-mask erosion before depth look-ups in refinement (learned depth smears at edges)."""
    track_weight: float = 0.1
    """Weight of the tracks against the model residuals (depth or edges) in refinement."""
    prior_m: float = 0.01
    prior_rad: float = 0.05
    """Standard deviations (m, rad) of the refinement's prior about the constant-velocity
    prediction: weak against a well-seen tool, it holds what an occluded one leaves free."""
    max_step_m: float = 0.02
    """Largest plausible TCP change from the constant-velocity prediction in one frame (m)."""
    max_step_rad: float = 0.15
    min_support: float = 0.35
    """Fraction of the model's pixels the depth must confirm for a refined pose to count."""
    max_support_drop: float = 0.1
    """Largest drop of a confirmed pose's support below its running level (of recent frames)."""
    restart_m: float = 0.01
    restart_rad: float = 0.1
    """Offsets (m, rad) of the re-acquisition starts about the prediction."""
    restart_every: int = 3
    """While the tool is lost, the re-acquisition starts run on every n-th frame (they cost 12
    refinements each time)."""
    arm_depth: bool = True
    """With per-frame depth, `q0` and a static camera: while the tool's tracks are gone (it is
    mostly hidden), fit the whole arm's joints to the depth and take the tool's pose from them
    when the depth confirms the arm (`arm_depth_support`)."""
    arm_depth_support: float = 0.7
    arm_fusion: bool = True
    """With per-frame depth, `q0` and a static camera: the arm's joint fit (`frame0_refine =
    "arm"`) gives every frame's pose, the depth entering it as a noisy measurement of the arm's
    surface with the error level measured on the background (False: the tool's own depth
    refinement, gated on the depth's support, with `arm_depth` while its tracks are lost)."""
    frame0_refine: str = "arm"
    """Model refinement without per-frame depth: arm (the silhouette of the whole arm fitted in
    joint space from `q0`; silhouette when the bundle has no `q0`), silhouette (the tool's own,
    region-based: colour histograms along contour normals) or edges (Canny distance transform)."""
    smooth_arm: bool = True
    """With the arm fit: smooth its joints over the whole video once every frame is fitted
    (Rauch-Tung-Striebel over the joint filter), so each pose also draws on the later frames."""
    hold_orientation_sd_deg: float = 0.0
    """With the arm fit: an embodiment whose controller holds its tool's orientation (a
    position-only interface, such as Meta-World's mocap-welded Sawyer) declares how closely
    (standard deviation per frame, degrees); each frame's TCP orientation is then also a
    measurement of frame 0's (`ArmOptions.hold_rotation_sd_rad`). 0: the orientation is free."""
    arm_accel_sd_rad_s2: float = 18.0
    """With the arm fit: standard deviation of each joint's acceleration in its joint filter
    (rad/s^2; `ArmOptions.accel_rad_s2`). An arm whose controller switches its motion abruptly
    (Meta-World's mocap-driven experts) declares a larger one, so that the prediction does not
    carry the old velocity past the turn."""
    arm_opening_sd_m: float = 0.01
    """With the arm fit: how far the effector's opening may move per frame (standard deviation,
    m; `ArmOptions.opening_sd_m`). A gripper that closes its stroke in a few frames (Meta-World's
    Sawyer: 88 mm in 3-4 frames at 26.7 fps) declares a larger one, or its fitted opening lags."""
    arm_first_step_px: float = 4.0
    """With the arm fit: its first contour-line step (px at 640 wide); the steps halve down to
    1 px over a frame's four Gauss-Newton iterations (4: 4, 2, 1, 1 px; 8: 8, 4, 2, 1). The
    lines search a fixed number of steps either side of the contour, so this sets how far from
    the prediction a frame's fit can find the arm: an arm that moves far from frame to frame
    against the joint filter's prediction (Meta-World's experts: 2-4 cm per frame) declares a
    larger one."""
    arm_colour_bins: int = 64
    """With the arm fit: colour histogram bins per RGB channel of its colour models
    (`ArmOptions.colour_bins`; 16 merged the 2F-85's dark fingers with a dark floor, 64 leaves
    the Sawyer's thin white and cyan fingers a few pixels per bin, read as background)."""
    edge_iterations: int = 4
    edge_points: int = 150
    refine_pixels: int = 400
    seed: int = 0
    mask: str = "projected"
    """Frame-0 tool mask backend: projected (the tool's own model) or e.g. sam3."""
    tracker: str = "lk"
    """Point tracks: lk (OpenCV pyramidal Lucas-Kanade, forward-backward checked), or a
    pretrained backend such as cotracker3 or spatialtrackerv2 (`[perception.<name>]` options)."""
    tracker_window: int = 8
    """Frames of context a pretrained tracker sees for each frame-to-frame step."""
    depth: str = "bundle"
    """Per-frame depth backend: bundle (depth/*.npy), or e.g. depth_anything, vggt."""
    backend_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Options per backend name (the `[perception.<name>]` tables), e.g. a checkpoint."""

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ConfigError(f"[perception].solver: {self.solver!r}; valid: {list(SOLVERS)}")
        if self.depth_mode not in DEPTH_MODES:
            raise ConfigError(
                f"[perception].depth_mode: {self.depth_mode!r}; valid: {list(DEPTH_MODES)}"
            )
        if self.restart_every < 1:
            raise ConfigError(
                f"[perception].restart_every: {self.restart_every!r}; expected an integer >= 1"
            )
        if self.frame0_refine not in FRAME0_REFINE:
            raise ConfigError(
                f"[perception].frame0_refine: {self.frame0_refine!r}; valid: {list(FRAME0_REFINE)}"
            )
        if not 0.0 <= self.hold_orientation_sd_deg <= 90.0:
            raise ConfigError(
                f"[perception].hold_orientation_sd_deg: {self.hold_orientation_sd_deg!r}; "
                "expected degrees in [0, 90] (0: the orientation is free)"
            )
        if not 0.1 <= self.arm_accel_sd_rad_s2 <= 1000.0:
            raise ConfigError(
                f"[perception].arm_accel_sd_rad_s2: {self.arm_accel_sd_rad_s2!r}; expected "
                "rad/s^2 in [0.1, 1000]"
            )
        if not 0.0001 <= self.arm_opening_sd_m <= 1.0:
            raise ConfigError(
                f"[perception].arm_opening_sd_m: {self.arm_opening_sd_m!r}; expected metres per "
                "frame in [0.0001, 1]"
            )
        if not 1.0 <= self.arm_first_step_px <= 32.0:
            raise ConfigError(
                f"[perception].arm_first_step_px: {self.arm_first_step_px!r}; expected pixels "
                "(at 640 wide) in [1, 32]"
            )
        if not 4 <= self.arm_colour_bins <= 128:
            raise ConfigError(
                f"[perception].arm_colour_bins: {self.arm_colour_bins!r}; expected bins per "
                "channel in [4, 128]"
            )
        if self.depth_fit not in ("per_frame", "frame0"):
            raise ConfigError(
                f"[perception].depth_fit: {self.depth_fit!r}; valid: ['per_frame', 'frame0']"
            )


def perception_settings(table: dict[str, Any]) -> PerceptionSettings:
    """`PerceptionSettings` from the `[perception]` table of a config, with specific errors."""
    table = dict(table)
    valid = {
        f.name: f for f in dataclasses.fields(PerceptionSettings) if f.name != "backend_options"
    }
    subtables = [k for k, v in table.items() if isinstance(v, dict) and k not in valid]
    options = {k: table.pop(k) for k in subtables}  # [perception.<backend>] options
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise ConfigError(f"[perception]: unknown key(s) {unknown}; valid keys are {sorted(valid)}")
    for key, value in table.items():
        default = getattr(PerceptionSettings, key)
        if type(value) is not type(default) and not (
            isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool)
        ):
            raise ConfigError(
                f"[perception].{key}: expected a {type(default).__name__}, got {value!r}"
            )
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            if not (finite_number(value) and 0 <= value <= 1e9):
                raise ConfigError(
                    f"[perception].{key}: expected a finite {type(default).__name__} >= 0, got "
                    f"{value!r}"
                )
    return PerceptionSettings(**table, backend_options=options)
