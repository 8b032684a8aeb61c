"""The limit checks a controller makes on the position commands it receives at its rate.

A controller such as the Franka's differentiates the commanded joint positions at its own rate
(1 kHz): velocity (q[i+1] - q[i]) * rate, acceleration and jerk the next differences, each
against the joint's limit; positions must stay within the joint ranges. The robot stands still
before the first command and after the last one, so the commands are checked with the first and
last positions held before and after them (a stream that does not start or end at rest is
refused). The differences are `ik.retime.finite_difference_rates` on the uniform sample times:
one definition of a rate for waypoints and for commands.
"""

from __future__ import annotations

import numpy as np

from tcidm_core.execute.base import Refusal
from tcidm_core.ik.base import ArmLimits
from tcidm_core.ik.retime import finite_difference_rates

HOLD = 3
"""Samples of the first and last position held around the commands (enough for a jerk)."""

TOLERANCE = 1e-9
"""Relative slack over a limit before a sample counts (floating-point round-off)."""

UNITS = {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s^2", "jerk": "rad/s^3"}


def padded(q: np.ndarray) -> np.ndarray:
    """`q` (M x nq) with its first and last rows held `HOLD` times before and after."""
    return np.concatenate([np.repeat(q[:1], HOLD, axis=0), q, np.repeat(q[-1:], HOLD, axis=0)])


def command_ratios(q: np.ndarray, rate_hz: float, limits: ArmLimits) -> dict[str, float]:
    """The worst |rate| / limit over samples and joints of commands `q` (M x nq) at `rate_hz`,
    per rate (velocity, acceleration, jerk where `limits` has it; 1.0 = on the limit)."""
    rates = _rates(q, rate_hz)
    out = {"velocity": float(np.max(np.abs(rates[0]) / limits.velocity, initial=0.0))}
    for name, values, limit in (
        ("acceleration", rates[1], limits.acceleration),
        ("jerk", rates[2], limits.jerk),
    ):
        if limit is not None:
            out[name] = float(np.max(np.abs(values) / limit, initial=0.0))
    return out


def limit_refusals(
    q: np.ndarray, rate_hz: float, limits: ArmLimits, max_per_kind: int = 3
) -> list[Refusal]:
    """Refusals of commands `q` (M x nq, sample i at i / rate_hz s, `limits.joint_names`
    order): per kind and joint over its limit, the first time, the worst value, the count; the
    `max_per_kind` worst joints of each kind."""
    q = np.asarray(q, dtype=np.float64)
    names = limits.joint_names
    out: list[Refusal] = []
    below, above = q < limits.lower, q > limits.upper
    found: list[Refusal] = []
    for j in np.flatnonzero(np.any(below | above, axis=0)):
        bad = np.flatnonzero(below[:, j] | above[:, j])
        worst = bad[np.argmax(np.maximum(limits.lower[j] - q[bad, j], q[bad, j] - limits.upper[j]))]
        found.append(
            Refusal(
                "position",
                f"{names[j]} = {q[worst, j]:.4g} rad outside its range "
                f"[{limits.lower[j]:.4g}, {limits.upper[j]:.4g}] at t = {bad[0] / rate_hz:.3f} s "
                f"({bad.size} samples)",
                time_s=float(bad[0] / rate_hz),
                joint=names[j],
                value=float(q[worst, j]),
                limit=float(limits.upper[j] if above[worst, j] else limits.lower[j]),
                count=int(bad.size),
            )
        )
    out += found[:max_per_kind]
    rates = _rates(q, rate_hz)
    for name, values, limit, order in (
        ("velocity", rates[0], limits.velocity, 1),
        ("acceleration", rates[1], limits.acceleration, 2),
        ("jerk", rates[2], limits.jerk, 3),
    ):
        if limit is None:
            continue
        ratio = np.abs(values) / limit
        over = ratio > 1.0 + TOLERANCE
        found = []
        for j in np.flatnonzero(over.any(axis=0)):
            bad = np.flatnonzero(over[:, j])
            worst = int(bad[np.argmax(ratio[bad, j])])
            # Difference i of order n completes at padded sample i + n: stream sample i + n - HOLD.
            first_s = max(int(bad[0]) + order - HOLD, 0) / rate_hz
            found.append(
                Refusal(
                    name,
                    f"{names[j]} {abs(values[worst, j]):.4g} {UNITS[name]} over its limit "
                    f"{limit[j]:.4g} ({ratio[worst, j]:.2f}x) first at t = {first_s:.3f} s, "
                    f"{bad.size} samples at {rate_hz:g} Hz",
                    time_s=float(first_s),
                    joint=names[j],
                    value=float(abs(values[worst, j])),
                    limit=float(limit[j]),
                    count=int(bad.size),
                )
            )
        found.sort(key=lambda r: -r.value / r.limit)
        out += found[:max_per_kind]
    return out


def waypoint_refusals(
    q: np.ndarray, times_s: np.ndarray, limits: ArmLimits, max_joints: int = 3
) -> list[Refusal]:
    """Position refusals of waypoints `q` (N x nq) at `times_s` outside the joint ranges (no
    stream can pass through them within the limits): per joint, the first and worst waypoint."""
    out: list[Refusal] = []
    outside = (q < limits.lower) | (q > limits.upper)
    for j in np.flatnonzero(outside.any(axis=0))[:max_joints]:
        bad = np.flatnonzero(outside[:, j])
        excess = np.maximum(limits.lower[j] - q[bad, j], q[bad, j] - limits.upper[j])
        worst = int(bad[np.argmax(excess)])
        name = limits.joint_names[j]
        out.append(
            Refusal(
                "position",
                f"waypoint {worst}: {name} = {q[worst, j]:.4g} rad outside its range "
                f"[{limits.lower[j]:.4g}, {limits.upper[j]:.4g}] ({bad.size} waypoints, first "
                f"{bad[0]} at t = {times_s[bad[0]]:.3f} s on the plan's clock)",
                time_s=float(times_s[bad[0]]),
                joint=name,
                value=float(q[worst, j]),
                limit=float(limits.upper[j] if q[worst, j] > limits.upper[j] else limits.lower[j]),
                count=int(bad.size),
            )
        )
    return out


def _rates(q: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    held = padded(np.asarray(q, dtype=np.float64))
    rates = finite_difference_rates(held, np.arange(held.shape[0]) / rate_hz)
    return rates.velocity, rates.acceleration, rates.jerk
