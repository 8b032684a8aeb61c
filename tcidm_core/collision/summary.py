"""The benches' per-episode view of `report.json`'s `collisions`: counts and the worst pair (mm)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


def bench_summary(collisions: dict[str, Any] | None) -> dict[str, Any] | None:
    """Colliding waypoints, waypoints checked, the worst pair (bodies, depth in mm, its
    waypoint), the allowed contacts per rule and the check's time (ms); None: not checked."""
    if collisions is None:
        return None
    hits = collisions["colliding_waypoints"]
    worst = max(hits, key=lambda h: h["penetration_m"], default=None)
    return {
        "colliding": len(hits),
        "waypoints": collisions["checked_waypoints"],
        "first": hits[0]["index"] if hits else None,
        "worst": None
        if worst is None
        else {
            "bodies": list(worst.get("deepest_pair") or worst["pairs"][0]),
            "depth_mm": worst["penetration_m"] * 1e3,
            "waypoint": worst["index"],
        },
        "allowed": {k: len(v["waypoints"]) for k, v in collisions.get("allowed", {}).items()},
        "ms": collisions["ms"],
    }


def wp_cell(summaries: Iterable[dict[str, Any] | None]) -> str:
    """The `collision wp` cell over episodes: colliding waypoints / waypoints checked, `0` when
    none collides, `-` when none was checked."""
    checked = [s for s in summaries if s is not None]
    if not checked:
        return "-"
    colliding = sum(s["colliding"] for s in checked)
    return f"{colliding}/{sum(s['waypoints'] for s in checked)}" if colliding else "0"
