"""Silhouette refinement (no per-frame depth): the region term fixes range along the line of sight,
and the frame-0-only pipeline (the whole arm's silhouette by default) stays within a bound on a
rendered clip."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest

from tcidm_core.bench.perception import pose_errors
from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import PerceptionSettings, perceive
from tcidm_core.perception.solve.projection import (
    SUPERSAMPLE,
    contour_offsets,
    draw_geoms,
    silhouette_mask,
)
from tcidm_core.perception.solve.silhouette import refine_silhouette
from tcidm_core.perception.solve.tool_model import ToolModel
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle

# 2 s of the pick at 320x240 without per-frame depth: descent, closing, start of the lift.
CLIP = {"seed": 2, "width": 320, "height": 240, "start_s": 2.4, "duration_s": 2.0}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def clip_dir(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("silhouette") / "bundle"
    return render_bundle(franka, folder, RenderOptions(**CLIP))


def test_contour_offsets_find_a_disc_edge() -> None:
    posterior = np.full((100, 100), 0.05, np.float32)
    cv2.circle(posterior, (50, 50), 20, 0.95, -1)
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    normals = np.column_stack([np.cos(ang), np.sin(ang)])
    for radius, expected in ((16.0, 4.0), (24.0, -4.0)):
        own = np.zeros_like(posterior)
        cv2.circle(own, (50, 50), int(radius), 1.0, -1)
        mean, var, contrast = contour_offsets(
            posterior, own, 50 + radius * normals, normals, 1.0, 8
        )
        assert np.all(np.abs(mean - expected) < 0.8), (radius, mean)
        assert np.all(var < 1.0) and np.all(contrast > 0.7)


def test_silhouette_recovers_range_along_the_line_of_sight(
    franka: Embodiment, clip_dir: Path
) -> None:
    truth = GroundTruth.load(clip_dir / "ground_truth.npz")
    camera = load_bundle(clip_dir).camera
    model = ToolModel(franka, "gripper", float(truth.aperture_m[0]))
    T_true = truth.T_base_tcp[0]
    box = (0, 0, camera.width, camera.height)
    fine = silhouette_mask(model, camera, T_true, box, SUPERSAMPLE).astype(np.float32)
    cover = cv2.resize(fine, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    posterior = (0.05 + 0.9 * cover).astype(np.float32)  # a clean segmentation of the tool
    los = T_true[:3, 3] - camera.T_base_camera[:3, 3]
    los /= np.linalg.norm(los)
    for d in (0.02, -0.02):
        T0 = T_true.copy()
        T0[:3, 3] += d * los
        T, info = refine_silhouette(
            model, camera, T0, posterior, np.zeros((0, 2)), np.zeros((0, 3))
        )
        dp, dr = pose_errors(T[None], T_true[None])
        assert dp[0] < 1.2 and dr[0] < 1.0, (d, dp[0], dr[0])
        assert info > 0.1


def test_frame0_only_pipeline_stays_within_bounds(franka: Embodiment, clip_dir: Path) -> None:
    truth = GroundTruth.load(clip_dir / "ground_truth.npz")
    bundle = dataclasses.replace(load_bundle(clip_dir), relative_depth=None)
    moved = np.linalg.norm(truth.T_base_tcp[-1, :3, 3] - truth.T_base_tcp[0, :3, 3]) * 100
    assert moved > 5.0
    errors = {}
    for mode in ("arm", "silhouette"):
        result = perceive(bundle, franka, PerceptionSettings(frame0_refine=mode))
        errors[mode] = pose_errors(result.plan.tools[0].T_base_tcp, truth.T_base_tcp)
    dp, dr = errors["arm"]  # the default
    # Measured: the arm fit 0.29 cm mean, 0.50 max, 0.75 deg (0.26, 0.47, 1.02 with the opening
    # at the model level; 0.50, 0.90, 1.2 also with least squares instead of the Huber loss;
    # 0.75, 1.5, 2.7 also with one global colour model and no inner lines); the tool's own
    # silhouette 1.6 cm, 5.3 max, 6.7 deg; the edge refinement 3.7 / 8.1 cm.
    assert dp.mean() < 0.4 and dp.max() < 0.75, (dp.mean(), dp.max())
    assert dr.mean() < 1.2, dr.mean()
    assert dp.mean() < 0.75 * errors["silhouette"][0].mean(), errors["silhouette"][0].mean()


def test_a_closed_mesh_is_drawn_without_holes() -> None:
    """Filling all of a mesh's triangles in one `cv2.fillPoly` cancels where they overlap (front
    over back faces) and along shared edges: the Franka's links came out more hole than fill."""
    sphere = np.array(
        [
            [np.cos(a) * np.cos(b), np.sin(a) * np.cos(b), np.sin(b)]
            for b in np.linspace(-1.4, 1.4, 9)
            for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)
        ]
    )
    spec = mujoco.MjSpec()
    spec.add_mesh(name="ball", uservert=(0.1 * sphere).reshape(-1))  # MuJoCo triangulates the hull
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="ball")
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    camera = PinholeCamera.look_at(160, 120, 60.0, np.array([0.6, 0.2, 0.3]), np.zeros(3))
    fine = draw_geoms(model, data, [0], camera, (0, 0, 160, 120), SUPERSAMPLE)
    contours, _ = cv2.findContours(fine, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outline = np.zeros_like(fine)
    cv2.drawContours(outline, contours, -1, 1, -1)
    assert len(contours) == 1
    holes = int((outline.astype(bool) & ~fine.astype(bool)).sum())
    assert holes < 0.002 * fine.sum(), (holes, int(fine.sum()))
