"""The IK report of a plan and the lines the commands print from reports (mm, deg, s)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def ik_report(embodiment: Any, jp: Any) -> dict[str, Any]:
    """report.json's IK part for JointPlan `jp`: errors (mm, deg), unreachable waypoints, timing."""
    from tcidm_core.ik.retime import timing_summary

    bad = jp.unreachable_waypoints
    return {
        "embodiment": embodiment.name,
        "waypoints": jp.n_waypoints,
        "ik_pos_err_mm": {
            "mean": float(jp.ik_pos_err_m.mean() * 1e3),
            "max": float(jp.ik_pos_err_m.max() * 1e3),
        },
        "ik_rot_err_deg": {
            "mean": float(np.rad2deg(jp.ik_rot_err_rad.mean())),
            "max": float(np.rad2deg(jp.ik_rot_err_rad.max())),
        },
        "unreachable_waypoints": [
            {
                "index": int(k),
                "time_s": float(jp.times[k]),
                "tool_plan_time_s": float(jp.tool_plan_times[k]),
                "pos_err_m": float(jp.ik_pos_err_m[k]),
                "rot_err_rad": float(jp.ik_rot_err_rad[k]),
            }
            for k in bad
        ],
        "timing": timing_summary(jp.q, jp.tool_plan_times, jp.times, embodiment.limits),
    }


def print_ik(report: dict[str, Any], out: Path) -> None:
    """`tcidm run`'s summary: IK errors, unreachable waypoints, collisions, timing, `out`."""
    bad = report["unreachable_waypoints"]
    print(
        f"{report['embodiment']}: {report['waypoints']} waypoints, IK error max "
        f"{report['ik_pos_err_mm']['max']:.3f} mm / {report['ik_rot_err_deg']['max']:.3f} deg"
    )
    if bad:
        print(f"WARNING: {len(bad)} unreachable waypoint(s):")
        for b in bad[:20]:
            print(
                f"  waypoint {b['index']} (t={b['time_s']:.3f} s): "
                f"{b['pos_err_m'] * 1e3:.1f} mm / {np.rad2deg(b['rot_err_rad']):.2f} deg"
            )
        if len(bad) > 20:
            print(f"  ... and {len(bad) - 20} more (see report.json)")
    print_collisions(report.get("collisions"))
    print(timing_line(report["timing"]))
    print(f"outputs written to {out}")


def print_collisions(collisions: dict[str, Any] | None, indent: str = "") -> None:
    """The collision check's verdict (`collision.lines.collision_lines`)."""
    from tcidm_core.collision.lines import collision_lines

    for line in collision_lines(collisions, indent):
        print(line)


def timing_line(timing: dict[str, Any]) -> str:
    """One line: the plan's duration before and after retiming, and the acceleration excess."""
    d = timing["duration_s"]
    acc = (timing["planned"].get("acceleration"), timing["retimed"].get("acceleration"))
    over = ""
    if acc[0] and acc[1]:
        over = (
            f"; waypoints over the acceleration limit {acc[0]['fraction_over']:.0%} "
            f"(up to {acc[0]['max_ratio']:.1f}x) -> {acc[1]['fraction_over']:.0%}"
        )
    return (
        f"timing: {d['planned']:.2f} s planned -> {d['retimed']:.2f} s within the joint limits, "
        f"{timing.get('stretched_segments', 0)} segment(s) slowed{over}"
    )


def stream_line(s: dict[str, Any], ratios: dict[str, float]) -> str:
    """Two lines: samples, duration against the plan's, worst rate / limit, the deviation."""
    worst = ", ".join(f"{k} {v:.3f}" for k, v in ratios.items())
    return (
        f"  stream {s['samples']} samples, {s['duration_s']:.3f} s (plan "
        f"{s['plan_duration_s']:.3f} s, x{s['stretch']:.3f}); worst rate / limit: {worst}; "
        f"jerk limit {s['jerk']}\n"
        f"  path   through every waypoint; largest deviation from the piecewise-linear plan "
        f"{s['deviation_rad'] * 1e3:.2f} mrad ({s['deviation_joint']} at "
        f"{s['deviation_time_s']:.3f} s); {s['scaled_waypoints']} waypoint(s) slowed, "
        f"{s['stopped_waypoints']} stopped at; {s['ms']:.0f} ms"
    )
