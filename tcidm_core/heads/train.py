"""Fit a `GripperHead` MLP on frozen encoder features; validation is split by scene, not frame."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from tcidm_core.errors import ConfigError
from tcidm_core.heads.dataset import HeadSamples
from tcidm_core.heads.encoders import Encoder
from tcidm_core.heads.gripper_head import ApertureMLP, GripperHead, HeadInfo


@dataclass(frozen=True)
class TrainSettings:
    """Adam on the L1 loss of the normalised aperture; the best validation epoch is kept."""

    epochs: int = 60
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    hidden: tuple[int, ...] = (128, 64)
    val_fraction: float = 0.2
    seed: int = 0


@dataclass
class TrainResult:
    head: GripperHead
    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    best_epoch: int = 0
    train_scenes: tuple[str, ...] = ()
    val_scenes: tuple[str, ...] = ()

    @property
    def val_mae(self) -> float:
        """Validation MAE of the normalised aperture at the kept epoch."""
        return self.val_loss[self.best_epoch] if self.val_loss else float("nan")


def split_scenes(n_scenes: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Scene indices for training and validation (at least one of each)."""
    if n_scenes < 2:
        raise ConfigError(
            f"training needs >= 2 scenes to validate on held-out ones, got {n_scenes}"
        )
    order = np.random.default_rng(seed).permutation(n_scenes)
    n_val = min(n_scenes - 1, max(1, round(val_fraction * n_scenes)))
    return np.sort(order[n_val:]), np.sort(order[:n_val])


def fit_head(
    samples: HeadSamples,
    encoder: Encoder,
    info: HeadInfo,
    settings: TrainSettings | None = None,
    progress: Callable[[int, float, float], None] | None = None,
) -> TrainResult:
    """Encode the crops once, then train the MLP; `progress(epoch, train, val)` per epoch."""
    settings = settings or TrainSettings()
    torch.manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    train_ids, val_ids = split_scenes(len(samples.scenes), settings.val_fraction, settings.seed)
    feats = torch.from_numpy(encoder.encode(samples.crops))
    y = torch.from_numpy(samples.aperture.astype(np.float32))
    is_val = torch.from_numpy(np.isin(samples.scene, val_ids))
    x_tr, y_tr, x_va, y_va = feats[~is_val], y[~is_val], feats[is_val], y[is_val]
    mlp = ApertureMLP(encoder.dim, settings.hidden)
    mlp.mean.copy_(x_tr.mean(0))
    mlp.std.copy_(x_tr.std(0).clamp_min(1e-3))
    opt = torch.optim.Adam(mlp.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
    result = TrainResult(
        GripperHead(info, mlp, encoder),
        train_scenes=tuple(samples.scenes[i] for i in train_ids),
        val_scenes=tuple(samples.scenes[i] for i in val_ids),
    )
    best_state = {k: v.clone() for k, v in mlp.state_dict().items()}
    for epoch in range(settings.epochs):
        mlp.train()
        order = torch.from_numpy(rng.permutation(x_tr.shape[0]))
        total = 0.0
        for start in range(0, order.shape[0], settings.batch_size):
            idx = order[start : start + settings.batch_size]
            loss = torch.nn.functional.l1_loss(mlp(x_tr[idx]), y_tr[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * idx.shape[0]
        mlp.eval()
        with torch.inference_mode():
            val = float(torch.nn.functional.l1_loss(mlp(x_va), y_va))
        result.train_loss.append(total / x_tr.shape[0])
        result.val_loss.append(val)
        if val <= result.val_loss[result.best_epoch]:
            result.best_epoch = epoch
            best_state = {k: v.clone() for k, v in mlp.state_dict().items()}
        if progress is not None:
            progress(epoch, result.train_loss[-1], val)
    mlp.load_state_dict(best_state)
    mlp.eval()
    return result


def plot_losses(results: TrainResult | list[TrainResult], path: Path, stroke_m: float) -> Path:
    """Train and validation L1 loss per epoch (mm of aperture) of each member as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    members = results if isinstance(results, list) else [results]
    for k, result in enumerate(members):
        name = f"member {k}: " if len(members) > 1 else ""
        epochs = np.arange(1, len(result.train_loss) + 1)
        (line,) = ax.plot(
            epochs, np.array(result.train_loss) * stroke_m * 1e3, label=name + "train"
        )
        ax.plot(
            epochs,
            np.array(result.val_loss) * stroke_m * 1e3,
            ls="--",
            color=line.get_color(),
            label=name + "validation (held-out scenes)",
        )
        ax.axvline(result.best_epoch + 1, color=line.get_color(), ls=":", lw=0.8)
    ax.set_xlabel("epoch")
    ax.set_ylabel("aperture MAE (mm)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
