"""Whole-arm fits in joint space: which geometry an arm moves, its point Jacobians, outward
contour normals, the silhouette fit (frame-0 depth only) recovering a tool's range, and the depth
fit recovering a hidden tool's approach axis."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import pytest

from tcidm_core.bench.perception import pose_errors
from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import perceive
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.arm_chain import ArmModel
from tcidm_core.perception.solve.arm_depth import ArmDepthFit
from tcidm_core.perception.solve.arm_options import ArmOptions
from tcidm_core.perception.solve.arm_silhouette import ArmSilhouetteRefiner
from tcidm_core.perception.solve.projection import SUPERSAMPLE, contour_points
from tcidm_core.perception.solve.tool_model import ToolModel, articulated_models
from tcidm_core.perception.tracking.tracker import ToolTracker
from tcidm_core.registry import load_registry
from tcidm_core.render import RenderOptions, render_bundle
from tcidm_core.tool_plan import ToolPlan, ToolTrack


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def _joints_at(franka: Embodiment, T_base_tcp: np.ndarray, q_start: np.ndarray) -> np.ndarray:
    """The gripper arm's joints (rad) that put its TCP at `T_base_tcp` (IK from `q_start`)."""
    plan = ToolPlan(
        fps=30.0,
        times=np.array([0.0]),
        tools=(ToolTrack("gripper", T_base_tcp[None], np.ones(1, bool), np.zeros(1)),),
    )
    return franka.solve(plan, q_start).q[0]


class _HomeScene(NamedTuple):
    """The Franka at `home_q` (the effector at a level, by default 2 of 3) seen by a camera,
    drawn as a clean grey-on-dark silhouette `rgb`."""

    camera: PinholeCamera
    models: list[ToolModel]
    arm: ArmModel
    q_true: np.ndarray
    T_true: np.ndarray
    rgb: np.ndarray


def _home_scene(
    franka: Embodiment, width: int = 640, height: int = 480, levels: int = 3, level: float = 2.0
) -> _HomeScene:
    camera = PinholeCamera.look_at(
        width, height, 50.0, np.array([1.5, 0.6, 0.9]), np.array([0.45, 0.0, 0.3])
    )
    models = articulated_models(franka, "gripper", levels=levels)
    q_true = franka.home_q.copy()
    arm = ArmModel(franka, "gripper", models)
    arm.set(q_true, level)
    fine = arm.mask(camera, (0, 0, width, height), SUPERSAMPLE).astype(np.float32)
    cover = cv2.resize(fine, (width, height), interpolation=cv2.INTER_AREA)
    rgb = np.repeat((40 + 180 * cover)[..., None], 3, axis=2).astype(np.uint8)
    return _HomeScene(camera, models, arm, q_true, arm.T_base_tcp(), rgb)


def test_contour_normals_point_outwards_on_thin_parts_cut_by_the_border() -> None:
    # Teeth 3 sub-pixels wide (a mallet shaft, a finger edge-on), cut by the top border: a probe
    # 3 sub-pixels in from one side of a tooth is already out of its other side.
    fine = np.zeros((200, 400), np.uint8)
    fine[150:, 8:392] = 1
    for x in range(8, 392, 9):
        fine[:150, x : x + 3] = 1
    uv, n = contour_points(fine, (0, 0))
    px = np.round(((uv - n / SUPERSAMPLE) + 0.5) * SUPERSAMPLE - 0.5).astype(int)
    inside = fine[np.clip(px[:, 1], 0, 199), np.clip(px[:, 0], 0, 399)] > 0
    assert inside.mean() > 0.95, inside.mean()


def test_arm_model_draws_only_what_its_arm_moves() -> None:
    ur5s = load_registry().create("ur5_dual_mallets")
    arm = ArmModel(ur5s, "left_mallet", articulated_models(ur5s, "left_mallet"))
    names = {arm.model.body(int(arm.model.geom_bodyid[g])).name for g in arm.geoms}
    assert any(n.startswith("left/") for n in names)
    # The other arm's links move with joints this fit does not know; its fixed base stays.
    assert {n for n in names if n.startswith("right/")} == {"right/base_link"}, names
    assert arm.tool_body[arm.model.body("left/wrist_3_link").id]
    assert list(arm.joint_index) == list(range(6))


def test_point_jacobians_match_finite_differences(franka: Embodiment) -> None:
    arm = ArmModel(franka, "gripper", articulated_models(franka, "gripper", levels=2))
    q = franka.home_q + 0.1
    arm.set(q, 0)
    body = np.array([arm.model.body(b).id for b in ("panda_link4", "panda_link7")])
    offset = np.array([[0.03, -0.02, 0.05], [0.0, 0.04, -0.01]])
    local = [arm.data.xmat[b].reshape(3, 3).T @ o for b, o in zip(body, offset, strict=True)]
    X = arm.data.xpos[body] + offset
    J = arm.point_jacobians(X, body)
    eps = 1e-6
    for k in range(q.size):
        dq = np.zeros(q.size)
        dq[k] = eps
        arm.set(q + dq, 0)
        X1 = np.array(
            [
                arm.data.xpos[b] + arm.data.xmat[b].reshape(3, 3) @ p
                for b, p in zip(body, local, strict=True)
            ]
        )
        np.testing.assert_allclose((X1 - X) / eps, J[:, :, k], atol=1e-5)


def test_arm_fit_recovers_the_tool_range_that_its_own_silhouette_leaves_loose(
    franka: Embodiment,
) -> None:
    """Frame 1 is the arm posed 4 cm further along the line of sight than the fit starts: drawn
    as a clean silhouette, the joint fit brings the TCP back within 3 mm."""
    camera, models, _, q_true, T_true, rgb = _home_scene(franka)
    depth0 = np.full((480, 640), 3.0, np.float32)
    tracker = ToolTracker("gripper", models, camera, T_true, depth0, PerceptionSettings(), 0.085)
    refiner = ArmSilhouetteRefiner(franka, "gripper", models, camera, q_true, 2, rgb, depth0)
    # Start where a 4 cm error along the line of sight puts the joints (IK of the moved TCP).
    los = T_true[:3, 3] - camera.T_base_camera[:3, 3]
    los /= np.linalg.norm(los)
    T_far = T_true.copy()
    T_far[:3, 3] += 0.04 * los
    q_far = _joints_at(franka, T_far, q_true)
    refiner.filter.reset(q_far, position_rad=0.1, velocity_rad_s=0.1)  # loosely known
    T = refiner.refine(tracker, rgb)
    dp0, _ = pose_errors(T_far[None], T_true[None])
    dp, dr = pose_errors(T[None], T_true[None])
    assert dp0[0] > 3.5
    assert dp[0] < 0.3 and dr[0] < 1.0, (dp[0], dr[0])


def test_arm_fit_finds_the_opening_between_the_model_levels(franka: Embodiment) -> None:
    """The fingers drawn 3.1 mm narrower than the nearest model level (50.0 against 53.1 mm, the
    2F-85 holding a 5 cm cube): with the opening fitted, the fit finds it within 1 mm; held at
    the level, the fit rolls the gripper to narrow its silhouette instead (measured: 50.7 mm,
    0.03 cm / 0.33 deg against 0.16 cm / 1.07 deg)."""
    openings_m = np.linspace(0.0, franka.gripper_stroke_m("gripper") or 0.0, 9)
    level_true = float(np.interp(0.050, openings_m, np.arange(9)))
    assert 4 < level_true < 5
    camera, models, _, q_true, T_true, rgb = _home_scene(franka, levels=9, level=level_true)
    depth0 = np.full((480, 640), 3.0, np.float32)
    found = {}
    for sd in (0.01, None):
        tracker = ToolTracker(
            "gripper", models, camera, T_true, depth0, PerceptionSettings(), openings_m[5]
        )
        options = ArmOptions(opening_sd_m=sd)
        refiner = ArmSilhouetteRefiner(
            franka, "gripper", models, camera, q_true, 5, rgb, depth0, options=options
        )
        refiner.filter.reset(q_true, position_rad=0.05, velocity_rad_s=0.1)
        T = refiner.refine(tracker, rgb)
        opening_m = float(np.interp(refiner.opening, np.arange(9), openings_m))
        found[sd] = (opening_m, *(float(e[0]) for e in pose_errors(T[None], T_true[None])))
    assert abs(found[0.01][0] - 0.050) < 0.001, found
    assert found[0.01][2] < 0.5 * found[None][2], found  # rotation error (deg)


def test_robust_arm_fit_is_not_dragged_by_a_band_of_robot_colour_beside_the_tool(
    franka: Embodiment,
) -> None:
    """A 5 px band of the arm's colour along one side of the gripper (a held object, a misread
    shadow) moves the contour that those lines find outwards: least squares follows it, the Huber
    fit (`robust_steps`) stays nearer the true joints (measured: 0.88 cm / 11.1 deg against
    0.28 cm / 4.3 deg). The opening stays at the model level here (`opening_sd_m=None`): a free
    opening would take up part of the band."""
    camera, models, arm, q_true, T_true, rgb0 = _home_scene(franka)
    box = (0, 0, 640, 480)
    full = arm.mask(camera, box) > 0
    tool = arm.mask(camera, box, geoms=arm.tool_geoms) > 0
    band = cv2.dilate(tool.astype(np.uint8), np.ones((11, 11), np.uint8)) > 0
    band &= ~full
    band[:, : int(np.flatnonzero(tool.any(axis=0)).mean())] = False  # one side only
    rgb1 = rgb0.copy()
    rgb1[band] = 220
    depth0 = np.full((480, 640), 3.0, np.float32)
    errors = {}
    for knee in (None, 0.75):
        options = ArmOptions(robust_steps=knee, opening_sd_m=None)
        tracker = ToolTracker(
            "gripper", models, camera, T_true, depth0, PerceptionSettings(), 0.085
        )
        refiner = ArmSilhouetteRefiner(
            franka, "gripper", models, camera, q_true, 2, rgb0, depth0, options=options
        )
        refiner.filter.reset(q_true, position_rad=0.1, velocity_rad_s=0.1)  # loosely known
        dp, dr = pose_errors(refiner.refine(tracker, rgb1)[None], T_true[None])
        errors[knee] = (float(dp[0]), float(dr[0]))
    assert band.sum() > 200
    assert errors[None][0] > 0.4 or errors[None][1] > 2.0, errors  # the band does pull
    assert errors[0.75][0] < 0.5 * errors[None][0], errors
    assert errors[0.75][1] < 0.5 * errors[None][1], errors


def test_frame0_arm_fit_says_when_it_falls_back_to_the_tools_silhouette(franka: Embodiment) -> None:

    with tempfile.TemporaryDirectory() as tmp:
        folder = render_bundle(
            franka, Path(tmp) / "b", RenderOptions(seed=0, width=160, height=120, duration_s=0.2)
        )
        bundle = dataclasses.replace(load_bundle(folder), relative_depth=None)
    assert bundle.q0 is not None and bundle.T_base_tcp0
    with_q0 = perceive(bundle, franka, PerceptionSettings())
    assert not any("frame0_refine" in w for w in with_q0.warnings), with_q0.warnings
    without = perceive(dataclasses.replace(bundle, q0=None), franka, PerceptionSettings())
    assert any("no q0 in meta.json" in w for w in without.warnings), without.warnings


def test_arm_depth_fit_recovers_a_hidden_tools_approach_axis(franka: Embodiment) -> None:
    """The tool behind an occluder (its pixels 40 cm nearer) and the joints started where the TCP
    sits 4 cm up its approach axis: the links' depth brings the TCP back within 5 mm."""
    camera, models, arm, q_true, T_true, _ = _home_scene(franka, 320, 240)
    ys, xs = np.mgrid[0:240, 0:320]
    uv = np.column_stack([xs.ravel(), ys.ravel()]).astype(np.float64)
    X, body, _ = arm.raycast(camera, uv)
    _, z = camera.project(X)
    depth = np.where(body >= 0, z, 3.0).reshape(240, 320)
    on_tool = (body >= 0) & arm.tool_body[np.maximum(body, 0)]
    depth[on_tool.reshape(240, 320)] -= 0.4
    T_up = T_true.copy()
    T_up[:3, 3] -= 0.04 * T_true[:3, 2]
    fit = ArmDepthFit(franka, "gripper", models, camera, _joints_at(franka, T_up, q_true))
    T = fit.fit(depth.astype(np.float32), 2)
    dp0, _ = pose_errors(T_up[None], T_true[None])
    dp, dr = pose_errors(T[None], T_true[None])
    assert dp0[0] > 3.5
    assert dp[0] < 0.5 and dr[0] < 1.5, (dp[0], dr[0])
    assert fit.support > 0.8, fit.support


def test_lines_find_a_clean_contour_where_the_model_draws_it(franka: Embodiment) -> None:
    """At the true pose of a clean render the lines read the contour on the model's outline:
    the colour model learns from the pixels whose centre the model covers. Learnt from every
    pixel the model touches (half a pixel outside on average), the mean offsets were +1.40,
    +0.69 and +0.44 px at the 4, 2 and 1 px steps; now +0.19, +0.09 and +0.05."""
    from tcidm_core.perception.solve.arm_fit import ArmJointFit

    camera, models, _, q_true, _, rgb = _home_scene(franka)
    depth0 = np.full((480, 640), 3.0, np.float32)
    fit = ArmJointFit(franka, "gripper", models, camera, q_true, 2, rgb, depth0)
    frame = fit.frame(rgb)
    for step, bound in zip((4.0, 2.0, 1.0), (0.3, 0.15, 0.1), strict=True):
        fit.arm.set(fit.q, 2)
        lines = fit.line_reader.lines(frame, step)
        assert lines is not None and lines.weight.size > 500
        mean = float(np.sum(lines.weight * lines.offset) / lines.weight.sum())
        assert abs(mean) < bound, (step, mean)
