"""`RenderOptions`: what `render_bundle` renders (resolution, clip, scene variation, depth model)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from tcidm_core.errors import ConfigError
from tcidm_core.render.relative_depth import DepthModel, RelativeKind

GripperTexture = Literal["dark", "textured", "stock", "light"]
TableTexture = Literal["auto", "wood", "random", "plain", "noise", "checker", "photo"]
GRIPPER_TEXTURES = ("dark", "textured", "stock", "light")
TABLE_TEXTURES = ("auto", "wood", "random", "plain", "noise", "checker", "photo")
SCENES = ("demo", "randomized")
DISTRACTOR_COLOURS = ("gripper",)


@dataclass(frozen=True)
class RenderOptions:
    """Options of one rendered plan bundle. Everything random is drawn from `seed`.

    Clip: frames of the expert plan from `start_s` for `duration_s` seconds (None: to the end),
    at most `max_frames` frames (None: no limit). Resolution in pixels.

    Scene family `scene`: "demo" (the original scenes) or "randomized" (`render.randomized`:
    wider cameras, 1-4 coloured lights, table and floor textures, boxes, cylinders and spheres,
    0-2 occluder bars, gripper looks, turned and face-on motions). None below = drawn by seed.

    Scene: `gripper_texture` "stock" keeps the plugin's texture-poor materials (a real 2F-85 is
    dark grey), "dark" / "light" paint the tool's geoms near-black / light grey (in "demo",
    "dark" and None mean "stock", as before), "textured" paints a random high-contrast pattern;
    `table_texture` "auto" draws one by seed (demo: wood or random); `occluder` True adds a
    static pole (randomized: 1-2 bars) that hides part of the tool in some frames (never most of
    it in frame 0), False none, None: demo none, randomized 0-2; `distractors` is the (min, max)
    number of static objects on the table (None: demo 1-3, randomized 3-6);
    `distractor_colour` "gripper" gives every distractor the gripper's colour (randomized; None:
    some of them).

    Relative depth (`relative_depth`: write `depth/000000.npy ...`): per frame
    ``rel_t = s_t * (blur(D_t) * (1 + noise * n)) + d_t`` with an unknown base scale and shift,
    a slow drift of both by up to `drift` (fraction) over the clip, a per-frame multiplicative
    flicker of the scale with standard deviation `flicker` (0.01 = 1 %), a Gaussian blur of
    `blur_px` pixels (sigma) that smears the tool's silhouette, and per-pixel relative noise `noise`.
    The realistic stand-in (`relative_depth.py`, presets in `depth_conditions.py`) adds: the kind
    (`relative_kind` "depth" or "disparity", 1/m), a static error field (`static_error` std,
    `static_corr` correlation length as a fraction of the image height), a per-frame one
    (`frame_error`, `frame_corr`, AR(1) coefficient `frame_rho` between frames), flying pixels
    within `flying_px` of depth jumps, a fraction `holes` of invalid (0) pixels, and the depth
    `sky_m` (m) given to pixels without depth (None: `far_m`). The defaults are the legacy model.

    Expert: `vary_aperture` (for training aperture heads) adds a close-and-reopen in the air
    before the pick and a dwell with the opened gripper around the placed cube.

    Depth: pixels farther than `far_m` (m) are invalid (0 in `depth0.npy`). Ground truth:
    `gt_masks` stores the visible tool mask per frame, `gt_depth` the metric depth per frame.
    """

    seed: int = 0
    width: int = 640
    height: int = 480
    start_s: float = 0.0
    duration_s: float | None = None
    max_frames: int | None = None
    gripper_texture: GripperTexture | None = None
    table_texture: TableTexture = "auto"
    occluder: bool | None = None
    distractors: tuple[int, int] | None = None
    scene: Literal["demo", "randomized"] = "demo"
    distractor_colour: Literal["gripper"] | None = None
    relative_depth: bool = False
    flicker: float = 0.005
    drift: float = 0.03
    blur_px: float = 1.5
    noise: float = 0.002
    far_m: float = 4.0
    # The depth stand-in beyond the legacy flicker (relative_depth.DepthModel; 0 = off).
    relative_kind: RelativeKind = "depth"
    static_error: float = 0.0
    static_corr: float = 0.25
    frame_error: float = 0.0
    frame_corr: float = 0.05
    frame_rho: float = 0.9
    flying_px: int = 0
    holes: float = 0.0
    sky_m: float | None = None
    gt_masks: bool = True
    gt_depth: bool = False
    vary_aperture: bool = False

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1080):
            raise ConfigError(
                f"render size {self.width}x{self.height}: expected 16..1920 x 16..1080 pixels"
            )
        for name, valid in (
            ("scene", SCENES),
            ("gripper_texture", (*GRIPPER_TEXTURES, None)),
            ("distractor_colour", (*DISTRACTOR_COLOURS, None)),
        ):
            if getattr(self, name) not in valid:
                raise ConfigError(f"{name} {getattr(self, name)!r}: expected one of {valid}")
        if self.scene == "demo" and self.distractor_colour is not None:
            raise ConfigError("distractor_colour: only the 'randomized' scene draws its colours")
        if self.table_texture not in TABLE_TEXTURES:
            raise ConfigError(
                f"table_texture {self.table_texture!r}: expected one of {TABLE_TEXTURES}"
            )
        if self.start_s < 0 or (self.duration_s is not None and self.duration_s <= 0):
            raise ConfigError(
                f"clip start {self.start_s} s / duration {self.duration_s} s: expected start >= 0 "
                "and duration > 0"
            )
        if self.max_frames is not None and self.max_frames < 1:
            raise ConfigError(f"max_frames {self.max_frames}: expected at least 1 frame")
        lo, hi = self.distractors or (0, 0)
        if not 0 <= lo <= hi <= 6:
            raise ConfigError(f"distractors {self.distractors}: expected 0 <= min <= max <= 6")
        if self.far_m <= 0:
            raise ConfigError(f"far_m = {self.far_m}: expected a positive distance (m)")
        if self.sky_m is not None and self.sky_m < self.far_m:
            raise ConfigError(f"sky_m = {self.sky_m}: expected at least far_m = {self.far_m} (m)")
        self.depth_model()  # checks the depth knobs (ConfigError with the valid range)

    def depth_model(self) -> DepthModel:
        """The relative-depth stand-in these options describe."""
        return DepthModel(
            kind=self.relative_kind,
            flicker=self.flicker,
            drift=self.drift,
            blur_px=self.blur_px,
            noise=self.noise,
            static_error=self.static_error,
            static_corr=self.static_corr,
            frame_error=self.frame_error,
            frame_corr=self.frame_corr,
            frame_rho=self.frame_rho,
            flying_px=self.flying_px,
            holes=self.holes,
            sky_m=self.far_m if self.sky_m is None else self.sky_m,
        )

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def distractor_range(self) -> tuple[int, int]:
        """(min, max) distractors: the option, or the scene family's default."""
        return self.distractors or ((1, 3) if self.scene == "demo" else (3, 6))
