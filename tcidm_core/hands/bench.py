"""`tcidm bench retarget`: learned vs optimisation retargeter per hand, side by side.

On held-out poses of the human-hand model (a seed the training never saw): fingertip error
against the scaled human keypoints (mm), joint error against the optimisation retargeter (rad),
temporal jitter on smooth open/close sequences with 1.5 mm keypoint noise (mean |second
difference| of the commands, rad/frame^2), and rate (poses/s) one pose at a time and batched.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from tcidm_core.hands import human
from tcidm_core.hands.commands import hand_embodiment, hand_names
from tcidm_core.hands.learned import LearnedRetargeter
from tcidm_core.hands.optimisation import OptimisationRetargeter
from tcidm_core.hands.targets import tip_errors_m
from tcidm_core.hands.train import HELD_OUT_SEED
from tcidm_core.registry import Registry

BATCH = 20000


def open_close_sequences(n_seq: int = 3, frames: int = 90, noise_m: float = 0.0015) -> np.ndarray:
    """(n_seq, frames, 21, 3) smooth open -> closed -> open motions with keypoint noise."""
    rng = np.random.default_rng(HELD_OUT_SEED + 1)
    t = np.linspace(0.0, 1.0, frames)
    out = []
    for _ in range(n_seq):
        phase = rng.uniform(0.0, 0.15, size=5)
        c = 0.5 - 0.5 * np.cos(2 * np.pi * (t[:, None] - phase[None]))
        kp = human.keypoints(human.poses_from_closure(c, rng.uniform(*human.HAND_LENGTH_M)))
        out.append(kp + rng.normal(0.0, noise_m, kp.shape))
    return np.array(out)


def _rate(fn: Callable[[np.ndarray], np.ndarray], kp: np.ndarray, single: bool) -> float:
    start = time.perf_counter()
    if single:
        for k in range(kp.shape[0]):
            fn(kp[k : k + 1])
    else:
        fn(kp)
    return kp.shape[0] / (time.perf_counter() - start)


def bench_hand(emb: object, n_poses: int) -> dict[str, dict[str, float]]:
    hand = emb.hand  # type: ignore[attr-defined]
    opt = OptimisationRetargeter(hand)
    learned = LearnedRetargeter(hand, emb.weights)  # type: ignore[attr-defined]
    kp = human.keypoints(human.sample_poses(n_poses, np.random.default_rng(HELD_OUT_SEED)))
    seqs = open_close_sequences()
    rows: dict[str, dict[str, float]] = {}
    t0 = time.perf_counter()
    ctrl_opt = opt(kp, warm_start=False)
    opt_rate = n_poses / (time.perf_counter() - t0)
    for name, fn in (("optimisation", opt), ("learned", learned)):
        ctrl = ctrl_opt if name == "optimisation" else fn(kp)
        jitter = np.mean([np.abs(np.diff(fn(s), 2, axis=0)).mean() for s in seqs])
        if name == "optimisation":
            single, batched = opt_rate, _rate(lambda x: opt(x), seqs[0], single=False)
        else:
            big = np.tile(kp, (BATCH // n_poses + 1, 1, 1))[:BATCH]
            _rate(fn, big[:100], single=False)  # warm up
            single = _rate(fn, kp[:300], single=True)
            batched = max(_rate(fn, big, single=False) for _ in range(3))
        rows[name] = {
            "tip_mm": float(tip_errors_m(hand, ctrl, kp).mean() * 1e3),
            "tip_p95_mm": float(np.percentile(tip_errors_m(hand, ctrl, kp), 95) * 1e3),
            "joint_rad": float(np.abs(ctrl - ctrl_opt).mean()),
            "jitter": float(jitter),
            "single": single,
            "batched": batched,
        }
    return rows


def run(registry: Registry, hands: list[str] | None, n_poses: int) -> str:
    names = hands or hand_names(registry)
    lines = [
        f"Retargeting benchmark: {n_poses} held-out poses (seed {HELD_OUT_SEED}) of the authored "
        f"human-hand model; jitter on 3 x 90-frame open/close sequences with 1.5 mm noise; "
        f"batched rate on {BATCH} poses, CPU",
        f"{'hand':14} {'retargeter':13} {'tip err mm':>10} {'tip p95':>8} {'joint err rad':>13} "
        f"{'jitter':>9} {'single /s':>10} {'batched /s':>11}",
    ]
    checks = []
    for name in names:
        rows = bench_hand(hand_embodiment(registry, name), n_poses)
        for kind, r in rows.items():
            lines.append(
                f"{name:14} {kind:13} {r['tip_mm']:10.2f} {r['tip_p95_mm']:8.2f} "
                f"{r['joint_rad']:13.4f} {r['jitter']:9.5f} {r['single']:10.0f} {r['batched']:11.0f}"
            )
        lo, ln = rows["optimisation"], rows["learned"]
        checks.append(
            f"{name}: learned - optimisation tip error {ln['tip_mm'] - lo['tip_mm']:+.2f} mm "
            f"(target <= 2: {'PASS' if ln['tip_mm'] - lo['tip_mm'] <= 2.0 else 'FAIL'}); "
            f"single-pose speed-up {ln['single'] / lo['single']:.0f}x (target >= 10: "
            f"{'PASS' if ln['single'] >= 10 * lo['single'] else 'FAIL'}); batched "
            f"{ln['batched']:.0f} poses/s (target >= 10000: "
            f"{'PASS' if ln['batched'] >= 1e4 else 'FAIL'})"
        )
    return "\n".join(lines + checks)
