"""Time-parameterisation of an IK joint path within velocity and acceleration limits (toppra).

The IK solves one joint configuration per ToolPlan waypoint at the plan's times. `retime` keeps
those configurations (so the TCP path is unchanged) and moves their timestamps: toppra finds the
fastest timing of the cubic-spline joint path through them that keeps every joint within its
velocity and acceleration limits and is never faster than the plan (an extra path coordinate,
the planned time itself, is held to a velocity of 1 s/s); it starts and ends at the plan's own
speed where that is feasible, else at rest. Where no limit
binds the plan keeps its timing; where one does, that stretch of the path is followed more slowly.

The emitted waypoints are then checked the way a controller would see them, by finite
differences on their timestamps (`finite_difference_rates`); toppra enforces its constraints at
grid points only, so any waypoint still over a limit gets its intervals stretched until none is;
that pass also holds the jerk limit where one is declared (docs/design.md §6).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tcidm_core.errors import IKError
from tcidm_core.ik.base import ArmLimits

MARGIN = 0.97
"""Fraction of each limit given to toppra; the finite-difference pass takes care of the rest."""

_PLAN_TIME_ACCEL = 1e3
"""Acceleration bound (s/s^2) of the planned-time path coordinate: effectively free."""


@dataclass(frozen=True)
class Rates:
    """Finite differences of a joint trajectory on its own timestamps.

    `velocity[k]` (N-1 x nq, rad/s) is the mean velocity from waypoint k to k+1;
    `acceleration[k]` (N-2 x nq, rad/s^2) is the second divided difference at interior waypoint
    k+1; `jerk[k]` (N-3 x nq, rad/s^3) the change of acceleration from interior waypoint k+1 to
    k+2 over their interval.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


def finite_difference_rates(q: np.ndarray, times_s: np.ndarray) -> Rates:
    """Velocity, acceleration and jerk of waypoints `q` (N x nq) at `times_s` (N,), see `Rates`."""
    q = np.asarray(q, dtype=np.float64)
    h = np.diff(np.asarray(times_s, dtype=np.float64))
    v = np.diff(q, axis=0) / h[:, None]
    a = 2.0 * np.diff(v, axis=0) / (h[:-1] + h[1:])[:, None]
    j = np.diff(a, axis=0) / h[1:-1, None]
    return Rates(v, a, j)


def limit_ratios(rates: Rates, limits: ArmLimits) -> dict[str, np.ndarray]:
    """Per sample, the worst |rate| / limit over the joints (1.0 = on the limit)."""
    out = {"velocity": np.max(np.abs(rates.velocity) / limits.velocity, axis=1, initial=0.0)}
    if limits.acceleration is not None:
        out["acceleration"] = np.max(
            np.abs(rates.acceleration) / limits.acceleration, axis=1, initial=0.0
        )
    if limits.jerk is not None:
        out["jerk"] = np.max(np.abs(rates.jerk) / limits.jerk, axis=1, initial=0.0)
    return out


def retime(q: np.ndarray, times_s: np.ndarray, limits: ArmLimits) -> np.ndarray:
    """New timestamps (s, N) for waypoints `q` (N x nq) planned at `times_s`, within `limits`.

    The result starts at `times_s[0]`, is never faster than the plan between any two waypoints
    and keeps finite-difference velocities, accelerations and (where limited) jerks within
    `limits`. Needs `limits.acceleration`; plans of fewer than 3 waypoints keep their times.
    """
    q = np.asarray(q, dtype=np.float64)
    times_s = np.asarray(times_s, dtype=np.float64)
    if limits.acceleration is None:
        raise IKError("retime: the limits have no joint accelerations")
    if q.shape[0] < 3:
        return times_s.copy()
    planned_h = np.diff(times_s)
    h = _toppra_intervals(q, times_s, limits)
    if h is None:
        h = planned_h.copy()
    h = np.maximum(h, planned_h)
    h = _stretch_until_within(q, h, limits)
    return times_s[0] + np.concatenate([[0.0], np.cumsum(h)])


def _toppra_intervals(q: np.ndarray, times_s: np.ndarray, limits: ArmLimits) -> np.ndarray | None:
    """Waypoint intervals (s) of toppra's timing, or None when it fails."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    toppra.setup_logging("WARNING")
    assert limits.acceleration is not None
    s = times_s - times_s[0]
    # Not-a-knot ends: the planned-time coordinate stays exactly linear in the path parameter.
    path = toppra.SplineInterpolator(s, np.column_stack([q, s]))
    vel = np.append(limits.velocity * MARGIN, 1.0)
    acc = np.append(limits.acceleration * MARGIN, _PLAN_TIME_ACCEL)
    grid = np.sort(np.concatenate([s, 0.5 * (s[1:] + s[:-1])]))
    instance = toppra.algorithm.TOPPRA(
        [
            toppra.constraint.JointVelocityConstraint(vel),
            toppra.constraint.JointAccelerationConstraint(acc),
        ],
        path,
        gridpoints=grid,
        parametrizer="ParametrizeConstAccel",
    )
    # Keep the plan's own speed at both ends where feasible (a plan within its limits is then
    # unchanged); else start and end at rest.
    for sd_ends in (1.0 - 1e-6, 0.0):
        try:
            _, sd, _ = instance.compute_parameterization(sd_ends, sd_ends)
        except (ValueError, np.linalg.LinAlgError):  # a degenerate path: the stretch pass acts
            return None
        if sd is not None and np.all(np.isfinite(sd)):
            break
    else:
        return None
    # Constant path acceleration between grid points: dt = 2 ds / (sd_i + sd_i+1).
    sd = np.maximum(np.asarray(sd, dtype=np.float64), 0.0)
    pair = sd[:-1] + sd[1:]
    if np.any(pair <= 0.0):
        return None
    dt_grid = 2.0 * np.diff(grid) / pair
    t_grid = np.concatenate([[0.0], np.cumsum(dt_grid)])
    return np.diff(t_grid[::2])


def _stretch_until_within(q: np.ndarray, h: np.ndarray, limits: ArmLimits) -> np.ndarray:
    """Lengthen intervals `h` (s) until every finite-difference rate is within `limits`: a
    velocity over by r stretches its interval by r, an acceleration the two intervals around its
    waypoint by sqrt(r), a jerk (where limited) the three intervals it spans by r^(1/3)."""
    shrink = 1.0 - 1e-6  # aim just inside the limit, so round-off never reads as a violation
    for _ in range(200):
        times = np.concatenate([[0.0], np.cumsum(h)])
        ratios = {
            k: r / shrink
            for k, r in limit_ratios(finite_difference_rates(q, times), limits).items()
        }
        if all(r.max(initial=0.0) <= 1.0 for r in ratios.values()):
            return h
        factor = np.maximum(ratios["velocity"], 1.0)
        for name, power, span in (("acceleration", 0.5, 2), ("jerk", 1.0 / 3.0, 3)):
            if name not in ratios:
                continue
            f = np.maximum(ratios[name], 1.0) ** power
            for offset in range(span):
                stop = offset + f.shape[0]
                factor[offset:stop] = np.maximum(factor[offset:stop], f)
        h = h * factor * (1.0 + 1e-4 * (factor > 1.0))
    raise IKError("retime: could not bring the joint path within its velocity/acceleration limits")


def timing_summary(
    q: np.ndarray,
    planned_times_s: np.ndarray,
    times_s: np.ndarray,
    limits: ArmLimits,
    max_segments: int = 20,
) -> dict[str, Any]:
    """How the retiming moved a plan (`report.json` `timing`): durations (s), the worst
    finite-difference rate / limit and the waypoints over a limit before and after, and the
    stretched segments (runs of waypoint intervals lengthened by more than 1 %), longest first.
    """
    planned_times_s = np.asarray(planned_times_s, dtype=np.float64)
    times_s = np.asarray(times_s, dtype=np.float64)
    n = int(times_s.shape[0])
    before = _over_limits(q, planned_times_s, limits)
    after = _over_limits(q, times_s, limits)
    if n < 2:
        return {"duration_s": {"planned": 0.0, "retimed": 0.0}, "planned": before, "retimed": after}
    planned_h = np.diff(planned_times_s)
    slowdown = np.diff(times_s) / planned_h
    stretched = slowdown > 1.01
    segments: list[dict[str, Any]] = []
    k = 0
    while k < n - 1:
        if not stretched[k]:
            k += 1
            continue
        end = k
        while end + 1 < n - 1 and stretched[end + 1]:
            end += 1
        added = float(
            (times_s[end + 1] - times_s[k]) - (planned_times_s[end + 1] - planned_times_s[k])
        )
        segments.append(
            {
                "waypoints": [k, end + 1],
                "planned_s": [float(planned_times_s[k]), float(planned_times_s[end + 1])],
                "retimed_s": [float(times_s[k]), float(times_s[end + 1])],
                "added_s": added,
                "max_slowdown": float(slowdown[k : end + 1].max()),
                "limiting_joint": _limiting_joint(q, planned_times_s, limits, k, end + 1),
            }
        )
        k = end + 1
    segments.sort(key=lambda seg: -float(seg["added_s"]))
    duration = {
        "planned": float(planned_times_s[-1] - planned_times_s[0]),
        "retimed": float(times_s[-1] - times_s[0]),
    }
    return {
        "method": "toppra: fastest timing of the IK joint path within the velocity and "
        "acceleration limits, never faster than the plan",
        "duration_s": duration,
        "stretch": duration["retimed"] / duration["planned"] if duration["planned"] > 0 else 1.0,
        "limits": {
            "joint_names": list(limits.joint_names),
            "velocity": limits.velocity.tolist(),
            "acceleration": None if limits.acceleration is None else limits.acceleration.tolist(),
            "jerk": None if limits.jerk is None else limits.jerk.tolist(),
        },
        "planned": before,
        "retimed": after,
        "stretched_waypoint_intervals": int(stretched.sum()),
        "stretched_segments": len(segments),
        "segments": segments[:max_segments],
    }


def _limiting_joint(
    q: np.ndarray, planned_times_s: np.ndarray, limits: ArmLimits, first: int, last: int
) -> str:
    """The joint whose planned velocity or acceleration is furthest over its limit in
    waypoints `first`..`last`."""
    r = finite_difference_rates(q, planned_times_s)
    worst = np.max(np.abs(r.velocity[first:last]) / limits.velocity, axis=0)
    if limits.acceleration is not None:
        inner = slice(max(first - 1, 0), max(last - 1, 1))
        acc = np.abs(r.acceleration[inner]) / limits.acceleration
        if acc.size:
            worst = np.maximum(worst, acc.max(axis=0))
    return limits.joint_names[int(np.argmax(worst))]


def _over_limits(q: np.ndarray, times_s: np.ndarray, limits: ArmLimits) -> dict[str, Any]:
    """Per rate: the worst ratio to its limit, and how many samples exceed it (and what share)."""
    if np.asarray(q).shape[0] < 4:
        return {}
    ratios = limit_ratios(finite_difference_rates(q, times_s), limits)
    out: dict[str, Any] = {}
    for name, r in ratios.items():
        over = r > 1.0 + 1e-6
        out[name] = {
            "max_ratio": float(r.max(initial=0.0)),
            "samples_over": int(over.sum()),
            "fraction_over": float(over.mean()) if r.size else 0.0,
        }
    return out
