"""Training samples for the gripper head from rendered bundles (labels from simulation state).

Each frame gives aligned crops at its true TCP pose and at poses perturbed like the perception
branch's errors, so the head learns to read the aperture from a crop that is slightly off.
Crops are mirrored left-right at random: a parallel gripper's aperture has that symmetry.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tcidm_core.errors import MissingFileError, ShapeError
from tcidm_core.heads.crop import CropGeometry, tool_crops
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.render.ground_truth import FILENAME, GroundTruth


@dataclass(frozen=True)
class HeadSamples:
    """Crops (N, S, S, 3) uint8, normalised apertures (N,), and the scene index of each (N,)."""

    crops: np.ndarray
    aperture: np.ndarray
    scene: np.ndarray
    scenes: tuple[str, ...]

    def __post_init__(self) -> None:
        n = self.crops.shape[0]
        if self.aperture.shape != (n,) or self.scene.shape != (n,):
            raise ShapeError("HeadSamples: crops, aperture and scene lengths differ")


def perturb(T: np.ndarray, rng: np.random.Generator, pos_m: float, rot_rad: float) -> np.ndarray:
    """`T` moved by a random translation (sigma `pos_m`) and rotation (sigma `rot_rad`)."""
    import mink

    out = np.array(T, dtype=np.float64)
    for i in range(out.shape[0]):
        dR = mink.SO3.exp(rng.normal(0.0, rot_rad, 3)).as_matrix()
        out[i, :3, :3] = dR @ out[i, :3, :3]
        out[i, :3, 3] += rng.normal(0.0, pos_m, 3)
    return out


def bundle_samples(
    bundles: Sequence[Path],
    stroke_m: float,
    geometry: CropGeometry,
    copies: int = 3,
    pos_noise_m: float = 0.008,
    rot_noise_rad: float = 0.06,
    seed: int = 0,
) -> HeadSamples:
    """Crops of every frame of every bundle: one at the true pose, `copies - 1` perturbed by
    Gaussian noise per axis (`pos_noise_m`, `rot_noise_rad`). The defaults cover the perception
    branch's tail: over 30 held-out pick-and-place scenes its TCP error was 2.3 mm / 1.0 deg at
    the median, 6.9 mm / 3.0 deg at the 90th percentile and 13 mm / 5.2 deg at the 99th, and a head
    trained at half these sigmas read a closed gripper as open with the crop 1.4 cm / 4 deg off."""
    rng = np.random.default_rng(seed)
    crops, labels, scene = [], [], []
    names = []
    for k, folder in enumerate(bundles):
        folder = Path(folder)
        if not (folder / FILENAME).is_file():
            raise MissingFileError(
                f"{folder}: no {FILENAME}; train on bundles written by `tcidm render`"
            )
        bundle = load_bundle(folder)
        gt = GroundTruth.load(folder / FILENAME)
        if gt.n_frames != bundle.n_frames:
            raise ShapeError(
                f"{folder}: {gt.n_frames} ground-truth frames, {bundle.n_frames} video"
            )
        names.append(folder.name)
        for c in range(copies):
            T = gt.T_base_tcp if c == 0 else perturb(gt.T_base_tcp, rng, pos_noise_m, rot_noise_rad)
            batch = tool_crops(bundle.frames, bundle.camera, T, stroke_m, geometry)
            flip = rng.random(batch.shape[0]) < 0.5
            batch[flip] = batch[flip, :, ::-1]
            crops.append(batch)
            labels.append(gt.aperture)
            scene.append(np.full(batch.shape[0], k))
    return HeadSamples(
        np.concatenate(crops), np.concatenate(labels), np.concatenate(scene), tuple(names)
    )
