"""`tcidm train retargeter --hand NAME`: fit the learned retargeter of one hand.

Samples poses of the authored human-hand model (`human.py`, seeded) and, for as many again, the
same poses with each finger's root -> tip vector turned and shortened at random (`perturb_tips`:
a detector's hand shapes are not the model's), labels them with the optimisation retargeter,
fits the MLP (`learned.py`) on closure with an MSE loss, writes the safetensors weights and a
loss-curve PNG. Held-out poses (a different seed) are for the benchmark.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from tcidm_core.hands import human
from tcidm_core.hands.learned import HIDDEN, _torch, build_mlp, features, save_weights
from tcidm_core.hands.optimisation import OptimisationRetargeter
from tcidm_core.hands.robot_hand import RobotHand

TRAIN_SEED = 0
HELD_OUT_SEED = 12345


TIP_TURN_SD_RAD = np.deg2rad(15.0)
"""Standard deviation of the angle by which `perturb_tips` turns a finger's root -> tip vector."""
TIP_SCALE = (0.75, 1.05)
"""Range of the factor by which `perturb_tips` scales a finger's root -> tip vector (kept no
longer than the finger's bone length)."""


@dataclass(frozen=True)
class TrainSettings:
    """`poses` authored poses, and as many again perturbed (`perturb_tips`) when `perturbed`."""

    poses: int = 12000
    perturbed: bool = True
    epochs: int = 300
    batch: int = 512
    lr: float = 2e-3
    seed: int = TRAIN_SEED
    hidden: tuple[int, ...] = HIDDEN


@dataclass(frozen=True)
class TrainResult:
    weights: Path
    loss_png: Path
    train_loss: list[float]
    val_loss: list[float]
    label_s: float
    fit_s: float


def perturb_tips(kp_wrist: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Keypoints (N, 21, 3, wrist frame, m) whose fingertips are moved: each finger's root ->
    tip vector turned by N(0, `TIP_TURN_SD_RAD`) towards a random direction and scaled by a
    factor in `TIP_SCALE`, never beyond the finger's bone length."""
    kp = np.array(kp_wrist, dtype=np.float64)
    vec = kp[:, human.TIP_IDS] - kp[:, human.ROOT_IDS]  # (N, 5, 3)
    axis = np.cross(vec, rng.normal(size=vec.shape))  # normal to the vector, any direction
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    angle = rng.normal(0.0, TIP_TURN_SD_RAD, vec.shape[:2])[..., None]
    turned = vec * np.cos(angle) + np.cross(axis, vec) * np.sin(angle)  # Rodrigues, k . v = 0
    length = human.chain_lengths(kp)[..., None]
    scale = rng.uniform(*TIP_SCALE, vec.shape[:2])[..., None]
    new = turned * np.minimum(
        scale, length / np.maximum(np.linalg.norm(vec, axis=-1, keepdims=True), 1e-9)
    )
    kp[:, human.TIP_IDS] = kp[:, human.ROOT_IDS] + new
    return kp


def labelled_poses(
    hand: RobotHand, n: int, seed: int, progress: bool = False, perturbed: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """n sampled right-hand keypoint sets (N, 21, 3), and n perturbed ones (`perturb_tips`)
    after them when `perturbed`, with their optimisation ctrl (N, 6)."""
    rng = np.random.default_rng(seed)
    kp = human.keypoints(human.sample_poses(n, rng))
    if perturbed:
        kp = np.concatenate([kp, perturb_tips(kp, rng)])
    opt = OptimisationRetargeter(hand)
    ctrl = np.empty((kp.shape[0], hand.n_actuators))
    for k in tqdm(range(kp.shape[0]), desc=f"label {hand.name}", disable=not progress, unit="pose"):
        ctrl[k] = opt.solve_one(kp[k])
    return kp, ctrl


def train(
    hand: RobotHand, out: Path, settings: TrainSettings, progress: bool = True
) -> TrainResult:
    torch = _torch()
    torch.manual_seed(settings.seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a small MLP: threads only add contention on a shared CPU
    try:
        return _train(hand, out, settings, progress, torch)
    finally:
        torch.set_num_threads(threads)


def _train(
    hand: RobotHand, out: Path, settings: TrainSettings, progress: bool, torch
) -> TrainResult:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    kp, ctrl = labelled_poses(hand, settings.poses, settings.seed, progress, settings.perturbed)
    label_s = time.perf_counter() - t0
    order = np.random.default_rng(settings.seed).permutation(len(kp))  # both kinds in validation
    x = torch.from_numpy(features(kp[order]).astype(np.float32))
    y = torch.from_numpy(hand.closure_from_ctrl(ctrl[order]).astype(np.float32))
    n_val = max(1, len(x) // 10)
    x_val, y_val, x_tr, y_tr = x[:n_val], y[:n_val], x[n_val:], y[n_val:]
    net = build_mlp(hand.n_actuators, settings.hidden)
    optim = torch.optim.AdamW(net.parameters(), lr=settings.lr, weight_decay=1e-5)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(optim, settings.epochs)
    gen = torch.Generator().manual_seed(settings.seed)
    train_loss, val_loss = [], []
    t1 = time.perf_counter()
    bar = tqdm(range(settings.epochs), desc=f"train {hand.name}", disable=not progress)
    for _ in bar:
        net.train()
        perm = torch.randperm(len(x_tr), generator=gen)
        total = 0.0
        for i in range(0, len(x_tr), settings.batch):
            idx = perm[i : i + settings.batch]
            loss = torch.nn.functional.mse_loss(net(x_tr[idx]), y_tr[idx])
            optim.zero_grad()
            loss.backward()
            optim.step()
            total += float(loss.detach()) * len(idx)
        sched.step()
        net.eval()
        with torch.no_grad():
            val = float(torch.nn.functional.mse_loss(net(x_val), y_val))
        train_loss.append(total / len(x_tr))
        val_loss.append(val)
        bar.set_postfix(train=f"{train_loss[-1]:.2e}", val=f"{val:.2e}")
    fit_s = time.perf_counter() - t1
    out = Path(out)
    save_weights(net, out, hand.name, settings.hidden)
    png = out.with_suffix(".loss.png")
    write_loss_png(png, train_loss, val_loss, f"{hand.name} retargeter (MSE on closure)")
    return TrainResult(out, png, train_loss, val_loss, label_s, fit_s)


def write_loss_png(path: Path, train: list[float], val: list[float], title: str) -> None:
    """Log-scale loss curves drawn with OpenCV (no plotting dependency)."""
    w, h, m = 640, 400, 50
    img = np.full((h, w, 3), 255, np.uint8)
    logs = np.log10(np.maximum(np.array([train, val]), 1e-12))
    lo, hi = float(logs.min()), float(logs.max()) + 1e-9
    cv2.rectangle(img, (m, m), (w - m, h - m), (0, 0, 0), 1)
    for curve, colour in zip(logs, ((200, 80, 0), (0, 120, 220))):
        xs = m + np.arange(len(curve)) * (w - 2 * m) / max(len(curve) - 1, 1)
        ys = h - m - (curve - lo) / (hi - lo) * (h - 2 * m)
        pts = np.column_stack([xs, ys]).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, colour, 2)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(img, title, (m, 30), font, 0.5, (0, 0, 0), 1)
    cv2.putText(img, f"1e{hi:.1f}", (2, m + 5), font, 0.4, (0, 0, 0), 1)
    cv2.putText(img, f"1e{lo:.1f}", (2, h - m), font, 0.4, (0, 0, 0), 1)
    cv2.putText(img, f"epoch {len(train)}", (w - m - 70, h - m + 20), font, 0.4, (0, 0, 0), 1)
    cv2.putText(img, "train", (w - m - 120, m + 20), font, 0.45, (200, 80, 0), 1)
    cv2.putText(img, "validation", (w - m - 120, m + 40), font, 0.45, (0, 120, 220), 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
