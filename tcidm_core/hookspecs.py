"""pluggy hook specifications of the `tcidm` project (entry-point group `tcidm`).

A plugin is a module (named by an entry point in the `tcidm` group) that implements any of these
hooks with `@tcidm_core.hookimpl`. Each hook receives a `register` callable, in the style of llm.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    from tcidm_core.registry import ComponentEntry, EmbodimentEntry, IKBackendEntry

PROJECT = "tcidm"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def tcidm_register_embodiments(register: Callable[[EmbodimentEntry], None]) -> None:
    """Register robots: `register(EmbodimentEntry(name, factory, config_path, description))`."""


@hookspec
def tcidm_register_effector_heads(register: Callable[[ComponentEntry], None]) -> None:
    """Register gripper aperture sources, chosen by `[effector] source = NAME` beside the built-in
    learned / geometric / fused / scripted: `register(ComponentEntry(name, factory))`, where
    `factory()` returns a callable `(ApertureInputs) -> (aperture_m (N,), info, warnings)`
    (`tcidm_core.heads.aperture`); the core times its output by the tool's rests like the rest."""


@hookspec
def tcidm_register_perception_backends(register: Callable[[ComponentEntry], None]) -> None:
    """Register perception backends (tool masks, point trackers, depth, features)."""


@hookspec
def tcidm_register_executors(register: Callable[[ComponentEntry], None]) -> None:
    """Register executors (a controller that runs JointPlans: a real robot, or a simulation),
    chosen by `tcidm dry-run --executor NAME`: `register(ComponentEntry(name, factory))`, where
    `factory(embodiment, options)` (`tcidm_core.execute.base.ExecutorOptions`) returns an
    `Executor` (`check(plan)` -> refusals, `execute(plan)`); it may raise `ConfigError` for an
    embodiment it cannot drive. The built-in `mujoco` executor is registered the same way."""


@hookspec
def tcidm_register_ik_backends(register: Callable[[IKBackendEntry], None]) -> None:
    """Register IK backends, chosen by `[ik] backend = NAME`: `register(IKBackendEntry(name,
    factory, frames))`, where `factory(embodiment)` returns an `IKBackend`
    (`tcidm_core.ik.base`: `joint_names`, `fk(q)`, `solve_raw(targets, dt_s, q_start)`) for the
    embodiment's `joint_names` and one TCP frame per arm: its MJCF site (`frames="site"`,
    `embodiment.ik_model`) or its URDF link (`frames="link"`, `embodiment.urdf_path()`). The
    built-in `mink` and `placo` are registered the same way (`tcidm_core.ik.plugin`)."""


@hookspec
def tcidm_register_retargeters(register: Callable[[ComponentEntry], None]) -> None:
    """Register hand retargeters (21 hand keypoints in the wrist frame -> a hand's actuator
    commands), chosen by a hand plugin's `[effector] retargeter = NAME`:
    `register(ComponentEntry(name, factory))`, where `factory(hand, weights)` (a
    `tcidm_core.hands.robot_hand.RobotHand`, the plugin's weights file or None) returns a
    `tcidm_core.hands.retarget.Retargeter`. The built-in `learned` and `optimisation` are
    registered the same way (`tcidm_core.hands.plugin`)."""


@hookspec
def tcidm_register_benchmarks(register: Callable[[ComponentEntry], None]) -> None:
    """Register benchmarks, run by `tcidm bench NAME`: `register(ComponentEntry(name, factory,
    description))`, where `factory(registry, args)` (the `Registry`, the parsed `tcidm bench`
    arguments: `--embodiment`, `--set`, `--out`, `--workers`, ...) runs it and returns the table
    to print (str). The built-in ones are registered the same way (`tcidm_core.bench.plugin`)."""
