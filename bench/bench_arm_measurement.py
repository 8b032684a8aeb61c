"""How far the frame-0-depth arm fit's measurement alone sits from the truth, per bench scenario.

    .venv/bin/python bench/bench_arm_measurement.py --cache DIR     # the 6 perception scenarios
    .venv/bin/python bench/bench_arm_measurement.py --cache DIR --every 30 --scenarios 2

On every `--every`-th frame the arm's silhouette fit (`arm_fit.py`) starts at the true
joints and runs against that frame's colour posterior, with the colour model learnt along the
true trajectory and the effector at the model level nearest its true opening. With a weak prior
(0.5 rad) the result shows where the contour measurements alone put the TCP; with the prior at
the truth (0.05 rad) how much of that the prior hides. When the weak-prior error is as large as
the tracker's (`tcidm bench perception`, "frame-0 depth"), better tracking cannot help: the
segmentation must improve. `--cache` shares the folders of `tcidm bench perception --cache`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tcidm_core.bench.perception import SCENARIOS, pose_errors
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.settings import PerceptionSettings
from tcidm_core.perception.solve.arm_silhouette import ArmSilhouetteRefiner
from tcidm_core.perception.solve.tool_model import articulated_models
from tcidm_core.perception.tracking.tracker import ToolTracker
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle
from tcidm_core.render.ground_truth import FILENAME as GT_FILENAME

PRIORS_RAD = {"weak prior (0.5 rad)": 0.5, "prior at truth (0.05 rad)": 0.05}


def measure(folder: Path, every: int) -> dict[str, tuple[float, float]]:
    """Mean TCP error (cm, deg) of the fit from the true joints, per prior."""
    embodiment = load_registry().create("franka_2f85")
    tool = next(iter(embodiment.config.tools))
    bundle, truth = load_bundle(folder), GroundTruth.load(folder / GT_FILENAME)
    models = articulated_models(embodiment, tool)
    settings = PerceptionSettings()
    tracker = ToolTracker(
        tool, models, bundle.camera, truth.T_base_tcp[0], bundle.depth0_m, settings, None
    )
    assert bundle.q0 is not None
    arm = ArmSilhouetteRefiner(
        embodiment,
        tool,
        models,
        bundle.camera,
        bundle.q0,
        tracker.level,
        bundle.frames[0],
        bundle.depth0_m,
    )
    errors: dict[str, list[tuple[float, float]]] = {name: [] for name in PRIORS_RAD}
    no_tracks = np.zeros((0, 2)), np.zeros((0, 3))
    openings_m = np.array([float(m.aperture_m or 0.0) for m in models])
    for t in range(1, bundle.n_frames):
        q_true = truth.q[t][arm.arm.joint_index]
        level = int(np.argmin(np.abs(openings_m - truth.aperture_m[t])))  # the true opening
        arm.arm.set(q_true, level)
        if t % every == 0:
            T_true = arm.arm.T_base_tcp()
            rgb = bundle.frames[t]
            frame = arm.frame(rgb)
            for name, prior_rad in PRIORS_RAD.items():
                info = arm.options.line_info * 20.0 / prior_rad**2 * np.eye(q_true.size)
                q = q_true
                for _ in range(2):
                    q = arm.fit(q, level, frame, *no_tracks, q_true, info)
                arm.arm.set(q, level)
                dp, dr = pose_errors(arm.arm.T_base_tcp()[None], T_true[None])
                errors[name].append((float(dp[0]), float(dr[0])))
            arm.arm.set(q_true, level)
        arm.learn(bundle.frames[t])
    return {name: tuple(np.mean(e, axis=0)) for name, e in errors.items()}  # type: ignore[misc]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, required=True, help="folder of rendered scenarios")
    parser.add_argument("--every", type=int, default=10, help="fit every N-th frame")
    parser.add_argument("--scenarios", type=int, default=len(SCENARIOS))
    args = parser.parse_args()
    embodiment = load_registry().create("franka_2f85")
    print(f"arm fit from the true joints, every {args.every}th frame (TCP error cm / deg)")
    print(f"{'seed':>4} {'gripper':9}" + "".join(f"{name:>28}" for name in PRIORS_RAD))
    total: dict[str, list[tuple[float, float]]] = {name: [] for name in PRIORS_RAD}
    for seed, texture, occluder in SCENARIOS[: args.scenarios]:
        folder = args.cache / f"perception_seed{seed}_640x480"
        if not (folder / GT_FILENAME).is_file():
            options = RenderOptions(
                seed=seed,
                width=640,
                height=480,
                gripper_texture=texture,
                occluder=occluder,
                gt_depth=True,
                gt_masks=False,  # type: ignore[arg-type]
            )
            render_bundle(embodiment, folder, options)
        result = measure(folder, args.every)
        cells = "".join(f"{f'{cm:.2f} / {deg:.2f}':>28}" for cm, deg in result.values())
        print(f"{seed:>4} {texture:9}{cells}", flush=True)
        for name, value in result.items():
            total[name].append(value)
    cells = "".join(f"{'{:.2f} / {:.2f}'.format(*np.mean(v, axis=0)):>28}" for v in total.values())
    print(f"{'mean':>4} {'':9}{cells}")


if __name__ == "__main__":
    main()
