"""The rendered scene: what a seed varies (lights, distractors, textures, occluder) and its MjSpec.

Frames: the robot base frame is the world frame; the table top is z = 0 (`tcidm_core.sim.scene`).
Positions in metres, angles in degrees where the name says `_deg`. Sampling functions take a
`numpy.random.Generator` and are pure, so a seed fixes the scene.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.demos.pick_place import CUBE_HALF_M, PickPlaceTask
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import TcidmError
from tcidm_core.mujoco_errors import compile_spec
from tcidm_core.render.textures import (
    add_texture_material,
    blob_texture,
    checker_texture,
    noise_texture,
    photo_texture,
    random_texture,
    rgb_from_hsv,
    wood_texture,
)
from tcidm_core.sim.scene import TABLE_CENTER_XY, TABLE_SIZE_XY, Box, Marker, compose_scene
from tcidm_core.sim.view import PREFIX

CAMERA = PREFIX + "render"
"""Name of the bundle camera in the rendered model."""
OCCLUDER = "occluder"
SURFACE_TEXTURES = {
    "wood": wood_texture,
    "random": random_texture,
    "noise": noise_texture,
    "checker": checker_texture,
    "photo": photo_texture,
}
VISIBLE_GROUPS = 3
"""MuJoCo renders geom groups 0-2 by default; higher groups (collision geoms) stay hidden."""


@dataclass(frozen=True)
class Lamp:
    """A directional light shining along `dir` (unit vector, base frame) with colour `diffuse`."""

    dir: tuple[float, float, float]
    diffuse: tuple[float, float, float]


@dataclass(frozen=True)
class Lighting:
    """Key light (shadows) from `key_dir` (unit vector, towards the scene), a fill light (off at
    0), headlight, and `extra` directional lights without shadows."""

    key_dir: tuple[float, float, float]
    key_diffuse: tuple[float, float, float]
    fill_diffuse: float
    ambient: float
    headlight: float
    extra: tuple[Lamp, ...] = ()


@dataclass(frozen=True)
class Occluder:
    """A static capsule between camera and tool path: axis from `p0_m` to `p1_m` (base frame)."""

    p0_m: tuple[float, float, float]
    p1_m: tuple[float, float, float]
    radius_m: float
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class SceneVariation:
    """Everything of the scene a seed decides, besides the robot's motion."""

    task: PickPlaceTask
    camera: PinholeCamera
    camera_params: dict[str, float]
    lighting: Lighting
    distractors: tuple[Box, ...]
    gripper_texture: str
    table_texture: str
    texture_seed: int
    occluder: Occluder | None = None
    family: str = "demo"
    """Scene family (`RenderOptions.scene`); the fields below are the randomized family's."""
    more_occluders: tuple[Occluder, ...] = ()
    floor_texture: str | None = None
    gripper_rgb: tuple[float, float, float] | None = None
    """Paint of the "dark" / "light" gripper looks (None: the plugin's materials or texture)."""
    draws: dict[str, Any] = field(default_factory=dict)
    """What else was drawn or measured while drawing (face-on angle, re-draws), for the record."""

    @property
    def occluders(self) -> tuple[Occluder, ...]:
        return ((self.occluder,) if self.occluder else ()) + self.more_occluders

    def to_json(self) -> dict[str, Any]:
        scene = self._demo_json()
        if self.family != "demo":
            scene.update(
                family=self.family,
                occluders=[asdict(o) for o in self.occluders],
                floor_texture=self.floor_texture,
                gripper_rgb=self.gripper_rgb,
                **self.draws,
            )
        return scene

    def _demo_json(self) -> dict[str, Any]:
        return {
            "task": asdict(self.task),
            "camera": {
                **self.camera_params,
                "K": self.camera.K.tolist(),
                "T_base_camera": self.camera.T_base_camera.tolist(),
            },
            "lighting": {  # (the demo's lighting has no extra lamps: its JSON is as before)
                k: v for k, v in asdict(self.lighting).items() if k != "extra" or v
            },
            "distractors": [asdict(b) for b in self.distractors],
            "gripper_texture": self.gripper_texture,
            "table_texture": self.table_texture,
            "texture_seed": self.texture_seed,
            "occluder": asdict(self.occluder) if self.occluder else None,
        }


# ------------------------------------------------------------------------------ sampling
def sample_lighting(rng: np.random.Generator) -> Lighting:
    """Key light from a random azimuth at 40-80 deg elevation, random intensities and tint."""
    az = rng.uniform(0, 2 * np.pi)
    el = np.deg2rad(rng.uniform(40, 80))
    to_light = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    level = rng.uniform(0.45, 0.85)
    tint = 1.0 + rng.uniform(-0.08, 0.08, 3)
    return Lighting(
        key_dir=tuple(float(v) for v in -to_light),  # type: ignore[arg-type]
        key_diffuse=tuple(float(v) for v in (level * tint).clip(0, 1)),  # type: ignore[arg-type]
        fill_diffuse=float(rng.uniform(0.15, 0.4)),
        ambient=float(rng.uniform(0.1, 0.25)),
        headlight=float(rng.uniform(0.2, 0.45)),
    )


def sample_distractors(
    rng: np.random.Generator, task: PickPlaceTask, count: tuple[int, int]
) -> tuple[Box, ...]:
    """`count` = (min, max) static boxes on the table, clear of the cube-to-target corridor.

    Each box keeps 0.12 m + its half diagonal from the segment cube -> target, 0.35 m from the
    robot base and does not overlap the others; boxes are at most 0.1 m tall.
    """
    n = int(rng.integers(count[0], count[1] + 1))
    a = np.array(task.cube_xy)
    b = np.array(task.target_xy)
    cx, cy = TABLE_CENTER_XY
    sx, sy = TABLE_SIZE_XY
    boxes: list[Box] = []
    placed: list[tuple[np.ndarray, float]] = []
    for _ in range(200 * max(n, 1)):
        if len(boxes) == n:
            break
        half = (rng.uniform(0.015, 0.05), rng.uniform(0.015, 0.05), rng.uniform(0.01, 0.05))
        r = float(np.hypot(half[0], half[1]))
        p = np.array(
            [rng.uniform(cx - sx / 2 + r + 0.05, cx + sx / 2 - r - 0.05), rng.uniform(-0.5, 0.5)]
        )
        p[1] = np.clip(p[1], cy - sy / 2 + r, cy + sy / 2 - r)
        s = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        if np.linalg.norm(p - (a + s * (b - a))) < 0.12 + r or np.linalg.norm(p) < 0.35:
            continue
        if any(np.linalg.norm(p - q) < r + rq + 0.02 for q, rq in placed):
            continue
        colour = rgb_from_hsv(rng.uniform(0.1, 0.9), rng.uniform(0.2, 0.9), rng.uniform(0.2, 0.9))
        placed.append((p, r))
        boxes.append(
            Box(
                name=f"distractor{len(boxes)}",
                half_size_m=tuple(float(h) for h in half),  # type: ignore[arg-type]
                pos_m=(float(p[0]), float(p[1]), float(half[2])),
                rgba=(float(colour[0]), float(colour[1]), float(colour[2]), 1.0),
            )
        )
    return tuple(boxes)


def sample_camera(
    rng: np.random.Generator,
    centre_m: np.ndarray,
    width: int,
    height: int,
    elevation_deg: tuple[float, float] = (15.0, 60.0),
) -> tuple[PinholeCamera, dict[str, float]]:
    """A camera 0.7-1.4 m from `centre_m`, looking at it (+- 3 cm), fovy 40-65 deg.

    Azimuth 0 is in front of the robot (camera on the +x side looking back at the base), within
    +-75 deg (beyond, the arm's elbow comes between); elevation in `elevation_deg` above the
    horizontal (the demo's 15-60 deg), so the camera stays above the table.
    """
    params = {
        "distance_m": float(rng.uniform(0.7, 1.4)),
        "azimuth_deg": float(rng.uniform(-75.0, 75.0)),
        "elevation_deg": float(rng.uniform(*elevation_deg)),
        "fovy_deg": float(rng.uniform(40.0, 65.0)),
    }
    az, el = np.deg2rad(params["azimuth_deg"]), np.deg2rad(params["elevation_deg"])
    target = np.asarray(centre_m, float) + rng.normal(0.0, 0.03, 3)
    eye = target + params["distance_m"] * np.array(
        [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]
    )
    camera = PinholeCamera.look_at(width, height, params["fovy_deg"], eye, target)
    return camera, params


def sample_occluder(
    rng: np.random.Generator,
    camera: PinholeCamera,
    point_m: np.ndarray,
    radius_m: tuple[float, float] = (0.006, 0.015),
) -> Occluder:
    """A pole (radius in `radius_m`, 0.5 m long) across the line of sight to `point_m` (base).

    Its centre lies 25-50 % of the way from the point to the camera; its axis is perpendicular
    to that line of sight at a random angle in the image.
    """
    p = np.asarray(point_m, dtype=float)
    eye = camera.T_base_camera[:3, 3]
    centre = p + rng.uniform(0.25, 0.5) * (eye - p)
    ray = (p - eye) / np.linalg.norm(p - eye)
    x_cam, y_cam = camera.T_base_camera[:3, 0], camera.T_base_camera[:3, 1]
    angle = rng.uniform(0, np.pi)
    axis = np.cos(angle) * x_cam + np.sin(angle) * y_cam
    axis -= np.dot(axis, ray) * ray
    axis /= np.linalg.norm(axis)
    half = 0.25
    grey = rng.uniform(0.2, 0.8)
    colour = (grey + rng.uniform(-0.15, 0.15, 3)).clip(0, 1)
    return Occluder(
        p0_m=tuple(float(v) for v in centre - half * axis),  # type: ignore[arg-type]
        p1_m=tuple(float(v) for v in centre + half * axis),  # type: ignore[arg-type]
        radius_m=float(rng.uniform(*radius_m)),
        rgba=(float(colour[0]), float(colour[1]), float(colour[2]), 1.0),
    )


# ------------------------------------------------------------------------------ model
def tool_root_body(model: mujoco.MjModel, embodiment: Embodiment, tool: str) -> int:
    """The body below the last arm joint that carries `tool`: the tool's subtree starts there.

    Found from the TCP site by walking up to the child of the last body with one of the arm's
    joints (for the Panda: `panda_link8`, which holds the gripper mount, the TCP and the 2F-85).
    """
    arm = embodiment.arm_for(tool)
    arm_bodies = {int(model.joint(j).bodyid[0]) for j in arm.joint_names}
    body = int(model.site(arm.tcp_site).bodyid[0])
    while body != 0 and int(model.body_parentid[body]) not in arm_bodies:
        body = int(model.body_parentid[body])
    if body == 0:
        raise TcidmError(f"{embodiment.name}: the TCP site of tool {tool!r} is not on the arm")
    return body


def tool_geom_ids(model: mujoco.MjModel, embodiment: Embodiment, tool: str) -> np.ndarray:
    """Ids of the geoms in the tool's subtree (what segmentation calls the tool)."""
    root = tool_root_body(model, embodiment, tool)
    in_tool = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        a = b
        while a != 0 and a != root:
            a = int(model.body_parentid[a])
        in_tool[b] = a == root
    return np.flatnonzero(in_tool[model.geom_bodyid])


def build_spec(
    embodiment: Embodiment,
    tool: str,
    variation: SceneVariation,
    camera: PinholeCamera | None = None,
    occluders: Sequence[Occluder] | None = None,
) -> mujoco.MjSpec:
    """The embodiment's own MJCF in the varied scene, with camera `render` (default: the
    variation's camera) and capsules `occluder`, `occluder1` ... (default: the variation's).

    The key light's shadow map has 1024 px for images up to 300 px high, else 2048 (on CPU Mesa
    it is most of an RGB frame's cost)."""
    task = variation.task
    cube = Box(
        "cube",
        (CUBE_HALF_M,) * 3,
        (*task.cube_xy, CUBE_HALF_M),
        mass_kg=0.1,
        friction=1.2,
        yaw_rad=task.cube_yaw_rad,
    )
    target = Marker("target", (*task.target_xy, 0.0005))
    spec = compose_scene(
        embodiment.robot_spec(),
        objects=[cube, *variation.distractors],
        markers=[target],
        cameras=(),
        timestep_s=embodiment.config.sim.timestep_s,
    )
    for box in variation.distractors:  # visual clutter: never touches the robot or the cube
        spec.geom(box.name).contype = 0
        spec.geom(box.name).conaffinity = 0
    camera = camera or variation.camera
    _light(spec, variation, shadow_px=1024 if camera.height <= 300 else 2048)
    _sky(spec, variation.lighting)
    rng = np.random.default_rng(variation.texture_seed)
    if variation.family == "demo":
        if variation.table_texture != "plain":
            image = SURFACE_TEXTURES[variation.table_texture](rng)
            material = add_texture_material(
                spec, "render_table_mat", image, specular=0.15, shininess=0.2
            )
            table = spec.geom("table")
            table.material = material
            table.rgba = [1.0, 1.0, 1.0, 1.0]
    else:
        _surface(spec, "table", variation.table_texture, rng, (1.0, 1.0))
        _surface(spec, "floor", variation.floor_texture or "plain", rng, (4.0, 4.0))
    if variation.gripper_texture == "textured":
        _texture_tool(spec, embodiment, tool, blob_texture(rng))
    elif variation.gripper_rgb is not None:
        matte = variation.gripper_texture == "dark"
        _paint_tool(spec, embodiment, tool, variation.gripper_rgb, 0.1 if matte else 0.35)
    occluders = variation.occluders if occluders is None else occluders
    for i, occ in enumerate(occluders):
        spec.worldbody.add_geom(
            name=OCCLUDER if i == 0 else f"{OCCLUDER}{i}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*occ.p0_m, *occ.p1_m],
            size=[occ.radius_m, 0, 0],
            rgba=list(occ.rgba),
            contype=0,
            conaffinity=0,
        )
    camera.add_to_spec(spec, CAMERA)
    return spec


def _surface(
    spec: mujoco.MjSpec,
    geom_name: str,
    kind: str,
    rng: np.random.Generator,
    texrepeat: tuple[float, float],
) -> None:
    """Give geom `geom_name` a random plain colour or a texture from `SURFACE_TEXTURES`."""
    geom = spec.geom(geom_name)
    if kind == "plain":
        colour = rgb_from_hsv(rng.random(), rng.uniform(0.0, 0.6), rng.uniform(0.2, 0.85))
        geom.material = ""
        geom.rgba = [*(float(c) for c in colour), 1.0]
        return
    image = SURFACE_TEXTURES[kind](rng)
    geom.material = add_texture_material(
        spec,
        f"render_{geom_name}_mat",
        image,
        texrepeat=texrepeat,
        specular=float(rng.uniform(0.05, 0.4)),
        shininess=float(rng.uniform(0.1, 0.5)),
    )
    geom.rgba = [1.0, 1.0, 1.0, 1.0]


def _light(spec: mujoco.MjSpec, variation: SceneVariation, shadow_px: int) -> None:
    lit = variation.lighting
    centre = np.array([*variation.task.cube_xy, 0.1])
    key = spec.light("key_light")
    key.dir = list(lit.key_dir)
    key.pos = list(centre - 2.5 * np.asarray(lit.key_dir))
    key.diffuse = list(lit.key_diffuse)
    key.cutoff = 60.0
    fill = spec.light("fill_light")
    fill.diffuse = [lit.fill_diffuse] * 3
    fill.castshadow = False  # one shadow map: a second one doubles the cost on CPU Mesa
    fill.active = lit.fill_diffuse > 0
    for i, lamp in enumerate(lit.extra):
        spec.worldbody.add_light(
            name=f"render_lamp{i}",
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            dir=list(lamp.dir),
            pos=list(centre - 2.5 * np.asarray(lamp.dir)),
            diffuse=list(lamp.diffuse),
            specular=[0.2, 0.2, 0.2],
            castshadow=False,
        )
    spec.visual.headlight.ambient = [lit.ambient] * 3
    spec.visual.headlight.diffuse = [lit.headlight] * 3
    spec.visual.quality.shadowsize = shadow_px


def _sky(spec: mujoco.MjSpec, lighting: Lighting) -> None:
    """A gradient skybox (a dim room rather than black space); it has no depth (invalid)."""
    level = 0.25 + 0.5 * lighting.fill_diffuse
    tint = np.asarray(lighting.key_diffuse) / max(lighting.key_diffuse)
    spec.add_texture(
        name="render_sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=list(level * tint),
        rgb2=list(0.3 * level * tint),
        width=256,
        height=1536,
    )


def _tool_geoms(spec: mujoco.MjSpec, embodiment: Embodiment, tool: str) -> list[Any]:
    """The visible geoms (groups 0-2) of the tool's subtree in `spec`."""
    model = compile_spec(spec, f"{embodiment.name}: the rendered scene")
    root = model.body(tool_root_body(model, embodiment, tool)).name
    geoms = spec.body(root).find_all(mujoco.mjtObj.mjOBJ_GEOM)
    return [g for g in geoms if g.group < VISIBLE_GROUPS]


def _paint_tool(
    spec: mujoco.MjSpec,
    embodiment: Embodiment,
    tool: str,
    rgb: tuple[float, float, float],
    specular: float,
) -> None:
    """One untextured material of colour `rgb` on all the tool's visible geoms."""
    spec.add_material(
        name="render_tool_paint", rgba=[*rgb, 1.0], specular=specular, shininess=specular
    )
    for geom in _tool_geoms(spec, embodiment, tool):
        geom.material = "render_tool_paint"
        geom.rgba = [0.5, 0.5, 0.5, 1.0]  # MuJoCo's default: the material's colour applies


def _texture_tool(
    spec: mujoco.MjSpec, embodiment: Embodiment, tool: str, image: np.ndarray
) -> None:
    """Give the tool's visible geoms a random high-contrast texture.

    A cube texture: every face of every part shows the whole pattern (about four blobs across),
    so each part has both colours; a world-scaled 2D texture would show the same corner of the
    pattern on all the small parts near their origins."""
    geoms = _tool_geoms(spec, embodiment, tool)
    material = add_texture_material(
        spec, "render_tool_mat", image, kind=mujoco.mjtTexture.mjTEXTURE_CUBE, specular=0.2
    )
    for geom in geoms:
        geom.material = material
        geom.rgba = [0.5, 0.5, 0.5, 1.0]  # MuJoCo's default: the material's colour applies
