"""Intended contacts: the explicit allow-list of the collision check.

A contact deeper than `[collision].tolerance_m` is flagged unless an `Allowed` rule matches it.
A rule names two sides as `fnmatch` patterns, each matched against the geom's name and its body's
name (either matching is enough), in either order; `EFFECTOR` matches every body of an effector's
subtree (the tool body of `Embodiment.tool_body` and below). Allowed contacts are counted per rule
in `report.json` (`collisions.allowed`), never dropped silently.

The rules the demos use, and only these, are here:
- `GRASP`: an effector on the object it is to grasp or push (`grasped_object`: the frame-0 voxels
  near the grasp points); an arm link in that object is still flagged;
- `MALLET_STRIKES`: a mallet head in a xylophone bar (the strike aims 12 mm below the top face);
  the handle, the adapter and the arm in a bar, or anything in the frame, are still flagged.
Everything else, the table included, is flagged: a hand's fingers pressed into the table are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fnmatch import fnmatchcase

import mujoco
import numpy as np

from tcidm_core.collision.world import GRASPED_BODY

EFFECTOR = "<effector>"
"""Pattern: any body of an effector's subtree."""


@dataclass(frozen=True)
class Allowed:
    """An intended contact between geoms matching `a` and geoms matching `b` (see the module)."""

    a: str
    b: str
    why: str

    @property
    def name(self) -> str:
        return f"{self.a} / {self.b}"


GRASP = Allowed(EFFECTOR, GRASPED_BODY, "the effector on the object it grasps or pushes")
MALLET_STRIKES = Allowed(
    "*mallet_head", "xylophone/bar_*", "a mallet head strikes a bar (the task)"
)
DEFAULT_ALLOWED: tuple[Allowed, ...] = (GRASP,)


class AllowList:
    """Per geom pair of one compiled model: the index of the first rule allowing it, or -1."""

    def __init__(
        self, model: mujoco.MjModel, owner: np.ndarray, rules: Sequence[Allowed] = DEFAULT_ALLOWED
    ) -> None:
        self.rules = tuple(rules)
        self._owner = owner
        self._sides = [(self._matches(model, r.a), self._matches(model, r.b)) for r in self.rules]

    def _matches(self, model: mujoco.MjModel, pattern: str) -> np.ndarray:
        """Boolean (ngeom,): geom g's name or its body's name matches `pattern`."""
        if pattern == EFFECTOR:
            return np.asarray(self._owner[model.geom_bodyid] >= 0)
        out = np.zeros(model.ngeom, dtype=bool)
        for g in range(model.ngeom):
            body = model.body(int(model.geom_bodyid[g])).name
            out[g] = fnmatchcase(model.geom(g).name, pattern) or fnmatchcase(body, pattern)
        return out

    def rule_of(self, g1: int, g2: int) -> int:
        """The first rule allowing a contact of geoms `g1` and `g2`; -1: none (flag it)."""
        for i, (a, b) in enumerate(self._sides):
            if (a[g1] and b[g2]) or (a[g2] and b[g1]):
                return i
        return -1
