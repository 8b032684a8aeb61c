"""`ground_truth.npz` of a rendered bundle: what really happened, for benchmarks only.

The perception pipeline never reads this file. Arrays (N frames of the video):

| key | shape | content |
|---|---|---|
| `times` | N | s since video frame 0 |
| `plan_times` | N | s since the start of the expert plan |
| `tool` | () | tool name (str) |
| `T_base_tcp` | N x 4 x 4 | achieved TCP site pose in the simulation, base frame, m |
| `aperture_m`, `aperture` | N | measured gripper opening (m; normalised by the stroke) |
| `q`, `joint_names` | N x nq, nq | achieved arm joint positions (rad) |
| `tool_mask` (optional) | N x H x W bool | visible tool pixels (MuJoCo segmentation) |
| `depth` (optional) | N x H x W float32 | metric z-depth per frame, m, 0 = invalid |
| `rel_scale`, `rel_shift` (optional) | N | the true affine parameters of `depth/*.npy` |
| `seed`, `options`, `scene` | () | the seed, `RenderOptions` and the drawn scene (JSON strings) |
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.errors import MissingFileError

FILENAME = "ground_truth.npz"


@dataclass(frozen=True)
class GroundTruth:
    times: np.ndarray
    plan_times: np.ndarray
    tool: str
    T_base_tcp: np.ndarray
    aperture_m: np.ndarray
    aperture: np.ndarray
    q: np.ndarray
    joint_names: tuple[str, ...]
    seed: int
    options: dict[str, Any]
    scene: dict[str, Any]
    tool_mask: np.ndarray | None = None
    depth: np.ndarray | None = None
    rel_scale: np.ndarray | None = None
    rel_shift: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    def save(self, path: Path) -> Path:
        arrays: dict[str, Any] = {
            "times": self.times,
            "plan_times": self.plan_times,
            "tool": np.array(self.tool),
            "T_base_tcp": self.T_base_tcp,
            "aperture_m": self.aperture_m,
            "aperture": self.aperture,
            "q": self.q,
            "joint_names": np.array(self.joint_names),
            "seed": np.array(self.seed),
            "options": np.array(json.dumps(self.options, sort_keys=True)),
            "scene": np.array(json.dumps(self.scene, sort_keys=True)),
        }
        for key in ("tool_mask", "depth", "rel_scale", "rel_shift"):
            value = getattr(self, key)
            if value is not None:
                arrays[key] = value
        np.savez_compressed(path, **arrays)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> GroundTruth:
        """Read `ground_truth.npz` (or the bundle folder that holds it)."""
        path = Path(path)
        if path.is_dir():
            path = path / FILENAME
        if not path.is_file():
            raise MissingFileError(f"ground truth not found: {path}")
        with np.load(path, allow_pickle=False) as z:
            optional = {
                k: z[k] for k in ("tool_mask", "depth", "rel_scale", "rel_shift") if k in z.files
            }
            return cls(
                times=z["times"],
                plan_times=z["plan_times"],
                tool=str(z["tool"]),
                T_base_tcp=z["T_base_tcp"],
                aperture_m=z["aperture_m"],
                aperture=z["aperture"],
                q=z["q"],
                joint_names=tuple(str(j) for j in z["joint_names"]),
                seed=int(z["seed"]),
                options=json.loads(str(z["options"])),
                scene=json.loads(str(z["scene"])),
                **optional,
            )
