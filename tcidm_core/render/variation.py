"""What a seed decides of a rendered scene: lighting, distractors, textures, occluders, camera.

Frames: the robot base frame is the world frame; the table top is z = 0 (`tcidm_core.sim.scene`).
Positions in metres. Drawn by `render.sampling` and the layouts; built into a model by
`render.scene.build_spec`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from tcidm_core.camera import PinholeCamera
from tcidm_core.demos.pick_place import PickPlaceTask
from tcidm_core.sim.scene import Box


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
