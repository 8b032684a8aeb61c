"""Pretrained-model backends inside the pipeline, chosen by the `[perception]` config.

`depth = "bundle"` (default) uses the bundle's own `depth/*.npy`; `"depth_anything"` predicts an
affine-invariant disparity per frame; `"vggt"` predicts depth and camera poses per frame.
`tracker = "lk"` (default) is OpenCV Lucas-Kanade; `"cotracker3"` or `"spatialtrackerv2"` step a
pretrained tracker over a sliding window. `mask = "projected"` (default) projects the tool's own model at its frame-0 pose; `"sam3"`
segments frame 0 with a box prompt around that projection. Options come from the table
`[perception.<name>]` (e.g. `checkpoint = "/models/sam3"`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np

from tcidm_core.errors import ConfigError
from tcidm_core.perception.bundle import PlanBundle
from tcidm_core.perception.tracking.point_tracks import BackendPointTracks
from tcidm_core.registry import ComponentEntry

EMBEDDED = {"mask": "projected", "depth": "bundle", "tracker": "lk"}


def _create(
    role: str, name: str, options: Mapping[str, Any], backends: Mapping[str, ComponentEntry] | None
) -> Any:
    from tcidm_core.perception.adapters.selection import create_perception_backend

    return create_perception_backend(role, name, options, backends, where="perception")


def apply_depth_backend(
    bundle: PlanBundle,
    name: str,
    options: Mapping[str, Any],
    backends: Mapping[str, ComponentEntry] | None = None,
) -> PlanBundle:
    """The bundle with its per-frame relative depth (and camera poses) from backend `name`."""
    if name == EMBEDDED["depth"]:
        return bundle
    model = _create("depth", name, options, backends)
    if hasattr(model, "relative_depth"):
        disparity = np.stack([model.relative_depth(frame) for frame in bundle.frames])
        return dataclasses.replace(bundle, relative_depth=disparity, relative_kind="disparity")
    if hasattr(model, "reconstruct"):
        out = model.reconstruct(bundle.frames)
        return dataclasses.replace(
            bundle,
            relative_depth=np.asarray(out.depth, dtype=np.float32),
            relative_kind="depth",
            camera_poses=np.asarray(out.T_world_camera, dtype=np.float64),
        )
    raise ConfigError(
        f"perception.depth = {name!r}: the backend gives neither relative_depth(frame) nor "
        "reconstruct(frames)"
    )


def point_tracker(
    bundle: PlanBundle,
    name: str,
    window: int,
    options: Mapping[str, Any],
    backends: Mapping[str, ComponentEntry] | None = None,
) -> BackendPointTracks | None:
    """None for the embedded Lucas-Kanade tracker, else the pretrained backend, stepped online."""
    if name == EMBEDDED["tracker"]:
        return None
    return BackendPointTracks(
        _create("tracker", name, options, backends), name, bundle.frames, window
    )


def frame0_mask(
    bundle: PlanBundle,
    name: str,
    options: Mapping[str, Any],
    projected: np.ndarray,
    backends: Mapping[str, ComponentEntry] | None = None,
) -> np.ndarray:
    """The tool's visible mask in frame 0: the projection itself, or a segmenter prompted by it.

    A segmenter's mask is kept only near the projection (within 15 % of its size), so that a
    wrong segment elsewhere in the image cannot capture the tracks.
    """
    if name == EMBEDDED["mask"] or not projected.any():
        return projected
    segmenter = _create("mask", name, options, backends)
    ys, xs = np.nonzero(projected)
    box = [float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())]
    mask = np.asarray(segmenter.segment(bundle.frames[0], box_xyxy=box), dtype=bool)
    if mask.shape != projected.shape:
        raise ConfigError(
            f"perception.mask = {name!r} returned a {mask.shape} mask for a {projected.shape} frame"
        )
    r = max(2, int(0.15 * max(xs.max() - xs.min(), ys.max() - ys.min())))
    near = cv2.dilate(projected.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8))
    return mask & near.astype(bool)
