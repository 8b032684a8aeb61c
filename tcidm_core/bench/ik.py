"""IK benchmark: time `solve_trajectory` for several backends on one trajectory.

The timing is end to end, as a plan would see it: the backend's QP iterations, the limit enforcement
and the forward kinematics that recompute the residuals. Each backend runs `repeats` times and the
best run counts (the least disturbed by other load on the machine).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from tcidm_core.ik.base import ArmLimits, IKBackend, IKSettings, solve_trajectory

COLUMNS: tuple[tuple[str, str, str], ...] = (
    # (row key, header, format)
    ("backend", "backend", "{}"),
    ("iterations", "iters", "{}"),
    ("waypoints", "waypoints", "{:d}"),
    ("waypoints_per_s", "waypoints/s", "{:,.0f}"),
    ("us_per_waypoint", "us/waypoint", "{:.1f}"),
    ("pos_err_mean_mm", "pos mean mm", "{:.4f}"),
    ("pos_err_max_mm", "pos max mm", "{:.4f}"),
    ("rot_err_mean_deg", "rot mean deg", "{:.5f}"),
    ("rot_err_max_deg", "rot max deg", "{:.5f}"),
    ("reachable_frac", "reachable", "{:.3f}"),
)


def bench_ik(
    robot_backends: dict[str, IKBackend],
    limits: ArmLimits,
    settings: IKSettings,
    times: np.ndarray,
    targets: dict[str, np.ndarray],
    q0: np.ndarray | None,
    repeats: int = 3,
) -> list[dict[str, Any]]:
    """One row per backend: speed (best of `repeats`) and tracking errors of `solve_trajectory`.

    `settings` gives the tolerances of the reachable flag; each backend iterates as it was built
    (its `settings.iterations` is reported when it has one). Every backend must know the frames
    of `targets`.
    """
    rows: list[dict[str, Any]] = []
    n = int(times.shape[0])
    for name, backend in robot_backends.items():
        best_s = np.inf
        for _ in range(max(1, repeats)):
            start = time.perf_counter()
            sol = solve_trajectory(backend, targets, times, limits, settings, q0=q0)
            best_s = min(best_s, time.perf_counter() - start)
        backend_settings = getattr(backend, "settings", None)
        rows.append(
            {
                "backend": name,
                "iterations": getattr(backend_settings, "iterations", "?"),
                "waypoints": n,
                "best_s": best_s,
                "waypoints_per_s": n / best_s,
                "us_per_waypoint": 1e6 * best_s / n,
                "pos_err_mean_mm": 1e3 * float(np.mean(sol.pos_err_m)),
                "pos_err_max_mm": 1e3 * float(np.max(sol.pos_err_m)),
                "rot_err_mean_deg": float(np.rad2deg(np.mean(sol.rot_err_rad))),
                "rot_err_max_deg": float(np.rad2deg(np.max(sol.rot_err_rad))),
                "reachable_frac": float(np.mean(sol.reachable)),
            }
        )
    return rows


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of `bench_ik` as an aligned text table (text columns left, numbers right)."""
    header = [title for _, title, _ in COLUMNS]
    cells = [[fmt.format(row[key]) for key, _, fmt in COLUMNS] for row in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(header)]

    def line(values: Sequence[str]) -> str:
        parts = [
            v.ljust(w) if i == 0 else v.rjust(w) for i, (v, w) in enumerate(zip(values, widths))
        ]
        return "  ".join(parts).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([line(header), rule, *(line(c) for c in cells)])
