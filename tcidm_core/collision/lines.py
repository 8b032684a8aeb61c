"""The lines the commands print from `report.json`'s `collisions` entry (mm, s)."""

from __future__ import annotations

from typing import Any


def collision_lines(collisions: dict[str, Any] | None, indent: str = "") -> list[str]:
    """The collision check's verdict: none, or the first 10 colliding waypoints; then the allowed
    contacts per rule. Nothing when the check was off (`collisions` is None)."""
    if collisions is None:
        return []
    hits = collisions["colliding_waypoints"]
    lines = []
    if not hits:
        lines.append(
            f"{indent}collisions: none in {collisions['checked_waypoints']} waypoints "
            f"(scene: {collisions['scene']['source']}; {collisions['ms']:.0f} ms)"
        )
    else:
        lines.append(f"{indent}WARNING: {len(hits)} colliding waypoint(s):")
        for hit in hits[:10]:
            pairs = ", ".join(" / ".join(p) for p in hit["pairs"][:3])
            lines.append(
                f"{indent}  waypoint {hit['index']} (t={hit['time_s']:.3f} s): {pairs} "
                f"({hit['penetration_m'] * 1e3:.1f} mm)"
            )
        if len(hits) > 10:
            lines.append(f"{indent}  ... and {len(hits) - 10} more (see report.json)")
    for name, rule in collisions.get("allowed", {}).items():
        if rule["waypoints"]:
            lines.append(
                f"{indent}  allowed: {name} at {len(rule['waypoints'])} waypoint(s) ({rule['why']})"
            )
    return lines
