"""MediaPipe on the rendered human-hand clips: detection rate, keypoint and wrist error, success.

Per task (ball, cloth), scene seed and plan-video size: the fraction of frames in which MediaPipe
finds a hand, the wrist-frame 3D keypoint error (mm, mean over the detected frames, against the
render's `ground_truth.npz`), the frame-0 wrist error (mm, PnP of the landmarks + depth) and the
mean wrist error of the whole track (mm); then, per robot hand, task and seed,
`run_hand_task` success with MediaPipe keypoints beside the oracle (the render's ground truth)
at the first size. Needs the MediaPipe landmarker (`./run setup-hand`). Seeds 0-3 were looked at
while tuning the render; the default seeds are held out.

    MUJOCO_GL=egl .venv/bin/python bench/bench_hand_perception.py [--sizes 640x480,320x240]
        [--seeds 100,101,102] [--hands inspire_rh56,brainco_revo2] [--out tcidm_out/bench_hands]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tcidm_core.demos.hand_tasks import TASKS, render_hand_bundle, run_hand_task
from tcidm_core.perception.hands.landmarker import HandLandmarker, keypoints_in_wrist_frame
from tcidm_core.perception.hands.pipeline import perceive_hand
from tcidm_core.registry import load_registry


def detection(bundle: Path) -> dict[str, float]:
    """Detection rate and keypoint error (mm, wrist frame) of MediaPipe on every frame."""
    from tcidm_core.perception.bundle import load_bundle

    frames = load_bundle(bundle).frames
    with np.load(bundle / "ground_truth.npz", allow_pickle=False) as gt:
        kp_gt = gt["keypoints"]
    lm = HandLandmarker()
    errs: list[float] = []
    try:
        for k, rgb in enumerate(frames):
            det = lm.detect(rgb)
            if det is not None:
                kp = keypoints_in_wrist_frame(det.world_m, "right")
                errs.append(float(np.linalg.norm(kp - kp_gt[k], axis=-1).mean()))
    finally:
        lm.close()
    return {
        "frames": len(frames),
        "detected": len(errs),
        "rate": len(errs) / len(frames),
        "kp_err_mm": float(np.mean(errs) * 1e3) if errs else float("nan"),
    }


def wrist(bundle: Path) -> dict[str, float]:
    """Frame-0 and mean wrist (palm TCP) error (mm) of the MediaPipe pipeline."""
    plan, _ = perceive_hand(bundle, "mediapipe")
    with np.load(bundle / "ground_truth.npz", allow_pickle=False) as gt:
        T_gt = gt["T_base_tcp"]
    err = np.linalg.norm(plan.tools[0].T_base_tcp[:, :3, 3] - T_gt[:, :3, 3], axis=1) * 1e3
    return {"wrist0_mm": float(err[0]), "wrist_mm": float(err.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="640x480")
    ap.add_argument("--seeds", default="100,101,102", help="scene seeds (hand_look.sample_look)")
    ap.add_argument("--hands", default="inspire_rh56,brainco_revo2", help="'' skips the runs")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--out", default="tcidm_out/bench_hands")
    args = ap.parse_args()
    out = Path(args.out)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    tasks = args.tasks.split(",")
    rows = []
    print(f"{'task':6} {'seed':>4} {'size':8} {'detected':>10} {'rate':>6} {'kp err mm':>9} "
          f"{'wrist0 mm':>9} {'wrist mm':>8}")  # fmt: skip
    for task in tasks:
        for seed in seeds:
            for w, h in sizes:
                t0 = time.perf_counter()
                bundle = render_hand_bundle(task, out / f"{task}_{seed}_{w}x{h}", w, h, seed)
                row = {"task": task, "seed": seed, "size": f"{w}x{h}", **detection(bundle)}
                try:
                    row.update(wrist(bundle))
                except Exception as e:  # noqa: BLE001 - a bench row, reported
                    row.update(
                        {"wrist0_mm": float("nan"), "wrist_mm": float("nan"), "error": str(e)}
                    )
                rows.append(row)
                print(
                    f"{task:6} {seed:4d} {row['size']:8} {row['detected']:4d}/{row['frames']:<5d} "
                    f"{row['rate'] * 100:5.1f}% {row['kp_err_mm']:9.1f} {row['wrist0_mm']:9.1f} "
                    f"{row['wrist_mm']:8.1f}   ({time.perf_counter() - t0:.0f} s)",
                    flush=True,
                )
    registry = load_registry()
    w, h = sizes[0]
    for hand in [s for s in args.hands.split(",") if s]:
        for task in tasks:
            for seed in seeds:
                res = {}
                for source in ("mediapipe", "oracle"):
                    try:
                        r = run_hand_task(
                            registry.create(hand), task, out / f"run_{hand}_{task}_{seed}_{source}",
                            w, h, source, seed=seed,
                        )  # fmt: skip
                        res[source] = f"{r['object_moved_m'] * 100:.1f} cm " + (
                            "SUCCESS" if r["success"] else "FAIL"
                        )
                    except Exception as e:  # noqa: BLE001 - a bench row, reported
                        res[source] = f"error: {e}"
                rows.append({"task": task, "hand": hand, "seed": seed, "size": f"{w}x{h}", **res})
                print(
                    f"run {task:6} {hand:14} seed {seed:3d} {w}x{h}: mediapipe {res['mediapipe']}"
                    f" | oracle {res['oracle']}",
                    flush=True,
                )
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_hands.json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
