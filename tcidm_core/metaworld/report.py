"""The Meta-World benchmark's report: a Markdown table and a PNG of success per task."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.collision.summary import wp_cell
from tcidm_core.metaworld.tasks import LEVELS, difficulty

METHODS = ("expert", "oracle", "tcidm", "paper", "franka_oracle", "franka_tcidm")
"""Every method, in table order: the Sawyer's (expert, oracle, tcidm, paper), then the
Franka + 2F-85 executing the oracle and the tcidm plan (`cross_replay.py`)."""
VIDEO_METHODS = ("tcidm", "paper")
"""Perceived plans (TCP error columns); `franka_tcidm` executes the `tcidm` plan."""


def _rate(rows: list[dict[str, Any]], method: str) -> tuple[int, int]:
    done = [r for r in rows if method in r]
    return sum(bool(r[method]) for r in done), len(done)


def format_table(rows: list[dict[str, Any]], methods: tuple[str, ...]) -> str:
    """Markdown: success per task (solved / episodes), per level and overall; TCP errors; the
    colliding waypoints of each executed method's joint plans / waypoints checked (0: none)."""
    shown = [m for m in METHODS if m in methods]
    errs = [m for m in VIDEO_METHODS if m in methods or f"franka_{m}" in methods]
    checked = [m for m in shown if m != "expert"]
    wp = [f"collision wp ({' / '.join(checked)})"] if checked else []
    head = ["task", "level", *shown, *[f"{m} TCP err cm / deg" for m in errs], *wp]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def line(name: str, level: str, group: list[dict[str, Any]]) -> str:
        cells = [name, level]
        for m in shown:
            k, n = _rate(group, m)
            cells.append(f"{k}/{n}" if n else "-")
        for m in errs:
            e = [r[f"{m}_err_cm"] for r in group if f"{m}_err_cm" in r]
            d = [r[f"{m}_err_deg"] for r in group if f"{m}_err_deg" in r]
            cells.append(f"{np.mean(e):.2f} / {np.mean(d):.1f}" if e else "-")
        if checked:
            cells.append(
                " / ".join(wp_cell(r.get(f"{m}_collisions") for r in group) for m in checked)
            )
        return "| " + " | ".join(cells) + " |"

    tasks = sorted({r["task"] for r in rows}, key=lambda t: (LEVELS.index(difficulty(t)), t))
    for task in tasks:
        lines.append(line(task, difficulty(task), [r for r in rows if r["task"] == task]))
    for level in LEVELS:
        group = [r for r in rows if r["level"] == level]
        if group:
            lines.append(line(f"**{level}**", "", group))
    lines.append(line("**all**", "", rows))
    failed = [r for r in rows if "error" in r]
    for r in failed:
        lines.append(f"\nepisode {r['task']} seed {r['seed']} {r['camera']} failed: {r['error']}")
    return "\n".join(lines)


def plot(rows: list[dict[str, Any]], methods: tuple[str, ...], path: Path) -> None:
    """Success per task (bars per method), tasks grouped by Meta-World's difficulty split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [m for m in METHODS if m in methods]
    tasks = sorted({r["task"] for r in rows}, key=lambda t: (LEVELS.index(difficulty(t)), t))
    x = np.arange(len(tasks))
    width = 0.8 / max(len(shown), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(tasks) + 2), 4))
    for i, m in enumerate(shown):
        rates = []
        for t in tasks:
            k, n = _rate([r for r in rows if r["task"] == t], m)
            rates.append(k / n if n else np.nan)
        ax.bar(x + (i - (len(shown) - 1) / 2) * width, rates, width, label=m)
    prev = None
    for i, t in enumerate(tasks):
        level = difficulty(t)
        if level != prev:
            if prev is not None:
                ax.axvline(i - 0.5, color="0.5", lw=0.8)
            ax.text(i - 0.4, 1.08, level, fontsize=8)
            prev = level
    ax.set_xticks(x, [t.removesuffix("-v3") for t in tasks], rotation=70, fontsize=7)
    ax.set_ylim(0, 1.15)
    ax.set_ylabel("Meta-World success")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
