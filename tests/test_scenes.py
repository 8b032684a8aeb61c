"""The randomized scene family: its draws, a tiny randomized bundle, forced options, bad options,
and the demo scene unchanged (against `data/demo_reference.npz`, rendered by the code before).

Rendering needs an offscreen GL context (`MUJOCO_GL=egl`, set by `./run test`).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from tcidm_core.cli import main
from tcidm_core.demos.pick_place import pick_place_plan
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, plan_scene, render_bundle
from tcidm_core.render import randomized as rnd
from tcidm_core.render.random_layout import occluder_count
from tcidm_core.render.sampling import sample_camera
from tcidm_core.render.scene import build_spec
from tcidm_core.render.tool import tool_geom_ids

REFERENCE = Path(__file__).parent / "data" / "demo_reference.npz"
SEED = 11
TINY = {"scene": "randomized", "seed": SEED, "width": 160, "height": 120, "max_frames": 10}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


def test_randomized_draws_respect_the_ranges_over_200_seeds(franka: Embodiment) -> None:
    cams, lights, surfaces, shapes, looks, faces = [], [], set(), set(), set(), 0
    for seed in range(200):
        rng = np.random.default_rng(seed)
        task, face_on = rnd.sample_task(rng)
        faces += face_on
        grasp, place = np.rad2deg(task.cube_yaw_rad), np.rad2deg(task.place_yaw_rad)
        assert abs(grasp) <= 90 and abs(place - grasp) <= 90
        assert abs(np.rad2deg(task.carry_tilt_rad)) <= 30
        camera, params = sample_camera(rng, np.array([0.5, 0.0, 0.3]), 320, 240, (15.0, 65.0))
        cams.append([params[k] for k in ("distance_m", "elevation_deg", "azimuth_deg")])
        cams[-1].append(camera.fovy_deg)
        facing = rnd.face_camera(task, camera.T_base_camera[:3, 3], rng)
        mid = np.array([*(0.5 * (np.array(task.cube_xy) + task.target_xy)), task.face_z_m])
        sight = camera.T_base_camera[:3, 3] - mid
        cos = np.dot(facing.face_dir, sight / np.linalg.norm(sight))
        assert np.rad2deg(np.arccos(min(cos, 1.0))) <= rnd.FACE_ON_DEVIATION_DEG + 1e-6
        lit = rnd.sample_lighting(rng)
        lights.append(1 + len(lit.extra))
        surfaces.update(rnd.sample_surfaces(rng, "auto"))
        objects = rnd.sample_distractors(rng, task, rnd.DISTRACTORS)
        assert 3 <= len(objects) <= 6
        shapes.update(o.shape for o in objects)
        look, rgb = rnd.sample_gripper_look(rng)
        looks.add(look)
        painted, n_gripper = rnd.paint_distractors(rng, objects, rgb, all_gripper=False)
        near = [np.allclose(o.rgba[:3], rgb, rtol=0.11, atol=1e-3) for o in painted]
        assert 1 <= n_gripper <= max(1, len(objects) // 2) and sum(near) >= n_gripper
        assert 0 <= occluder_count(rng, None) <= 2 and 1 <= occluder_count(rng, True) <= 2
    d, el, az, fovy = np.array(cams).T
    assert 0.7 <= d.min() and d.max() <= 1.4 and 15 <= el.min() and el.max() <= 65
    assert el.max() > 60  # beyond the demo's 60 deg
    assert -75 <= az.min() < -60 and 60 < az.max() <= 75
    assert 40 <= fovy.min() and fovy.max() <= 65
    assert set(lights) == {1, 2, 3, 4}
    assert surfaces == set(rnd.SURFACES) and shapes == {"box", "cylinder", "sphere"}
    assert looks == set(rnd.GRIPPER_LOOKS) and 0.2 < faces / 200 < 0.5


def test_face_on_plan_turns_the_approach_axis_to_the_given_direction(franka: Embodiment) -> None:
    task, _ = rnd.sample_task(np.random.default_rng(3))
    direction = np.array([0.6, 0.3, 0.5]) / np.linalg.norm([0.6, 0.3, 0.5])
    plan = pick_place_plan(franka, replace(task, face_dir=tuple(direction)), tool="gripper")
    z = plan.tool("gripper").T_base_tcp[:, :3, 2]
    assert np.rad2deg(np.arccos(np.clip(z @ direction, -1, 1))).min() < 0.1
    closed = plan.tool("gripper").effector.aperture[np.argmax(z @ direction)]
    assert closed < 0.01  # the cube is held while facing


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`tcidm render --scene randomized` with a forced light gripper and no occluder."""
    out = tmp_path_factory.mktemp("scenes") / "tiny"
    args = ["render", "--scene", "randomized", "--seed", str(SEED), "--size", "160x120"]
    args += ["--frames", "10", "--texture", "light", "--no-occluder", "--out", str(out)]
    assert main(args) == 0
    return out


def test_tiny_randomized_bundle_loads_and_its_ground_truth_says_the_draws(tiny: Path) -> None:
    bundle = load_bundle(tiny)
    gt = GroundTruth.load(tiny)
    scene = gt.scene
    assert gt.n_frames == 10 and gt.options["scene"] == "randomized"
    assert scene["family"] == "randomized"
    cam = scene["camera"]
    assert 0.7 <= cam["distance_m"] <= 1.4 and 15 <= cam["elevation_deg"] <= 65
    assert abs(cam["azimuth_deg"]) <= 75 and 40 <= cam["fovy_deg"] <= 65
    np.testing.assert_allclose(bundle.camera.T_base_camera, cam["T_base_camera"], atol=1e-12)
    assert 1 <= 1 + len(scene["lighting"].get("extra", [])) <= 4
    assert scene["table_texture"] in rnd.SURFACES and scene["floor_texture"] in rnd.SURFACES
    assert scene["gripper_texture"] == "light" and min(scene["gripper_rgb"]) >= 0.55
    assert 3 <= len(scene["distractors"]) <= 6 and scene["gripper_coloured_distractors"] >= 1
    assert scene["occluders"] == [] and set(scene["redraws"]) == {"ik", "cube", "view"}
    assert isinstance(scene["face_on"], bool) and "min_facing_angle_deg" in scene
    assert gt.tool_mask is not None and gt.tool_mask[0].sum() >= 50


def test_forced_options_take_effect_and_keep_the_seeds_camera_and_motion(
    franka: Embodiment, tiny: Path
) -> None:
    free = GroundTruth.load(tiny).scene  # light gripper and no occluder forced
    forced_options = RenderOptions(
        **TINY, occluder=True, gripper_texture="dark", distractor_colour="gripper"
    )
    forced_layout = plan_scene(franka, forced_options)
    forced = forced_layout.variation
    np.testing.assert_array_equal(forced.camera.T_base_camera, free["camera"]["T_base_camera"])
    assert json.loads(json.dumps(forced.to_json()["task"])) == free["task"]
    assert [list(d.pos_m) for d in forced.distractors] == [d["pos_m"] for d in free["distractors"]]
    assert 1 <= len(forced.occluders) <= 2 and forced.gripper_texture == "dark"
    assert forced.gripper_rgb is not None and max(forced.gripper_rgb) <= 0.07
    for d in forced.distractors:  # all in the gripper's colour (+-10 %)
        np.testing.assert_allclose(d.rgba[:3], forced.gripper_rgb, rtol=0.11)
    assert forced_layout.visible_fraction[0] >= 0.5  # the bars never hide most of frame 0
    # The paint is on every visible geom of the tool in the model that renders the video.
    model = build_spec(franka, "gripper", forced).compile()
    geoms = tool_geom_ids(model, franka, "gripper")
    visible = geoms[model.geom_group[geoms] < 3]
    paint = model.material("render_tool_paint").id
    assert visible.size > 5 and (model.geom_matid[visible] == paint).all()
    np.testing.assert_allclose(model.mat_rgba[paint, :3], forced.gripper_rgb, atol=1e-6)
    assert model.geom("occluder").id >= 0


def test_demo_scene_is_the_one_before_the_randomized_family(
    franka: Embodiment, tmp_path: Path
) -> None:
    ref = np.load(REFERENCE, allow_pickle=False)
    options = RenderOptions(**json.loads(str(ref["options"])), occluder=True)
    bundle = render_bundle(franka, tmp_path / "demo", options)
    gt = GroundTruth.load(bundle)
    # Every drawn value as before; new fields (e.g. `task.face_dir`) only add keys.
    _assert_contains(json.loads(json.dumps(gt.scene)), json.loads(str(ref["scene"])))
    meta, ref_meta = json.loads((bundle / "meta.json").read_text()), json.loads(str(ref["meta"]))
    assert meta.keys() == ref_meta.keys()
    _assert_contains(meta, ref_meta, "meta")
    np.testing.assert_allclose(gt.q, ref["q"], atol=1e-9)
    np.testing.assert_allclose(gt.T_base_tcp, ref["T_base_tcp"], atol=1e-9)
    np.testing.assert_allclose(
        np.load(bundle / "depth0.npy", allow_pickle=False), ref["depth0"], atol=1e-4
    )
    cap = cv2.VideoCapture(str(bundle / "video.mp4"))
    ok, frame0 = cap.read()
    cap.release()
    assert ok
    diff = np.abs(frame0.astype(float) - ref["frame0_bgr"].astype(float))
    assert diff.mean() < 1.0  # the same lights, textures and objects (encoder noise only)


def _assert_contains(new: object, old: object, where: str = "scene") -> None:
    if isinstance(old, dict):
        assert isinstance(new, dict), where
        for key, value in old.items():
            assert key in new, f"{where}.{key} missing"
            _assert_contains(new[key], value, f"{where}.{key}")
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), where
        for i, (a, b) in enumerate(zip(new, old)):
            _assert_contains(a, b, f"{where}[{i}]")
    elif isinstance(old, float):  # FK and IK round differently across BLAS builds
        assert new == pytest.approx(old, abs=1e-9), f"{where}: {new!r} != {old!r}"
    else:
        assert new == old, f"{where}: {new!r} != {old!r}"


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"scene": "random"}, "'demo', 'randomized'"),
        ({"gripper_texture": "shiny"}, "'stock'"),
        ({"scene": "randomized", "distractor_colour": "red"}, "'gripper'"),
        ({"distractor_colour": "gripper"}, "randomized"),
        ({"scene": "randomized", "table_texture": "marble"}, "'checker'"),
        ({"scene": "randomized", "distractors": (4, 9)}, "<= 6"),
    ],
)
def test_bad_scene_options_raise_config_errors_listing_the_valid_ones(
    kwargs: dict[str, object], words: str
) -> None:
    with pytest.raises(ConfigError, match=words):
        RenderOptions(**kwargs)  # type: ignore[arg-type]


def test_cli_render_rejects_an_unknown_scene(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["render", "--scene", "bogus", "--out", str(tmp_path / "x")])
    assert exc.value.code == 2
    assert "invalid choice: 'bogus'" in capsys.readouterr().err
