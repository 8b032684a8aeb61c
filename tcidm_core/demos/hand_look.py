"""What a scene seed varies in a rendered human-hand clip: skin tone, table and floor colours,
lights and the camera (a few centimetres and degrees around the task's framing).

The variation stands in for the spread of a world model's videos of people; its ranges keep the
whole hand inside the image and the back or palm of the hand towards the camera (never edge-on),
and every table colour outside the skin tracker's HSV band (`tracking.hand_track.SKIN_HSV_*`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from tcidm_core.hands.human_mjcf import SKIN_TONES

TABLE_COLOURS = (
    (0.42, 0.46, 0.52),  # blue-grey
    (0.30, 0.42, 0.34),  # green
    (0.24, 0.27, 0.32),  # slate
    (0.48, 0.40, 0.52),  # mauve
    (0.22, 0.40, 0.46),  # teal
    (0.36, 0.36, 0.38),  # mid grey
)
"""Linear RGB table tops: none skin-like (hue outside 0-25 deg or saturation under 40/255)."""
EYE_JITTER_M = 0.04
TARGET_JITTER_M = 0.02
FOVY_DEG = (47.0, 53.0)


@dataclass(frozen=True)
class HandLook:
    """One clip's appearance: colours (linear RGB), light intensities (0-1), light offset and
    camera offsets (m, base frame), vertical field of view (degrees)."""

    skin_rgb: tuple[float, float, float]
    table_rgb: tuple[float, float, float]
    floor_rgb: tuple[float, float, float]
    key_light: float
    fill_light: float
    ambient: float
    fill_offset_m: tuple[float, float, float]
    eye_offset_m: tuple[float, float, float]
    target_offset_m: tuple[float, float, float]
    fovy_deg: float


def _triple(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def sample_look(seed: int) -> HandLook:
    """The appearance scene seed `seed` draws (seed 0 included: no seed is special)."""
    rng = np.random.default_rng([seed, 0x4A4E])
    t = rng.uniform(0.0, len(SKIN_TONES) - 1.0)  # a continuous tone between the listed ones
    i = min(int(t), len(SKIN_TONES) - 2)
    tones = np.array(SKIN_TONES)
    skin = (1.0 - (t - i)) * tones[i] + (t - i) * tones[i + 1]
    table = np.array(TABLE_COLOURS[rng.integers(len(TABLE_COLOURS))])
    table = np.clip(table + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0)
    floor = np.full(3, rng.uniform(0.15, 0.45)) + rng.uniform(-0.03, 0.03, 3)
    return HandLook(
        skin_rgb=_triple(skin),
        table_rgb=_triple(table),
        floor_rgb=_triple(floor),
        key_light=float(rng.uniform(0.55, 0.9)),
        fill_light=float(rng.uniform(0.45, 0.7)),
        ambient=float(rng.uniform(0.1, 0.25)),
        fill_offset_m=_triple(rng.uniform([-0.2, -0.2, 0.05], [0.2, 0.2, 0.3])),
        eye_offset_m=_triple(rng.uniform(-EYE_JITTER_M, EYE_JITTER_M, 3)),
        target_offset_m=_triple(rng.uniform(-TARGET_JITTER_M, TARGET_JITTER_M, 3)),
        fovy_deg=float(rng.uniform(*FOVY_DEG)),
    )


def apply_look(spec: mujoco.MjSpec, look: HandLook, eye: np.ndarray, target: np.ndarray) -> None:
    """Colour the table and floor of a `compose_scene` spec, set its lights, and add a soft
    light beside the camera at `eye` aimed at `target` (m) so that the side it sees is lit."""
    spec.geom("table").rgba = [*look.table_rgb, 1.0]
    floor = spec.texture("scene_floor_tex")
    floor.rgb1 = list(look.floor_rgb)
    floor.rgb2 = [min(c + 0.06, 1.0) for c in look.floor_rgb]
    spec.light("key_light").diffuse = [look.key_light] * 3
    spec.visual.headlight.ambient = [look.ambient] * 3
    spec.visual.headlight.diffuse = [0.2] * 3
    pos = np.asarray(eye) + look.fill_offset_m
    spec.worldbody.add_light(
        name="hand_fill_light", pos=pos, dir=np.asarray(target) - pos,
        diffuse=[look.fill_light] * 3, specular=[0.1] * 3, castshadow=False,
    )  # fmt: skip
