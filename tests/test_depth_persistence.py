"""Depth errors that persist from frame to frame weigh less in the arm's joint fit: the
frame-to-frame correlation measured on the background, and the depth term's information."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from randomized_clip import render_randomized_clip

from tcidm_core.camera import PinholeCamera
from tcidm_core.perception.depth.alignment import DepthSource, error_frame_correlation
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.depth_term import DepthMeasurement, DepthSamples, normal_equations
from tcidm_core.render.depth_conditions import depth_condition
from tcidm_core.render.relative_depth import RelativeDepth

H, W = 240, 320


@pytest.mark.parametrize("static_share", [0.0, 0.5, 0.9])
def test_the_frame_correlation_is_the_share_of_the_error_that_persists(
    static_share: float,
) -> None:
    rng = np.random.default_rng(3)
    static = rng.normal(0.0, np.sqrt(static_share), 4000)
    frames = [static + rng.normal(0.0, np.sqrt(1.0 - static_share), 4000) for _ in range(2)]
    frames[0][:300] = np.nan  # not background in one frame
    frames[1][::50] = 40.0  # flying pixels: clipped, not counted as agreement
    rho = error_frame_correlation(0.01 * frames[1], 0.01 * frames[0])
    assert rho is not None and abs(rho - static_share) < 0.06, rho


def test_too_little_common_background_gives_no_correlation() -> None:
    a = np.full(4000, np.nan)
    a[:40] = 0.01
    assert error_frame_correlation(a, np.zeros(4000)) is None
    assert error_frame_correlation(np.zeros(4000), None) is None
    assert error_frame_correlation(np.zeros(4000), np.zeros(4000)) == 0.0  # exact depth


def _scene_depth_m() -> np.ndarray:
    v = np.arange(H, dtype=np.float64)[:, None] * np.ones((1, W))
    return (0.9 + 0.6 * v / H).astype(np.float32)


def _bundle(model: Any, n: int = 8) -> Any:
    depth = _scene_depth_m()
    rel = RelativeDepth.draw(np.random.default_rng(11), n, model)
    frames = np.zeros((n, H, W, 3), dtype=np.uint8)
    return SimpleNamespace(
        depth0_m=depth,
        relative_depth=np.stack([rel.frame(k, depth) for k in range(n)]),
        relative_kind=model.kind,
        frames=frames,
    )


@pytest.mark.parametrize(
    ("static_error", "frame_rho", "lo", "hi"),
    [(0.02, 0.9, 0.7, 0.95), (0.0, 0.0, 0.0, 0.25)],
)
def test_the_depth_source_measures_how_much_of_the_stand_ins_error_persists(
    static_error: float, frame_rho: float, lo: float, hi: float
) -> None:
    """The 1 % preset (a static field and an AR(1) frame field): most of the error persists;
    a frame field drawn afresh every frame, nothing static: little does."""
    model = dataclasses.replace(
        depth_condition("affine_depth_1pct"),
        static_error=static_error,
        frame_rho=frame_rho,
        holes=0.0,
        flying_px=0,
    )
    bundle = _bundle(model)
    source = DepthSource(bundle, PerceptionSettings())
    gray = np.zeros((H, W), dtype=np.uint8)
    still = np.zeros((H, W), dtype=bool)
    for t in range(1, 8):
        source.metric(t, gray, gray, still)
    assert lo <= source.frame_corr <= hi, source.frame_corr
    assert 0.003 < source.sigma_rel < 0.05, source.sigma_rel


def test_persisting_error_divides_the_depth_information_by_its_correlation_time() -> None:
    camera = PinholeCamera.from_fovy(W, H, 50.0, np.eye(4))
    rng = np.random.default_rng(0)
    n = 200
    uv = np.column_stack([rng.uniform(100, 220, n), rng.uniform(80, 160, n)])
    z = np.full(n, 1.0)
    samples = DepthSamples(uv, z, area_px=120.0 * 80.0)
    X = camera.to_base(camera.backproject(uv, z + 0.01))
    normals = np.tile(camera.T_base_camera[:3, 2], (n, 1))
    jac = np.tile(np.eye(3)[None, :, 2:], (n, 1, 1))  # moves along the view
    infos = []
    for rho in (0.0, 0.8):
        depth = DepthMeasurement(np.ones((H, W)), 0.01, floor_m=1e-6, frame_corr=rho)
        A, b, used = normal_equations(camera, samples, X, normals, np.ones(n, bool), jac, depth)
        assert used == n
        infos.append(A[0, 0])
    assert infos[0] / infos[1] == pytest.approx((1 + 0.8) / (1 - 0.8), rel=1e-6)


def test_a_clip_whose_depth_error_persists_keeps_the_arm_on_the_silhouette() -> None:
    """A randomized clip with 1 % correlated relative depth (scene 92190114, a development
    scene): weighed as if each frame's depth error were new, the depth pulled the arm fit
    1.2 cm off on average (2.2 cm at worst); weighed by how much of it persists, 0.2 cm."""
    from tcidm_core.bench.perception import pose_errors
    from tcidm_core.perception.bundle import load_bundle
    from tcidm_core.perception.pipeline import perceive
    from tcidm_core.registry import load_registry
    from tcidm_core.render import GroundTruth

    with tempfile.TemporaryDirectory() as tmp:
        folder = render_randomized_clip(Path(tmp) / "b", 92190114, (640, 480), start_s=0.3)
        bundle = load_bundle(folder)
        truth = GroundTruth.load(folder / "ground_truth.npz")
    franka = load_registry().create("franka_2f85")
    result = perceive(bundle, franka)
    track = result.plan.tools[0]
    dp, _ = pose_errors(track.T_base_tcp, truth.T_base_tcp)
    assert dp.mean() < 0.5 and dp.max() < 1.5, (dp.mean(), dp.max())
    assert track.valid.mean() >= 0.95, track.status
