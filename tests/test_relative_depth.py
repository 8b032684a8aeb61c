"""The relative-depth stand-in: field statistics, depth vs disparity affinity, flying pixels,
sky, holes, presets, validation, and bundles rendered with it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tcidm_core.cli import main
from tcidm_core.errors import ConfigError
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.registry import load_registry
from tcidm_core.render import RenderOptions, render_bundle
from tcidm_core.render.correlated_field import correlated_field, correlation_length_px
from tcidm_core.render.depth_conditions import (
    DEPTH_CONDITIONS,
    depth_condition,
    depth_fields,
    render_options_for,
)
from tcidm_core.render.relative_depth import DepthModel, RelativeDepth

H, W = 240, 320
OFF = DepthModel(drift=0.0, blur_px=0.0, noise=0.0)
"""No error at all: only the unknown affine map (drawn per clip)."""


def _scene_depth_m() -> np.ndarray:
    """A table (z-depth 0.8-1.6 m down the image), a box on it at 0.7 m, sky (0) on top."""
    v = np.arange(H, dtype=np.float64)[:, None] * np.ones((1, W))
    depth = 0.8 + 0.8 * v / H
    depth[100:160, 120:200] = 0.7
    depth[:30] = 0.0
    return depth.astype(np.float32)


def _draw(model: DepthModel, seed: int = 0, n: int = 5) -> RelativeDepth:
    return RelativeDepth.draw(np.random.default_rng(seed), n, model)


def _fit_spread(x: np.ndarray, rel: np.ndarray) -> float:
    """Std of x' / x - 1, x' = (rel - d) / s with the least-squares s, d: the relative error of
    x (depth or disparity) that a per-frame refit leaves."""
    A = np.column_stack([x, np.ones_like(x)])
    (s, d), *_ = np.linalg.lstsq(A, rel, rcond=None)
    return float(np.std((rel - d) / s / x - 1.0))


@pytest.mark.parametrize("corr_px", [4.0, 12.0, 60.0])
def test_correlated_field_has_the_requested_std_and_correlation_length(corr_px: float) -> None:
    rng = np.random.default_rng(7)
    fields = [correlated_field(rng, (H, W), corr_px, 0.015) for _ in range(6)]
    assert all(abs(f.std() - 0.015) < 1e-9 and abs(f.mean()) < 1e-9 for f in fields)
    lengths = [correlation_length_px(f, axis) for f in fields for axis in (0, 1)]
    assert abs(np.mean(lengths) / corr_px - 1.0) < 0.2, lengths


def test_static_field_is_the_same_every_frame_and_the_frame_field_drifts() -> None:
    model = dataclasses.replace(OFF, static_error=0.02, frame_error=0.01, frame_rho=0.9)
    rel = _draw(model, n=40)
    fields = [rel.error_field(k, (H, W)) for k in range(40)]
    static = [rel.static_field((H, W)) for _ in range(2)]
    np.testing.assert_array_equal(static[0], static[1])
    assert abs(static[0].std() - 1.0) < 1e-9
    frame = [f - 0.02 * static[0] for f in fields if f is not None]
    assert len(frame) == 40
    assert all(abs(f.std() - 0.01) < 1e-6 for f in frame)
    step = np.mean([np.corrcoef(a.ravel(), b.ravel())[0, 1] for a, b in zip(frame, frame[1:])])
    assert 0.85 < step < 0.95  # AR(1), rho = 0.9: it drifts rather than jumps
    assert abs(np.corrcoef(frame[0].ravel(), frame[30].ravel())[0, 1]) < 0.3
    again = _draw(model, n=40)  # random access reproduces the sequential field
    np.testing.assert_allclose(again.frame_field(17, (H, W)) * 0.01, frame[17], atol=1e-12)
    independent = _draw(dataclasses.replace(model, frame_rho=0.0), n=3)
    a, b = (independent.frame_field(k, (H, W)) for k in (1, 2))
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.3


@pytest.mark.parametrize("kind", ["depth", "disparity"])
def test_without_errors_the_output_is_affine_in_its_kind_only(kind: str) -> None:
    depth = _scene_depth_m()
    rel = _draw(dataclasses.replace(OFF, kind=kind))  # type: ignore[arg-type]
    valid = depth > 0
    for k in range(3):
        out = rel.frame(k, depth).astype(np.float64)[valid]
        d = depth[valid].astype(np.float64)
        right, wrong = (d, 1.0 / d) if kind == "depth" else (1.0 / d, d)
        assert _fit_spread(right, out) < 1e-6
        assert _fit_spread(wrong, out) > 1e-2
        s, sh = rel.scale[k], rel.shift[k]
        np.testing.assert_allclose(out, s * right + sh, rtol=1e-5)


def test_a_per_frame_refit_leaves_the_correlated_error() -> None:
    """The legacy flicker is removed by a per-frame affine refit; the preset's fields are not."""
    depth = _scene_depth_m()
    valid = depth > 0
    interior = cv2.erode(valid.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    interior[95:165, 115:205] = False  # away from the box's edges
    d = depth[interior].astype(np.float64)
    for name, lo, hi in (("flicker_1pct", 0.0, 0.004), ("affine_depth_1pct", 0.015, 0.035)):
        model = dataclasses.replace(depth_condition(name), holes=0.0)
        rel = _draw(model, n=4)
        res = [_fit_spread(d, rel.frame(k, depth).astype(np.float64)[interior]) for k in range(4)]
        assert lo <= min(res) and max(res) <= hi, (name, res)


def test_flying_pixels_lie_only_at_depth_jumps_between_near_and_far() -> None:
    depth = _scene_depth_m()
    plain = _draw(OFF)
    flying = _draw(dataclasses.replace(OFF, flying_px=2))
    d = np.where(depth > 0, depth, OFF.sky_m).astype(np.float64)
    jumps = flying.flying_mask(d)
    a, b = plain.frame(1, depth), flying.frame(1, depth)
    changed = np.abs(a - b) > 1e-6 * np.abs(a).max()
    assert changed.sum() > 0.5 * jumps.sum() > 100
    assert not changed[~jumps].any()
    # Every changed pixel is within 2 px of the box's or the sky's edge.
    edges = np.zeros_like(jumps)
    edges[98:162, 118:202] = True
    edges[100 + 2 : 160 - 2, 120 + 2 : 200 - 2] = False
    edges[28:32] = True
    assert np.all(edges[changed])
    kernel = np.ones((5, 5), np.uint8)
    lo = cv2.erode(d, kernel)[changed]
    hi = cv2.dilate(d, kernel)[changed]
    x = (b[changed] - flying.shift[1]) / flying.scale[1]
    assert np.all((x >= lo - 1e-5) & (x <= hi + 1e-5))


@pytest.mark.parametrize("name", ["affine_depth_1pct", "affine_disparity_2pct"])
def test_sky_is_a_large_finite_value_and_holes_are_zero(name: str) -> None:
    depth = _scene_depth_m()
    model = depth_condition(name)
    rel = _draw(model, n=3)
    for k in range(3):
        out = rel.frame(k, depth)
        holes = out == 0
        assert np.all(np.isfinite(out)) and np.all(out >= 0)
        assert holes.sum() == round(model.holes * out.size)
        sky = out[4:26][~holes[4:26]].astype(np.float64)
        metric = (sky - rel.shift[k]) / rel.scale[k]
        metric = metric if model.kind == "depth" else 1.0 / metric
        assert np.median(metric) == pytest.approx(model.sky_m, rel=0.05)
        assert metric.min() > 0.8 * model.sky_m  # finite, far beyond the table
        scene = out[60:][~holes[60:]]
        assert (sky.min() > scene.max()) if model.kind == "depth" else (sky.max() < scene.min())


def test_presets_and_options_are_validated_with_the_valid_range() -> None:
    assert {"affine_depth_1pct", "affine_disparity_2pct", "flicker_1pct"} <= set(DEPTH_CONDITIONS)
    assert DEPTH_CONDITIONS["affine_disparity_2pct"].kind == "disparity"
    with pytest.raises(ConfigError, match="affine_depth_1pct"):
        depth_condition("realistic")
    with pytest.raises(ConfigError, match=r"frame_error = 0\.5: expected 0 to 0\.2"):
        RenderOptions(frame_error=0.5)
    with pytest.raises(ConfigError, match=r"expected one of \('depth', 'disparity'\)"):
        RenderOptions(relative_kind="inverse")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="flying_px"):
        RenderOptions(flying_px=1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="at least far_m"):
        RenderOptions(sky_m=2.0)
    # Old-style options: the legacy model, nothing new switched on.
    legacy = RenderOptions(relative_depth=True, flicker=0.01).depth_model()
    assert legacy == DepthModel(flicker=0.01, sky_m=4.0)
    assert depth_fields(None, None, None) == {"relative_depth": False}
    fields = depth_fields("affine_depth_1pct", "disparity", 0.0)
    assert fields["relative_kind"] == "disparity" and fields["flicker"] == 0.0
    assert fields["frame_error"] == 0.01 and fields["relative_depth"] is True


def test_a_rendered_disparity_bundle_loads_and_says_what_its_depth_is(tmp_path: Path) -> None:
    franka = load_registry().create("franka_2f85")
    options = render_options_for("affine_disparity_2pct", seed=5, width=160, height=120)
    options = dataclasses.replace(options, max_frames=3, gt_depth=True)
    bundle = load_bundle(render_bundle(franka, tmp_path / "b", options))
    assert bundle.meta["relative_kind"] == "disparity"
    assert bundle.relative_depth is not None and bundle.relative_depth.shape == (3, 120, 160)
    assert np.all(np.isfinite(bundle.relative_depth))
    holes = bundle.relative_depth == 0
    assert 0 < holes.mean() < 0.01
    with np.load(tmp_path / "b" / "ground_truth.npz", allow_pickle=False) as gt:
        depth = gt["depth"][2].astype(np.float64)
    kernel = np.ones((5, 5), np.uint8)
    smooth = cv2.dilate(depth, kernel) - cv2.erode(depth, kernel) < 0.02 * depth
    keep = (depth > 0) & smooth & ~holes[2]
    rel = bundle.relative_depth[2][keep].astype(np.float64)
    # Away from silhouettes: affine in disparity up to the 2 % + 2 % fields (nearer is larger).
    assert 0.01 < _fit_spread(1.0 / depth[keep], rel) < 0.04
    assert np.corrcoef(1.0 / depth[keep], rel)[0, 1] > 0.95
    # Old-style options still render, affine in depth.
    old = RenderOptions(seed=5, width=160, height=120, max_frames=2, relative_depth=True)
    meta = json.loads((render_bundle(franka, tmp_path / "old", old) / "meta.json").read_text())
    assert meta["relative_kind"] == "depth"


def test_cli_render_writes_the_preset_and_rejects_unknown_presets(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cli"
    argv = ["render", "--seed", "6", "--out", str(out), "--size", "160x120", "--frames", "2"]
    assert main([*argv, "--depth-error", "affine_depth_1pct", "--depth-kind", "disparity"]) == 0
    assert json.loads((out / "meta.json").read_text())["relative_kind"] == "disparity"
    assert len(list((out / "depth").glob("*.npy"))) == 2
    capsys.readouterr()
    assert main([*argv, "--depth-error", "realistic"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'realistic'" in err and "affine_disparity_2pct" in err
