"""The randomized scene family (`RenderOptions(scene="randomized")`): what a seed draws.

Wider than the demo's scenes, for benchmarks on conditions nothing was tuned on. Ranges (base
frame, metres, degrees):
- camera `CAMERA_DISTANCE_M` from the workspace centre (the middle of the clip's planned TCP
  path, 5 cm up, as in the demo, before any face-on turn), elevation `CAMERA_ELEVATION_DEG`, azimuth `CAMERA_AZIMUTH_DEG` from the front (+x), vertical
  field of view `CAMERA_FOVY_DEG` (`sampling.sample_camera`);
- `LIGHTS` lights of random colour and direction (the first casts the shadows);
- table and floor textures from `SURFACES`; `DISTRACTORS` boxes, cylinders and spheres, some of
  the gripper's colour; gripper looks `GRIPPER_LOOKS`; 0-2 occluder bars (`layout`);
- motion: grasp yaw within +-`APPROACH_YAW_DEG`, a yaw change over the transport within
  +-`TRANSPORT_YAW_DEG`, a tilt within +-`TRANSPORT_TILT_DEG` about a random horizontal axis, or
  (with probability `FACE_ON_P`) the approach axis turned face-on to the camera, within
  `FACE_ON_DEVIATION_DEG` of the line of sight, while the cube is carried.

Sampling functions take `numpy.random.Generator`s and are pure, so a seed fixes the scene.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tcidm_core.demos.pick_place import PickPlaceTask
from tcidm_core.render.textures import rgb_from_hsv
from tcidm_core.render.variation import Lamp, Lighting
from tcidm_core.sim.scene import TABLE_CENTER_XY, TABLE_SIZE_XY, Box

CAMERA_DISTANCE_M = (0.7, 1.4)
CAMERA_ELEVATION_DEG = (15.0, 65.0)
CAMERA_AZIMUTH_DEG = (-75.0, 75.0)
CAMERA_FOVY_DEG = (40.0, 65.0)
LIGHTS = (1, 4)
SURFACES = ("plain", "noise", "checker", "photo", "wood")
GRIPPER_LOOKS = ("stock", "dark", "light")
STOCK_RGB = (0.13, 0.13, 0.14)
"""The 2F-85's dominant stock colour (its grey and dark materials, `tcidm_plugins/franka_2f85/robotiq_2f85.xml`)."""
DISTRACTORS = (3, 6)
SHAPES = ("box", "cylinder", "sphere")
OCCLUDERS = (0, 2)
APPROACH_YAW_DEG = 90.0
TRANSPORT_YAW_DEG = 90.0
TRANSPORT_TILT_DEG = 30.0
FACE_ON_P = 0.35
FACE_ON_DEVIATION_DEG = 15.0
FACE_ON_Z_M = (0.25, 0.4)
FPS = 30.0


def sample_task(rng: np.random.Generator) -> tuple[PickPlaceTask, bool]:
    """A pick-and-place task with wide grasp and transport rotations; True if it is to turn
    face-on to the camera (`face_on`). Cube and target as in the demo (`expert.sample_task`)."""
    while True:
        cube = np.array([rng.uniform(0.42, 0.62), rng.uniform(-0.25, 0.25)])
        angle = rng.uniform(0, 2 * np.pi)
        target = cube + rng.uniform(0.2, 0.35) * np.array([np.cos(angle), np.sin(angle)])
        if 0.35 <= target[0] <= 0.65 and abs(target[1]) <= 0.3:
            break
    grasp = np.deg2rad(rng.uniform(-APPROACH_YAW_DEG, APPROACH_YAW_DEG))
    place = grasp + np.deg2rad(rng.uniform(-TRANSPORT_YAW_DEG, TRANSPORT_YAW_DEG))
    task = PickPlaceTask(
        cube_xy=(float(cube[0]), float(cube[1])),
        target_xy=(float(target[0]), float(target[1])),
        fps=FPS,
        cube_yaw_rad=float(grasp),
        place_yaw_rad=float(place),
        carry_tilt_rad=float(np.deg2rad(rng.uniform(-TRANSPORT_TILT_DEG, TRANSPORT_TILT_DEG))),
        carry_tilt_axis_rad=float(rng.uniform(0.0, np.pi)),
        face_roll_rad=float(np.deg2rad(rng.uniform(-30.0, 30.0))),
        face_z_m=float(rng.uniform(*FACE_ON_Z_M)),
    )
    return task, bool(rng.random() < FACE_ON_P)


def face_camera(task: PickPlaceTask, eye_m: np.ndarray, rng: np.random.Generator) -> PickPlaceTask:
    """`task` with its approach axis turned towards the camera at `eye_m` half way through the
    transport, off the line of sight by up to `FACE_ON_DEVIATION_DEG` in a random direction."""
    mid = np.array([*(0.5 * (np.array(task.cube_xy) + task.target_xy)), task.face_z_m])
    sight = (np.asarray(eye_m, float) - mid) / np.linalg.norm(eye_m - mid)
    side = np.cross(sight, rng.normal(size=3))
    side /= np.linalg.norm(side)
    tilt = np.deg2rad(rng.uniform(0.0, FACE_ON_DEVIATION_DEG))
    direction = np.cos(tilt) * sight + np.sin(tilt) * side
    return replace(task, face_dir=tuple(float(v) for v in direction))  # type: ignore[arg-type]


def sample_distractors(
    rng: np.random.Generator, task: PickPlaceTask, count: tuple[int, int]
) -> tuple[Box, ...]:
    """`count` = (min, max) static boxes, cylinders and spheres on the table, grey for now
    (`paint_distractors` colours them), clear of the cube-to-target corridor.

    Each keeps 0.1 m + its half diagonal from the segment cube -> target, 0.35 m from the robot
    base and does not overlap the others; at most 0.16 m tall."""
    n = int(rng.integers(count[0], count[1] + 1))
    a, b = np.array(task.cube_xy), np.array(task.target_xy)
    cx, cy = TABLE_CENTER_XY
    sx, sy = TABLE_SIZE_XY
    objects: list[Box] = []
    placed: list[tuple[np.ndarray, float]] = []
    for _ in range(200 * max(n, 1)):
        if len(objects) == n:
            break
        shape = str(rng.choice(SHAPES))
        if shape == "box":
            half = (rng.uniform(0.015, 0.06), rng.uniform(0.015, 0.06), rng.uniform(0.01, 0.08))
        elif shape == "cylinder":
            r = rng.uniform(0.015, 0.045)
            half = (r, r, rng.uniform(0.02, 0.08))
        else:
            r = rng.uniform(0.02, 0.05)
            half = (r, r, r)
        reach = float(np.hypot(half[0], half[1]))
        p = np.array(
            [
                rng.uniform(cx - sx / 2 + reach + 0.03, cx + sx / 2 - reach - 0.03),
                rng.uniform(cy - sy / 2 + reach + 0.03, cy + sy / 2 - reach - 0.03),
            ]
        )
        s = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        if np.linalg.norm(p - (a + s * (b - a))) < 0.1 + reach or np.linalg.norm(p) < 0.35:
            continue
        if any(np.linalg.norm(p - q) < reach + rq + 0.02 for q, rq in placed):
            continue
        placed.append((p, reach))
        objects.append(
            Box(
                name=f"distractor{len(objects)}",
                half_size_m=tuple(float(h) for h in half),  # type: ignore[arg-type]
                pos_m=(float(p[0]), float(p[1]), float(half[2])),
                rgba=(0.5, 0.5, 0.5, 1.0),
                yaw_rad=float(rng.uniform(-np.pi, np.pi)),
                shape=shape,
            )
        )
    return tuple(objects)


def sample_gripper_look(rng: np.random.Generator) -> tuple[str, tuple[float, float, float]]:
    """A look from `GRIPPER_LOOKS` and its dominant colour (RGB in [0, 1])."""
    look = str(rng.choice(GRIPPER_LOOKS))
    return look, gripper_rgb(rng, look)


def gripper_rgb(rng: np.random.Generator, look: str) -> tuple[float, float, float]:
    """The paint of a look: "dark" near-black, "light" light grey with a faint tint, "stock"
    the stock colour; the random numbers are drawn for every look (a forced look changes no
    other draw)."""
    dark = rng.uniform(0.02, 0.07)
    light = rng.uniform(0.6, 0.9) * (1.0 + rng.uniform(-0.05, 0.05, 3))
    if look == "dark":
        rgb = np.full(3, dark)
    elif look == "light":
        rgb = light.clip(0, 1)
    else:
        rgb = np.array(STOCK_RGB)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


def paint_distractors(
    rng: np.random.Generator,
    objects: tuple[Box, ...],
    gripper_rgb: tuple[float, float, float],
    all_gripper: bool,
) -> tuple[tuple[Box, ...], int]:
    """Colour `objects`: 1 to half of them (all with `all_gripper`) in the gripper's colour
    (+-10 % per channel), the others random; returns them and the number gripper-coloured."""
    n = len(objects)
    k = int(rng.integers(1, max(1, n // 2) + 1)) if n else 0
    order = rng.permutation(n)
    k = n if all_gripper else k
    painted = list(objects)
    for rank, i in enumerate(order):
        random_rgb = rgb_from_hsv(rng.random(), rng.uniform(0.1, 0.9), rng.uniform(0.15, 0.95))
        jitter = 1.0 + rng.uniform(-0.1, 0.1, 3)
        rgb = (np.asarray(gripper_rgb) * jitter).clip(0, 1) if rank < k else random_rgb
        painted[i] = replace(objects[i], rgba=(float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0))
    return tuple(painted), k


def sample_lighting(rng: np.random.Generator) -> Lighting:
    """`LIGHTS` lights: each from a random azimuth at 20-85 deg elevation, of a random hue
    (saturation up to 0.5) and level; ambient 0.05-0.3, headlight 0-0.4. The fill light is off."""
    n = int(rng.integers(LIGHTS[0], LIGHTS[1] + 1))
    lamps = []
    for i in range(n):
        az = rng.uniform(0, 2 * np.pi)
        el = np.deg2rad(rng.uniform(20, 85))
        to_light = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        level = rng.uniform(0.4, 0.9) / (1.0 if i == 0 else np.sqrt(n))
        rgb = level * rgb_from_hsv(rng.random(), rng.uniform(0.0, 0.5), 1.0)
        lamps.append(
            Lamp(
                dir=tuple(float(v) for v in -to_light),  # type: ignore[arg-type]
                diffuse=tuple(float(v) for v in rgb.clip(0, 1)),  # type: ignore[arg-type]
            )
        )
    key, extra = lamps[0], tuple(lamps[1:])
    return Lighting(
        key_dir=key.dir,
        key_diffuse=key.diffuse,
        fill_diffuse=0.0,
        ambient=float(rng.uniform(0.05, 0.3)),
        headlight=float(rng.uniform(0.0, 0.4)),
        extra=extra,
    )


def sample_surfaces(rng: np.random.Generator, table: str) -> tuple[str, str]:
    """Table texture (`table`, or drawn from `SURFACES` if "auto") and floor texture (drawn)."""
    drawn_table, floor = (str(v) for v in rng.choice(SURFACES, size=2))
    return (drawn_table if table == "auto" else table), floor
