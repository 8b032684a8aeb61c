"""Meta-World task names, the MT10 / MT50 sets and the easy / medium / hard / very hard split.

The split is the one of Seo et al., "Masked World Models for Visual Control" (CoRL 2022,
appendix), by the success of RL agents on each task; it is used by later video-to-action work.
"""

from __future__ import annotations

from tcidm_core.errors import ConfigError

DIFFICULTY: dict[str, tuple[str, ...]] = {
    "easy": (
        "button-press", "button-press-topdown", "button-press-topdown-wall", "button-press-wall",
        "coffee-button", "dial-turn", "door-close", "door-lock", "door-open", "door-unlock",
        "drawer-close", "drawer-open", "faucet-close", "faucet-open", "handle-press",
        "handle-press-side", "handle-pull", "handle-pull-side", "lever-pull", "plate-slide",
        "plate-slide-back", "plate-slide-back-side", "plate-slide-side", "reach", "reach-wall",
        "window-close", "window-open", "peg-unplug-side",
    ),
    "medium": (
        "basketball", "bin-picking", "box-close", "coffee-pull", "coffee-push", "hammer",
        "peg-insert-side", "push-wall", "soccer", "sweep", "sweep-into",
    ),
    "hard": ("assembly", "hand-insert", "pick-out-of-hole", "pick-place", "push", "push-back"),
    "very hard": ("shelf-place", "disassemble", "stick-pull", "stick-push", "pick-place-wall"),
}  # fmt: skip
LEVELS = tuple(DIFFICULTY)
MT50 = tuple(f"{name}-v3" for names in DIFFICULTY.values() for name in names)
MT10 = (
    "reach-v3", "push-v3", "pick-place-v3", "door-open-v3", "drawer-open-v3", "drawer-close-v3",
    "button-press-topdown-v3", "peg-insert-side-v3", "window-open-v3", "window-close-v3",
)  # fmt: skip
"""Meta-World's MT10 (`metaworld.env_dict.MT10_V3`)."""


def difficulty(task: str) -> str:
    """The split level of a task name such as ``"reach-v3"``."""
    base = task.removesuffix("-v3")
    for level, names in DIFFICULTY.items():
        if base in names:
            return level
    raise ConfigError(f"unknown Meta-World task {task!r}; valid: mt10, mt50 or {list(MT50)}")


def parse_tasks(text: str) -> list[str]:
    """`mt10`, `mt50`, a split level (`easy`, `medium`, `hard`, `very-hard`) or comma-separated
    task names (with or without `-v3`)."""
    key = text.strip().lower()
    if key == "mt10":
        return list(MT10)
    if key == "mt50":
        return list(MT50)
    if key.replace("-", " ") in DIFFICULTY:
        return [f"{n}-v3" for n in DIFFICULTY[key.replace("-", " ")]]
    tasks = []
    for item in (t.strip() for t in text.split(",") if t.strip()):
        name = item if item.endswith("-v3") else f"{item}-v3"
        difficulty(name)
        tasks.append(name)
    if not tasks:
        raise ConfigError(f"--tasks {text!r}: no task; valid: mt10, mt50, a level or task names")
    return tasks
