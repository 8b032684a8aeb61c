"""Scripted tool motions: keyframed SE(3) poses interpolated with a minimum-jerk time law.

Used for the scripted demo plans, the IK tests and the benchmarks. Interpolation is geodesic on
SE(3) (`mink.lie.SE3.interpolate`): translation and rotation move together.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from mink.lie import SE3

from tcidm_core.errors import TimeOrderError


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk time law on s in [0, 1]: zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


@dataclass(frozen=True)
class Keyframe:
    """Pose `T_base_tcp` (4x4, metres) reached at `time_s`, with an effector value (e.g. aperture)."""

    time_s: float
    T_base_tcp: np.ndarray
    effector: float = 0.0


def sample_keyframes(
    keyframes: Sequence[Keyframe], fps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample keyframes at `fps`: returns times (N,), T_base_tcp (N, 4, 4), effector (N,).

    Each segment between consecutive keyframes follows a minimum-jerk law, so the tool stops at
    every keyframe; the effector value ramps with the same law.
    """
    key_t = np.array([k.time_s for k in keyframes], dtype=np.float64)
    if key_t.size < 2 or np.any(np.diff(key_t) <= 0):
        raise TimeOrderError("keyframes: need at least two, with strictly increasing times")
    times = np.arange(key_t[0], key_t[-1] + 0.5 / fps, 1.0 / fps)
    poses = np.empty((times.size, 4, 4))
    effector = np.empty(times.size)
    se3 = [SE3.from_matrix(np.asarray(k.T_base_tcp, dtype=np.float64)) for k in keyframes]
    seg = np.clip(np.searchsorted(key_t, times, side="right") - 1, 0, key_t.size - 2)
    for i, (t, j) in enumerate(zip(times, seg)):
        u = np.clip((t - key_t[j]) / (key_t[j + 1] - key_t[j]), 0.0, 1.0)  # float round-off
        s = float(np.clip(min_jerk(np.array(u)), 0.0, 1.0))
        poses[i] = se3[j].interpolate(se3[j + 1], s).as_matrix()
        effector[i] = (1 - s) * keyframes[j].effector + s * keyframes[j + 1].effector
    return times, poses, effector


def wobble_trajectory(
    T_start: np.ndarray, n: int, fps: float, radius_m: float = 0.08, angle_rad: float = 0.35
) -> tuple[np.ndarray, np.ndarray]:
    """A smooth 6-DoF test trajectory around `T_start`: a Lissajous path with rolling orientation.

    Starts exactly at `T_start` with zero velocity (amplitudes ramp in smoothly).
    Returns times (n,) in seconds and T_base_tcp (n, 4, 4).
    """
    times = np.arange(n) / fps
    duration = max(times[-1], 1e-9)
    ramp = min_jerk(times / min(duration, 1.0))
    phase = 2.0 * np.pi * times / duration
    poses = np.empty((n, 4, 4))
    start = SE3.from_matrix(np.asarray(T_start, dtype=np.float64))
    for i in range(n):
        a = ramp[i]
        dp = (
            radius_m
            * a
            * np.array([np.sin(phase[i]), 0.5 * np.sin(2 * phase[i]), 0.5 * (1 - np.cos(phase[i]))])
        )
        w = (
            angle_rad
            * a
            * np.array([np.sin(phase[i]), np.sin(2 * phase[i]) / 2, np.sin(phase[i] / 2)])
        )
        delta = SE3.exp(np.concatenate([np.zeros(3), w]))
        local = start.multiply(delta)
        poses[i] = SE3.from_translation(dp).multiply(local).as_matrix()
    return times, poses
