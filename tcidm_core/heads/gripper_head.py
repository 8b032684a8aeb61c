"""`GripperHead`: frozen encoder features of the aligned tool crop -> MLP -> aperture (0..1, m).

The paper's vision-driven state branch: decoupled from the TCP pose branch, except that the crop
follows the perceived TCP pose. A head may hold several MLPs (members, trained alike from
different seeds) and predicts their mean: one MLP's misreads on an unseen scene depend on its
seed, and the mean cancels much of that. Weights are a safetensors file whose metadata records the
encoder, the crop geometry, the stroke it was trained for and the number of members; loading
never unpickles.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.errors import CheckpointError, MissingDependencyError, MissingFileError
from tcidm_core.heads.crop import CropGeometry, tool_crops
from tcidm_core.heads.encoders import Encoder, create_encoder

try:
    import torch
    from safetensors import SafetensorError, safe_open
    from safetensors.torch import save_file
    from torch import nn
except ImportError as exc:  # pragma: no cover - the learn extra is installed by ./run
    raise MissingDependencyError(
        f"the learned gripper head needs the 'learn' extra (pip install -e '.[learn]'): {exc}"
    ) from exc

FORMAT = "tcidm-gripper-head/1"


class ApertureMLP(nn.Module):
    """Standardised features (D) -> hidden ReLU layers -> sigmoid aperture (normalised)."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, dim: int, hidden: tuple[int, ...] = (128, 64), dropout: float = 0.1):
        super().__init__()
        layers: list[nn.Module] = []
        width = dim
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU(), nn.Dropout(dropout)]
            width = h
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        x = (features - self.mean) / self.std
        return torch.sigmoid(self.net(x)).squeeze(-1)


@dataclass(frozen=True)
class HeadInfo:
    """What a weights file was trained with (stored as safetensors metadata)."""

    encoder: str
    stroke_m: float
    hidden: tuple[int, ...]
    geometry: CropGeometry
    trained_on: str = ""
    members: int = 1

    def to_metadata(self) -> dict[str, str]:
        return {
            "format": FORMAT,
            "encoder": self.encoder,
            "stroke_m": repr(self.stroke_m),
            "hidden": json.dumps(list(self.hidden)),
            "geometry": json.dumps(asdict(self.geometry)),
            "trained_on": self.trained_on,
            "members": str(self.members),
        }

    @classmethod
    def from_metadata(cls, meta: dict[str, str], path: Path) -> HeadInfo:
        if meta.get("format") != FORMAT:
            raise CheckpointError(
                f"{path}: not a gripper-head weights file (format {meta.get('format')!r}, "
                f"expected {FORMAT!r})"
            )
        try:
            return cls(
                encoder=meta["encoder"],
                stroke_m=float(meta["stroke_m"]),
                hidden=tuple(int(h) for h in json.loads(meta["hidden"])),
                geometry=CropGeometry(**json.loads(meta["geometry"])),
                trained_on=meta.get("trained_on", ""),
                members=int(meta.get("members", "1")),
            )
        except (KeyError, ValueError, TypeError) as exc:
            raise CheckpointError(f"{path}: corrupt gripper-head metadata ({exc})") from None


class GripperHead:
    """A trained head: encoder + MLP members. `predict` takes frames and the perceived TCP poses."""

    def __init__(
        self, info: HeadInfo, mlps: ApertureMLP | list[ApertureMLP], encoder: Encoder
    ) -> None:
        self.mlps = [m.eval() for m in (mlps if isinstance(mlps, list) else [mlps])]
        self.info = replace(info, members=len(self.mlps))
        self.encoder = encoder
        self.path: Path | None = None

    @classmethod
    def load(cls, path: str | Path, encoder_options: dict[str, Any] | None = None) -> GripperHead:
        path = Path(path)
        if not path.is_file():
            raise MissingFileError(f"gripper-head weights not found: {path}")
        try:
            with safe_open(str(path), framework="pt") as f:
                meta = dict(f.metadata() or {})
                tensors = {key: f.get_tensor(key) for key in f.keys()}
        except (SafetensorError, OSError) as exc:
            raise CheckpointError(f"{path}: unreadable safetensors file ({exc})") from None
        info = HeadInfo.from_metadata(meta, path)
        encoder = create_encoder(info.encoder, info.geometry.size_px, encoder_options)
        mlps = []
        for k in range(info.members):
            prefix = _member_prefix(k, info.members)
            mlp = ApertureMLP(encoder.dim, info.hidden)
            state = {n[len(prefix) :]: t for n, t in tensors.items() if n.startswith(prefix)}
            try:
                mlp.load_state_dict(state)
            except RuntimeError as exc:
                raise CheckpointError(
                    f"{path}: weights do not fit a {info.encoder} head of width {encoder.dim} "
                    f"with {info.members} member(s) ({exc})"
                ) from None
            mlps.append(mlp)
        head = cls(info, mlps, encoder)
        head.path = path
        return head

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        n = len(self.mlps)
        tensors = {
            _member_prefix(k, n) + name: t.detach().contiguous()
            for k, mlp in enumerate(self.mlps)
            for name, t in mlp.state_dict().items()
        }
        save_file(tensors, str(path), metadata=self.info.to_metadata())
        return path

    def crops(
        self, frames_rgb: np.ndarray, camera: PinholeCamera, T_base_tcp: np.ndarray
    ) -> np.ndarray:
        return tool_crops(frames_rgb, camera, T_base_tcp, self.info.stroke_m, self.info.geometry)

    def predict_crops(self, crops_rgb: np.ndarray, batch: int = 512) -> np.ndarray:
        """Normalised aperture (0 closed .. 1 open) of each aligned crop: the members' mean."""
        out = np.empty(crops_rgb.shape[0])
        for start in range(0, crops_rgb.shape[0], batch):
            feats = torch.from_numpy(self.encoder.encode(crops_rgb[start : start + batch]))
            with torch.inference_mode():
                out[start : start + batch] = torch.stack([m(feats) for m in self.mlps]).mean(0)
        return out

    def predict(
        self, frames_rgb: np.ndarray, camera: PinholeCamera, T_base_tcp: np.ndarray
    ) -> np.ndarray:
        """(N, H, W, 3) uint8 frames + perceived (N, 4, 4) TCP poses -> normalised aperture (N,)."""
        return self.predict_crops(self.crops(frames_rgb, camera, T_base_tcp))


def _member_prefix(k: int, members: int) -> str:
    """State-dict key prefix of member k (none for a single-MLP head: the original format)."""
    return f"member{k}." if members > 1 else ""
