"""Collision check of a JointPlan in MuJoCo: self-collision, the table and the frame-0 scene.

At every waypoint the arm joints are set to `q[k]` and the effector joints to where the
waypoint's commands hold them (`effector_pose.py`: the plan's gripper aperture; with
`effector_at_plan = false` they stay at the `home` keyframe, an open gripper); `mj_forward` runs
MuJoCo's own collision detection with the plugin's contype / conaffinity, excludes and parent
filter, and each contact deeper than `tolerance_m` is flagged with its pair of bodies. Contacts
inside one effector (the subtree of the tool's body) are the effector's own; contacts an
`allow.Allowed` rule names (the effector on the grasped object, a mallet head in a bar) are
counted per rule, not flagged. A `world.Workcell` (the xylophone) is part of the checked scene.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from tcidm_core.collision.allow import DEFAULT_ALLOWED, GRASP, Allowed, AllowList
from tcidm_core.collision.effector_pose import effector_poses
from tcidm_core.collision.frame0 import Frame0Scene
from tcidm_core.collision.obstacles import Boxes
from tcidm_core.collision.settings import CollisionSettings
from tcidm_core.collision.world import (
    GRASPED_BODY,
    SCENE_BODY,
    TABLE_BODY,
    Workcell,
    add_boxes,
    body_name,
    robot_data_at,
    table_box,
)
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import CollisionError, TcidmError
from tcidm_core.joint_plan import JointPlan
from tcidm_core.mujoco_errors import compile_spec


@dataclass(frozen=True)
class Collision:
    """One colliding waypoint: its body pairs and the deepest penetration (m)."""

    index: int
    time_s: float
    pairs: tuple[tuple[str, str], ...]
    penetration_m: float
    deepest: tuple[str, str] = ("", "")
    """The pair of bodies `penetration_m` deep."""

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "time_s": self.time_s,
            "pairs": [list(p) for p in self.pairs],
            "penetration_m": self.penetration_m,
            "deepest_pair": list(self.deepest),
        }


@dataclass(frozen=True)
class CollisionReport:
    """The check of one plan: colliding waypoints, and per allowed rule the waypoints it allowed
    (`grasp_contacts`: those of `allow.GRASP`)."""

    waypoints: int
    collisions: tuple[Collision, ...]
    grasp_contacts: tuple[int, ...]
    seconds: float
    scene: dict[str, Any] = field(default_factory=dict)
    allowed: dict[Allowed, tuple[int, ...]] = field(default_factory=dict)

    @property
    def colliding_waypoints(self) -> list[int]:
        return [c.index for c in self.collisions]

    def pair_counts(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for c in self.collisions:
            for a, b in c.pairs:
                counts[f"{a} / {b}"] = counts.get(f"{a} / {b}", 0) + 1
        return counts

    def to_json(self) -> dict[str, Any]:
        return {
            "checked_waypoints": self.waypoints,
            "colliding_waypoints": [c.to_json() for c in self.collisions],
            "pairs": self.pair_counts(),
            "grasp_contact_waypoints": list(self.grasp_contacts),
            "allowed": {
                rule.name: {"why": rule.why, "waypoints": list(hits)}
                for rule, hits in self.allowed.items()
            },
            "scene": self.scene,
            "ms": self.seconds * 1e3,
        }

    def summary(self) -> str:
        """One line: how many waypoints collide, the first one and its pairs."""
        if not self.collisions:
            return f"no collision in {self.waypoints} waypoints"
        first = self.collisions[0]
        pairs = ", ".join(f"{a} / {b}" for a, b in first.pairs[:3])
        return (
            f"{len(self.collisions)} of {self.waypoints} waypoints collide; first waypoint "
            f"{first.index} (t = {first.time_s:.3f} s): {pairs} "
            f"({first.penetration_m * 1e3:.1f} mm deep)"
        )


def effector_bodies(embodiment: Embodiment, model: mujoco.MjModel) -> np.ndarray:
    """Per body, the index of the effector subtree it belongs to (-1: none)."""
    owner = np.full(model.nbody, -1)
    for k, tool in enumerate(embodiment.config.tools):
        try:
            root = model.body(embodiment.tool_body(tool)).id
        except (TcidmError, KeyError):
            continue
        for b in range(model.nbody):
            a = b
            while a != 0 and a != root:
                a = int(model.body_parentid[a])
            if a == root:
                owner[b] = k
    return owner


def check_joint_plan(
    embodiment: Embodiment,
    plan: JointPlan,
    scene: Frame0Scene | None = None,
    settings: CollisionSettings | None = None,
    *,
    workcell: Workcell | None = None,
    allowed: Sequence[Allowed] = DEFAULT_ALLOWED,
    table: Boxes | None = None,
) -> CollisionReport:
    """Check every waypoint of `plan` on `embodiment` against itself, the table (`table`, base
    frame, m; default `world.table_box()`, the core's scene), `workcell` and `scene`; contacts
    the `allowed` rules name are counted, not flagged."""
    settings = settings or CollisionSettings()
    start = time.perf_counter()
    plan.require_joints(embodiment.joint_names)
    spec = embodiment.robot_spec()
    add_boxes(spec, TABLE_BODY, table_box() if table is None else table)
    if workcell is not None:
        workcell.add(spec)
    if scene is not None:
        if len(scene.obstacles):
            add_boxes(spec, SCENE_BODY, scene.obstacles)
        if len(scene.grasped):
            add_boxes(spec, GRASPED_BODY, scene.grasped)
    model = compile_spec(spec, f"{embodiment.name}: the collision-check scene")
    data, qadr = robot_data_at(model, plan.joint_names)
    owner = effector_bodies(embodiment, model)
    rules = AllowList(model, owner, allowed)
    poses = effector_poses(embodiment, plan) if settings.effector_at_plan else None
    eff_qadr = poses.qposadr(model) if poses is not None else None
    collisions: list[Collision] = []
    hits: list[list[int]] = [[] for _ in rules.rules]
    for k in range(plan.n_waypoints):
        data.qpos[qadr] = plan.q[k]
        if poses is not None:
            data.qpos[eff_qadr] = poses.qpos[k]
        mujoco.mj_forward(model, data)
        pairs: dict[tuple[str, str], float] = {}
        fired: set[int] = set()
        for contact in data.contact[: data.ncon]:
            if contact.dist >= -settings.tolerance_m:
                continue
            g1, g2 = int(contact.geom1), int(contact.geom2)
            b1, b2 = int(model.geom_bodyid[g1]), int(model.geom_bodyid[g2])
            if owner[b1] >= 0 and owner[b1] == owner[b2]:
                continue
            rule = rules.rule_of(g1, g2)
            if rule >= 0:
                fired.add(rule)
                continue
            n1, n2 = body_name(model, g1), body_name(model, g2)
            pair = (n1, n2) if n1 <= n2 else (n2, n1)
            pairs[pair] = max(pairs.get(pair, 0.0), -float(contact.dist))
        for rule in fired:
            hits[rule].append(k)
        if pairs:
            deepest = max(pairs, key=lambda p: pairs[p])
            collisions.append(
                Collision(k, float(plan.times[k]), tuple(sorted(pairs)), pairs[deepest], deepest)
            )
    stats = dict(scene.stats) if scene is not None else {"source": "none (self and table only)"}
    if workcell is not None:
        stats["workcell"] = workcell.name
    stats["effector"] = "at the plan's commands" if poses is not None else "at home"
    allowed_hits = {rule: tuple(h) for rule, h in zip(rules.rules, hits, strict=True)}
    return CollisionReport(
        plan.n_waypoints,
        tuple(collisions),
        allowed_hits.get(GRASP, ()),
        time.perf_counter() - start,
        stats,
        allowed_hits,
    )


def enforce(report: CollisionReport, what: str = "joint plan") -> None:
    """Raise `CollisionError` (one line) when `report` has a colliding waypoint."""
    if report.collisions:
        raise CollisionError(
            f"{what}: {report.summary()}; expected none (collision.fail / --fail-on-collision)"
        )


def check_for_report(
    embodiment: Embodiment,
    plan: JointPlan,
    scene: Frame0Scene | None = None,
    *,
    workcell: Workcell | None = None,
    allowed: Sequence[Allowed] = DEFAULT_ALLOWED,
    table: Boxes | None = None,
) -> dict[str, Any] | None:
    """The `collisions` entry of `report.json` per the embodiment's `[collision]` settings (None
    when `check = false`); raises `CollisionError` when a waypoint collides and `fail = true`."""
    settings = embodiment.config.collision
    if not settings.check:
        return None
    report = check_joint_plan(
        embodiment, plan, scene, settings, workcell=workcell, allowed=allowed, table=table
    )
    if settings.fail:
        enforce(report)
    return report.to_json()
