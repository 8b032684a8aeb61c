"""Named depth conditions of the benchmarks: presets of the relative-depth stand-in.

`DEPTH_CONDITIONS[name]` is a `DepthModel` (`relative_depth.py`); `render_options_for(name, ...)`
the `RenderOptions` that render a bundle with it, `depth_fields(...)` the `RenderOptions` fields
of the `tcidm render` depth options. The realistic presets follow what a video-depth model gives:
a 2 % static field over a quarter of the image, a per-frame field over a twentieth of it that
drifts (AR(1), rho 0.9 per frame), 0.2 % white noise, 1.5 px blur and 1 px flying pixels at
silhouettes, 0.2 % holes, the sky at 10 m, a 3 % drift and 0.5 % flicker of scale and shift.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from tcidm_core.errors import ConfigError
from tcidm_core.render.options import RenderOptions
from tcidm_core.render.relative_depth import RELATIVE_KINDS, DepthModel

_LEGACY: dict[str, Any] = {"drift": 0.03, "blur_px": 1.5, "noise": 0.002, "sky_m": 4.0}
_REALISTIC: dict[str, Any] = {
    "flicker": 0.005,
    "drift": 0.03,
    "blur_px": 1.5,
    "noise": 0.002,
    "static_error": 0.02,
    "static_corr": 0.25,
    "frame_corr": 0.05,
    "frame_rho": 0.9,
    "flying_px": 1,
    "holes": 0.002,
    "sky_m": 10.0,
}

DEPTH_CONDITIONS: dict[str, DepthModel] = {
    "exact": DepthModel(drift=0.0, blur_px=0.0, noise=0.0),
    "flicker_0.5pct": DepthModel(flicker=0.005, **_LEGACY),
    "flicker_1pct": DepthModel(flicker=0.01, **_LEGACY),
    "affine_depth_1pct": DepthModel(kind="depth", frame_error=0.01, **_REALISTIC),
    "affine_disparity_2pct": DepthModel(kind="disparity", frame_error=0.02, **_REALISTIC),
}
"""Per name: the stand-in. "exact" is affine-exact depth; the flicker ones the legacy model."""


def depth_condition(name: str) -> DepthModel:
    """The preset `name` of DEPTH_CONDITIONS (ConfigError listing the names)."""
    if name not in DEPTH_CONDITIONS:
        raise ConfigError(f"depth condition {name!r}: expected one of {list(DEPTH_CONDITIONS)}")
    return DEPTH_CONDITIONS[name]


def model_fields(model: DepthModel) -> dict[str, Any]:
    """The RenderOptions fields (relative depth on) that give `model`."""
    fields = dataclasses.asdict(model)
    fields["relative_kind"] = fields.pop("kind")
    return {"relative_depth": True, **fields}


def render_options_for(name: str, **options: Any) -> RenderOptions:
    """RenderOptions(**options) with relative depth from the preset `name`."""
    return RenderOptions(**{**options, **model_fields(depth_condition(name))})


def depth_fields(preset: str | None, kind: str | None, flicker: float | None) -> dict[str, Any]:
    """RenderOptions fields of the `tcidm render` depth options: relative depth is written when
    any is given; `preset` sets every knob, `kind` and `flicker` override (no preset: the legacy
    model with `flicker`, default 0)."""
    if preset is None and kind is None and flicker is None:
        return {"relative_depth": False}
    model = depth_condition(preset) if preset is not None else DepthModel()
    if kind is not None:
        if kind not in RELATIVE_KINDS:
            raise ConfigError(f"depth kind {kind!r}: expected one of {RELATIVE_KINDS}")
        model = dataclasses.replace(model, kind=kind)  # type: ignore[arg-type]
    if flicker is not None:
        model = dataclasses.replace(model, flicker=flicker)
    fields = model_fields(model)
    if preset is None:
        fields.pop("sky_m")  # the legacy model: invalid pixels at far_m
    return fields
