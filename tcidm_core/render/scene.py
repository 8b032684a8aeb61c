"""The rendered scene's MjSpec: the embodiment's MJCF with a `SceneVariation`'s lights, sky,
surfaces, distractors, tool look, occluders and the bundle camera `render`.

Frames: the robot base frame is the world frame; the table top is z = 0 (`tcidm_core.sim.scene`).
Positions in metres. What a seed varies: `render.variation`; how it is drawn: `render.sampling`.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.demos.pick_place import CUBE_HALF_M
from tcidm_core.embodiment import Embodiment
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
from tcidm_core.render.tool import paint_tool, texture_tool
from tcidm_core.render.variation import Lighting, Occluder, SceneVariation
from tcidm_core.sim.scene import Box, Marker, compose_scene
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
        texture_tool(spec, embodiment, tool, blob_texture(rng))
    elif variation.gripper_rgb is not None:
        matte = variation.gripper_texture == "dark"
        paint_tool(spec, embodiment, tool, variation.gripper_rgb, 0.1 if matte else 0.35)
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
