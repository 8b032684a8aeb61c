"""Obstacles as axis-aligned boxes in the base frame: voxels of depth points and their columns.

A voxel map is a set of integer cells `floor(p / voxel_m)`. `columns` turns it into a 2.5-D map
like a heightfield: per (x, y) cell one box from the table plane (z = 0) up to the highest voxel,
so that an object seen from one side is solid below its visible surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Boxes:
    """Axis-aligned boxes: centres and half extents (M, 3), metres, base frame."""

    centres_m: np.ndarray
    half_m: np.ndarray

    @staticmethod
    def empty() -> Boxes:
        return Boxes(np.zeros((0, 3)), np.zeros((0, 3)))

    def __len__(self) -> int:
        return int(self.centres_m.shape[0])


def voxel_cells(points_base: np.ndarray, voxel_m: float, min_points: int) -> np.ndarray:
    """Integer cells (M, 3) holding at least `min_points` of `points_base` (N, 3)."""
    if points_base.shape[0] == 0:
        return np.zeros((0, 3), dtype=np.int64)
    cells = np.floor(points_base / voxel_m).astype(np.int64)
    unique, counts = np.unique(cells, axis=0, return_counts=True)
    return unique[counts >= min_points]


def cell_boxes(cells: np.ndarray, voxel_m: float) -> Boxes:
    """One box per cell."""
    half = np.full((cells.shape[0], 3), voxel_m / 2)
    return Boxes((cells + 0.5) * voxel_m, half)


def columns(cells: np.ndarray, voxel_m: float, floor_z_m: float = 0.0) -> Boxes:
    """Per (x, y) cell, a box from `floor_z_m` to the top of its highest voxel."""
    if cells.shape[0] == 0:
        return Boxes.empty()
    xy, inverse = np.unique(cells[:, :2], axis=0, return_inverse=True)
    top = np.full(xy.shape[0], np.iinfo(np.int64).min)
    np.maximum.at(top, inverse.reshape(-1), cells[:, 2])
    top_m = (top + 1) * voxel_m
    keep = top_m > floor_z_m
    xy, top_m = xy[keep], top_m[keep]
    centres = np.column_stack([(xy + 0.5) * voxel_m, (top_m + floor_z_m) / 2])
    half = np.column_stack([np.full((xy.shape[0], 2), voxel_m / 2), (top_m - floor_z_m) / 2])
    return Boxes(centres, half)


def near_any(
    cells: np.ndarray, voxel_m: float, points_m: np.ndarray, radius_m: float
) -> np.ndarray:
    """Boolean (M,): the centre of cell m lies within `radius_m` of one of `points_m` (K, 3)."""
    if cells.shape[0] == 0 or points_m.shape[0] == 0:
        return np.zeros(cells.shape[0], dtype=bool)
    centres = (cells + 0.5) * voxel_m
    d = np.linalg.norm(centres[:, None, :] - points_m[None, :, :], axis=2)
    return np.asarray(d.min(axis=1) <= radius_m)


def transformed(boxes: Boxes, T: np.ndarray) -> Boxes:
    """`boxes` moved by the rigid transform `T` (4x4, m): exact for turns by quarter turns about
    the axes, else the axis-aligned boxes bounding the turned ones."""
    R = np.asarray(T, dtype=np.float64)[:3, :3]
    centres = boxes.centres_m @ R.T + np.asarray(T, dtype=np.float64)[:3, 3]
    return Boxes(centres, boxes.half_m @ np.abs(R).T)
