"""Drawing a scene's parts from a `numpy.random.Generator`: lights, distractor boxes, camera, pole.

The functions are pure, so a seed fixes the scene. Frames: the robot base frame is the world
frame; the table top is z = 0 (`tcidm_core.sim.scene`). Positions in metres, angles in degrees
where the name says `_deg`.
"""

from __future__ import annotations

import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.demos.pick_place import PickPlaceTask
from tcidm_core.render.textures import rgb_from_hsv
from tcidm_core.render.variation import Lighting, Occluder
from tcidm_core.sim.scene import TABLE_CENTER_XY, TABLE_SIZE_XY, Box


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
