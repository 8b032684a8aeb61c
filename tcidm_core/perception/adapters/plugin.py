"""Plugin `pretrained`: registers the pretrained-model adapters as perception backends.

Importing this module imports neither torch nor transformers: each factory imports its adapter
when it is called. Options are the adapter's keywords; `checkpoint` is always a local path. The
modules of the user's model code are the upstream packages' own: a config cannot name the code
to import (plugins and backends load only through entry points).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from tcidm_core.hookspecs import hookimpl
from tcidm_core.registry import ComponentEntry

PathLike = str | Path


def sam3(checkpoint: PathLike, device: str = "cpu") -> Any:
    from tcidm_core.perception.adapters.sam3 import Sam3Segmenter

    return Sam3Segmenter(checkpoint, device=device)


def cotracker3(
    checkpoint: PathLike,
    device: str = "cpu",
    offline: bool = True,
    window_len: int = 60,
) -> Any:
    from tcidm_core.perception.adapters.external import CoTracker3Tracker

    return CoTracker3Tracker(checkpoint, device, offline=offline, window_len=window_len)


def spatialtrackerv2(
    checkpoint: PathLike,
    front_checkpoint: PathLike | None = None,
    device: str = "cpu",
    vo_points: int = 756,
    visibility_threshold: float = 0.5,
) -> Any:
    from tcidm_core.perception.adapters.external import SpatialTrackerV2Tracker

    return SpatialTrackerV2Tracker(
        checkpoint,
        front_checkpoint,
        device,
        vo_points=vo_points,
        visibility_threshold=visibility_threshold,
    )


def depth_anything(checkpoint: PathLike, device: str = "cpu") -> Any:
    from tcidm_core.perception.adapters.depth_anything import DepthAnythingEstimator

    return DepthAnythingEstimator(checkpoint, device=device)


def vggt(
    checkpoint: PathLike,
    device: str = "cpu",
    resolution: int = 518,
) -> Any:
    from tcidm_core.perception.adapters.external import VggtReconstructor

    return VggtReconstructor(checkpoint, device, resolution=resolution)


def dinov3(
    checkpoint: PathLike, device: str = "cpu", pooling: str = "cls", batch_size: int = 16
) -> Any:
    from tcidm_core.perception.adapters.dinov3 import Dinov3Features

    return Dinov3Features(checkpoint, device, pooling, batch_size)  # type: ignore[arg-type]


BACKENDS: list[tuple[str, Callable[..., Any], str]] = [
    ("mask:sam3", sam3, "SAM 3 masks from a box/points/text prompt (transformers, local folder)"),
    ("tracker:cotracker3", cotracker3, "CoTracker3 2D tracks (user's co-tracker + .pth)"),
    ("tracker:spatialtrackerv2", spatialtrackerv2, "SpatialTrackerV2 3D tracks + poses"),
    ("depth:depth_anything", depth_anything, "Depth Anything relative/metric depth"),
    ("depth:vggt", vggt, "VGGT per-frame depth + camera poses (user's vggt + checkpoint)"),
    ("features:dinov3", dinov3, "DINOv3 pooled features (transformers, local folder)"),
]


@hookimpl
def tcidm_register_perception_backends(register: Callable[[ComponentEntry], None]) -> None:
    for name, factory, description in BACKENDS:
        register(ComponentEntry(name, factory, description))
