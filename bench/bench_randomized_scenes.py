"""Randomized scenes (`RenderOptions(scene="randomized")`): re-draw rates, timing, contact sheet.

    .venv/bin/python bench/bench_randomized_scenes.py --seeds 100-107 --sheet sheet.png
    .venv/bin/python bench/bench_randomized_scenes.py --seeds 100-103 --bundle-frames 100

Per seed: the time `plan_scene` takes (task, IK, physics and view checks with their re-draws),
what it drew, and (with `--sheet`) frame 0 and a frame where the cube is carried (the most
face-on frame of a face-on motion, else the middle of the transport) at `--size`, tiled into a
PNG. `--bundle-frames N`: also time `render_bundle` of an N-frame clip per seed.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import mujoco
import numpy as np

from tcidm_core.registry import load_registry
from tcidm_core.render import RenderOptions, plan_scene, render_bundle
from tcidm_core.render.scene import CAMERA, build_spec
from tcidm_core.render.visibility import open_renderer, scene_option
from tcidm_core.sim.replay import replay

CARRY_S = 6.3
"""Plan time (s) of the transport's middle keyframe (`pick_place_plan`, no air grip)."""


def _seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def _frames(embodiment, layout, width: int, height: int, wanted: list[int]) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    """RGB frames (plan indices `wanted`) of the physics replay of `layout`."""
    spec = build_spec(embodiment, layout.motion.tool, layout.variation)
    images: dict[int, np.ndarray] = {}
    state: dict[str, mujoco.Renderer] = {}

    def observe(model: mujoco.MjModel, data: mujoco.MjData, k: int) -> None:
        if k not in wanted:
            return
        if "r" not in state:
            state["r"] = open_renderer(model, width, height)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        state["r"].update_scene(data, camera=CAMERA, scene_option=scene_option())
        images[k] = state["r"].render().copy()

    replay(embodiment, layout.motion.joint_plan, spec, hold_s=0.0, observers=[observe])
    state["r"].close()
    return [images[k] for k in wanted]


def _label(image: np.ndarray, text: str) -> np.ndarray:
    out = cv2.resize(image, (320, 240), interpolation=cv2.INTER_AREA)
    cv2.putText(out, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 3)
    cv2.putText(out, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="100-107", help="seed range A-B (inclusive)")
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--sheet", type=Path, help="write the contact sheet PNG here")
    parser.add_argument("--bundle-frames", type=int, default=0)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    embodiment = load_registry().create("franka_2f85")
    tiles, rows = [], []
    redraws = {"ik": 0, "cube": 0, "view": 0}
    for seed in _seeds(args.seeds):
        options = RenderOptions(scene="randomized", seed=seed, width=width, height=height)
        start = time.perf_counter()
        layout = plan_scene(embodiment, options)
        plan_s = time.perf_counter() - start
        scene = layout.variation.to_json()
        for k, v in scene["redraws"].items():
            redraws[k] += v
        row = (
            f"{seed:>5} {plan_s:6.1f} {scene['redraws']['ik']:>3} {scene['redraws']['cube']:>4} "
            f"{scene['redraws']['view']:>4} {str(scene['face_on']):>6} "
            f"{scene['min_facing_angle_deg']:6.1f} {scene['gripper_texture']:>6} "
            f"{len(scene['occluders']):>3} {len(scene['distractors']):>3} "
            f"{1 + len(scene['lighting'].get('extra', [])):>3} "
            f"{scene['table_texture']:>8}/{scene['floor_texture']:<8}"
            f" {scene['camera']['distance_m']:5.2f} {scene['camera']['elevation_deg']:5.1f} "
            f"{scene['camera']['azimuth_deg']:6.1f} {scene['camera']['fovy_deg']:5.1f}"
        )
        if args.bundle_frames:
            with tempfile.TemporaryDirectory() as tmp:
                opts = RenderOptions(
                    scene="randomized",
                    seed=seed,
                    width=width,
                    height=height,
                    max_frames=args.bundle_frames,
                )
                start = time.perf_counter()
                render_bundle(embodiment, Path(tmp) / "b", opts)
                row += f" {time.perf_counter() - start:6.1f}"
        rows.append(row)
        print(row, flush=True)
        if args.sheet:
            fps = layout.motion.fps
            carry_s = scene["most_facing_time_s"] if scene["face_on"] else CARRY_S
            wanted = [int(layout.motion.frames[0]), int(round(carry_s * fps))]
            f0, carried = _frames(embodiment, layout, width, height, wanted)
            tag = f"seed {seed} {scene['gripper_texture']} occ {len(scene['occluders'])}"
            tiles += [_label(f0, tag), _label(carried, "face-on" if scene["face_on"] else "carry")]
    header = (
        " seed plan_s  ik cube view face_on face_deg   look occ obj lit   table/floor"
        "       dist_m  el_deg az_deg fovy" + (" bundle_s" if args.bundle_frames else "")
    )
    print(header)
    print("\n".join(rows))
    n = len(rows)
    print(f"re-draws per scene: { ({k: v / n for k, v in redraws.items()}) }")
    if args.sheet and tiles:
        while len(tiles) % 4:
            tiles.append(np.zeros_like(tiles[0]))
        sheet = np.vstack([np.hstack(tiles[i : i + 4]) for i in range(0, len(tiles), 4)])
        cv2.imwrite(str(args.sheet), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
        print(f"contact sheet: {args.sheet}")


if __name__ == "__main__":
    main()
