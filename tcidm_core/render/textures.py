"""Procedural textures (RGB uint8 images, H x W x 3) and their MuJoCo materials.

Images are generated with numpy/OpenCV from a `numpy.random.Generator`, so a seed fixes them.
They enter a model as texture `data` in an `MjSpec`: no files are written.
"""

from __future__ import annotations

import colorsys

import cv2
import mujoco
import numpy as np


def _smooth_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Band-limited noise in [0, 1] on a size x size grid with about `cells` blobs per side."""
    coarse = rng.random((cells, cells))
    return cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC).clip(0.0, 1.0)


def rgb_from_hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, s, v))


def blob_texture(rng: np.random.Generator, size: int = 256, cells: int = 4) -> np.ndarray:
    """A high-contrast two-colour blob pattern (dark vs light, random hues) with fine speckle.

    About `cells` blobs per side plus smaller ones at 2.5x that density give corners at more than
    one scale; the two colours differ by at least 0.6 in value (HSV), so the pattern survives
    shading.
    """
    field = 0.6 * _smooth_noise(rng, size, cells) + 0.4 * _smooth_noise(rng, size, int(2.5 * cells))
    mask = field > np.median(field)
    dark = rgb_from_hsv(rng.random(), rng.uniform(0.3, 1.0), rng.uniform(0.05, 0.25))
    light = rgb_from_hsv(rng.random(), rng.uniform(0.0, 0.7), rng.uniform(0.85, 1.0))
    img = np.where(mask[..., None], light, dark)
    img += rng.normal(0.0, 0.04, img.shape)
    return (img.clip(0.0, 1.0) * 255).astype(np.uint8)


def wood_texture(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """Wood-like planks: warped growth rings along x, plank seams, a random warm hue."""
    y, x = np.mgrid[0:size, 0:size] / size
    warp = 0.08 * _smooth_noise(rng, size, 6) + 0.01 * _smooth_noise(rng, size, 40)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (rng.uniform(18, 30) * (y + warp) + 3 * x * warp))
    rings = rings ** rng.uniform(1.5, 3.0)
    hue = rng.uniform(0.05, 0.11)
    base = rgb_from_hsv(hue, rng.uniform(0.45, 0.7), rng.uniform(0.55, 0.8))
    grain = rgb_from_hsv(hue, rng.uniform(0.6, 0.85), rng.uniform(0.3, 0.45))
    img = base * (1 - rings[..., None]) + grain * rings[..., None]
    planks = int(rng.integers(3, 7))
    seam = np.abs(((y * planks) % 1.0) - 0.5) > 0.49
    img[seam] *= 0.6
    img *= 1.0 + 0.06 * (_smooth_noise(rng, size, 3)[..., None] - 0.5)
    return (img.clip(0.0, 1.0) * 255).astype(np.uint8)


def random_texture(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """A low-contrast random mottled surface of one random colour (a table cloth, a painted top)."""
    colour = rgb_from_hsv(rng.random(), rng.uniform(0.1, 0.6), rng.uniform(0.4, 0.85))
    shade = 0.8 + 0.4 * _smooth_noise(rng, size, int(rng.integers(4, 24)))
    img = colour * shade[..., None] + rng.normal(0.0, 0.02, (size, size, 3))
    return (img.clip(0.0, 1.0) * 255).astype(np.uint8)


def noise_texture(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """Two random colours mixed by band-limited noise of random scale and contrast, with grain."""
    c0 = rgb_from_hsv(rng.random(), rng.uniform(0.0, 0.7), rng.uniform(0.2, 0.9))
    c1 = rgb_from_hsv(rng.random(), rng.uniform(0.0, 0.7), rng.uniform(0.2, 0.9))
    field = _smooth_noise(rng, size, int(rng.integers(8, 64)))
    img = (
        c0
        + (c1 - c0) * field[..., None]
        + rng.normal(0.0, rng.uniform(0.01, 0.06), (size, size, 3))
    )
    return (img.clip(0.0, 1.0) * 255).astype(np.uint8)


def checker_texture(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """A checkerboard of 4-16 squares per side in two random colours (tiles, a chess cloth)."""
    cells = int(rng.integers(4, 17))
    c0 = rgb_from_hsv(rng.random(), rng.uniform(0.0, 0.6), rng.uniform(0.1, 0.5))
    c1 = rgb_from_hsv(rng.random(), rng.uniform(0.0, 0.6), rng.uniform(0.55, 0.95))
    y, x = np.mgrid[0:size, 0:size] * cells // size
    img = np.where(((x + y) % 2 == 0)[..., None], c0, c1) + rng.normal(0.0, 0.02, (size, size, 3))
    return (img.clip(0.0, 1.0) * 255).astype(np.uint8)


def photo_texture(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """Photo-like clutter: smooth noise at four scales, soft colour blobs and fine grain.

    Not a photograph, but with its statistics' main traits: a falling spectrum (structure at
    every scale), a few dominant colours in patches, and shading gradients across the image."""
    base = rgb_from_hsv(rng.random(), rng.uniform(0.1, 0.5), rng.uniform(0.35, 0.75))
    img = np.broadcast_to(base, (size, size, 3)).copy()
    for cells, amp in ((3, 0.25), (8, 0.15), (24, 0.08), (96, 0.05)):
        img *= 1.0 + amp * (2 * _smooth_noise(rng, size, cells)[..., None] - 1)
    for _ in range(int(rng.integers(4, 12))):
        colour = rgb_from_hsv(rng.random(), rng.uniform(0.2, 0.9), rng.uniform(0.2, 0.95))
        blob = _smooth_noise(rng, size, int(rng.integers(3, 10)))
        mask = (blob > rng.uniform(0.6, 0.85)).astype(np.float64)
        sigma = rng.uniform(1.0, 6.0) * size / 256
        weight = np.asarray(cv2.GaussianBlur(mask, (0, 0), sigma), np.float64)[..., None]
        img = img * (1 - weight) + colour * weight
    img += rng.normal(0.0, 0.015, img.shape)
    return (img.clip(0.0, 1.0) * 255).astype(np.uint8)


def add_texture_material(
    spec: mujoco.MjSpec,
    name: str,
    image: np.ndarray,
    kind: mujoco.mjtTexture = mujoco.mjtTexture.mjTEXTURE_2D,
    texrepeat: tuple[float, float] = (1.0, 1.0),
    texuniform: bool = False,
    specular: float = 0.3,
    shininess: float = 0.3,
) -> str:
    """Add texture `name`_tex from an RGB image and material `name` using it; returns `name`.

    A 2D texture spans each face of a box `texrepeat` times, or with `texuniform` repeats
    `texrepeat` times per metre on every surface (the same texel size on large and small parts).
    """
    height, width = image.shape[:2]
    tex = spec.add_texture(name=f"{name}_tex", type=kind, width=width, height=height, nchannel=3)
    tex.data = np.ascontiguousarray(image, dtype=np.uint8).tobytes()
    spec.add_material(
        name=name,
        textures=["", f"{name}_tex"],
        texrepeat=list(texrepeat),
        texuniform=texuniform,
        specular=specular,
        shininess=shininess,
    )
    return name
