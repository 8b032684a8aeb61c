"""A diatonic xylophone built in code with `mujoco.MjSpec`, and the detection of its notes.

The parameters (bar sizes, pitches, colours, suspension) are stored in
`xylophone.toml` (package data beside this module), with the facts they come from. Frame: the bars lie across the
world y axis, lowest note at +y (the player's left for a player facing +x), their long axis along x;
two rails under the nodes of the fundamental (0.224 L from each bar end) on four posts. Each bar is a
body on a vertical slide joint with a spring-damper, so a strike moves it down and it swings back.

A note sounds when a bar moves down faster than `NoteDetector.on_speed_m_s`; the bar is re-armed
only once it is back near rest and still, so a mallet resting on it does not repeat the note.
Names: `xylophone/bar_<note>` (body), `xylophone/<note>` (slide joint), `xylophone/rail_*`,
`xylophone/post_*` (the frame geoms).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from tcidm_core.collision.world import Workcell
from tcidm_core.errors import ConfigError
from tcidm_core.resources import package_file

PARAMS_PATH = package_file("tcidm_core.sim", "xylophone.toml")
PREFIX = "xylophone/"
RAIL_RADIUS_M = 0.006
TRAVEL_M = (-0.015, 0.005)
"""Slide range of a bar about its rest height (m): 15 mm down, 5 mm up."""
BAR_CONTYPE = 4
"""Bars collide with the robot (contype 1) but not with the frame or each other."""
FRAME_CONTYPE = 2


@dataclass(frozen=True)
class Bar:
    note: str
    hz: float
    rgba: tuple[float, float, float, float]
    length_m: float
    centre_m: np.ndarray
    """Centre of the bar's top face at rest (world frame, m)."""


@dataclass(frozen=True)
class Xylophone:
    """The instrument's geometry in the world frame (m), from the stored parameters."""

    pos_m: np.ndarray
    width_m: float
    thickness_m: float
    rail_height_m: float
    node_fraction: float
    spring_n_m: float
    damping_ratio: float
    density_kg_m3: float
    bars: tuple[Bar, ...] = field(default_factory=tuple)

    @property
    def notes(self) -> tuple[str, ...]:
        return tuple(b.note for b in self.bars)

    def bar(self, note: str) -> Bar:
        for b in self.bars:
            if b.note == note:
                return b
        raise ConfigError(f"xylophone has no bar {note!r}; bars: {list(self.notes)}")

    def bar_mass_kg(self, bar: Bar) -> float:
        return self.density_kg_m3 * bar.length_m * self.width_m * self.thickness_m

    def frame_geoms(self) -> tuple[str, ...]:
        return tuple(f"{PREFIX}{n}" for n in ("rail_near", "rail_far", *_POSTS))


_POSTS = ("post_near_low", "post_near_high", "post_far_low", "post_far_high")


def load_xylophone(pos_m: np.ndarray | list[float], path: Path = PARAMS_PATH) -> Xylophone:
    """The xylophone of the parameter file with its frame's footprint centred at `pos_m`."""
    try:
        raw = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"xylophone parameters {path}: {exc}") from None
    pos = np.asarray(pos_m, dtype=np.float64).reshape(-1)
    if pos.shape != (3,):
        raise ConfigError(f"xylophone position: expected [x, y, z] (m), got {pos_m!r}")
    entries = raw.get("bar", [])
    if len(entries) < 2:
        raise ConfigError(f"{path}: needs at least two [[bar]] entries")
    pitch = float(raw["width_m"]) + float(raw["gap_m"])
    top_z = pos[2] + float(raw["rail_height_m"]) + float(raw["thickness_m"])
    bars = []
    for i, entry in enumerate(entries):
        hz = float(entry["hz"])
        length = float(raw["lowest_length_m"]) * np.sqrt(float(raw["lowest_hz"]) / hz)
        y = pos[1] + pitch * ((len(entries) - 1) / 2 - i)
        rgba = tuple(float(v) for v in entry["rgba"])
        centre = np.array([pos[0], y, top_z])
        bars.append(Bar(str(entry["note"]), hz, rgba, float(length), centre))  # type: ignore[arg-type]
    return Xylophone(
        pos_m=pos,
        width_m=float(raw["width_m"]),
        thickness_m=float(raw["thickness_m"]),
        rail_height_m=float(raw["rail_height_m"]),
        node_fraction=float(raw["node_fraction"]),
        spring_n_m=float(raw["spring_n_m"]),
        damping_ratio=float(raw["damping_ratio"]),
        density_kg_m3=float(raw["mass_density_kg_m3"]),
        bars=tuple(bars),
    )


def add_xylophone(spec: mujoco.MjSpec, xylo: Xylophone, bars: bool = True) -> None:
    """Add the frame (and, with `bars`, the sprung bars) to `spec`'s world body."""
    world = spec.worldbody
    first, last = xylo.bars[0], xylo.bars[-1]
    half_pitch = 0.5 * abs(first.centre_m[1] - xylo.bars[1].centre_m[1])
    z_rail = xylo.pos_m[2] + xylo.rail_height_m - RAIL_RADIUS_M
    for side, sign in (("near", -1.0), ("far", 1.0)):
        ends = []
        for bar, dy in ((first, half_pitch), (last, -half_pitch)):
            x = bar.centre_m[0] + sign * (0.5 - xylo.node_fraction) * bar.length_m
            ends.append(np.array([x, bar.centre_m[1] + dy, z_rail]))
        world.add_geom(
            name=f"{PREFIX}rail_{side}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*ends[0], *ends[1]],
            size=[RAIL_RADIUS_M, 0, 0],
            rgba=[0.35, 0.22, 0.12, 1],
            contype=FRAME_CONTYPE,
            conaffinity=1,
        )
        for end, name in zip(ends, ("low", "high")):
            h = 0.5 * (z_rail - xylo.pos_m[2])
            world.add_geom(
                name=f"{PREFIX}post_{side}_{name}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.012, 0.012, h],
                pos=[end[0], end[1], xylo.pos_m[2] + h],
                rgba=[0.3, 0.2, 0.1, 1],
                contype=FRAME_CONTYPE,
                conaffinity=1,
            )
    if not bars:
        return
    for bar in xylo.bars:
        mass = xylo.bar_mass_kg(bar)
        body = world.add_body(
            name=f"{PREFIX}bar_{bar.note}",
            pos=list(bar.centre_m - [0, 0, 0.5 * xylo.thickness_m]),
            gravcomp=1.0,
        )
        joint = body.add_joint(
            name=f"{PREFIX}{bar.note}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, 0, 1],
            range=list(TRAVEL_M),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        joint.stiffness = [xylo.spring_n_m, 0.0, 0.0]
        joint.damping = [2.0 * xylo.damping_ratio * np.sqrt(xylo.spring_n_m * mass), 0.0, 0.0]
        body.add_geom(
            name=f"{PREFIX}bar_{bar.note}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * bar.length_m, 0.5 * xylo.width_m, 0.5 * xylo.thickness_m],
            rgba=list(bar.rgba),
            mass=mass,
            contype=BAR_CONTYPE,
            conaffinity=1,
            friction=[0.6, 0.005, 0.0001],
        )


def xylophone_workcell(xylo: Xylophone) -> Workcell:
    """The xylophone as the collision check's workcell: rails, posts and bars at rest."""
    return Workcell("xylophone", lambda spec: add_xylophone(spec, xylo), PREFIX)


@dataclass(frozen=True)
class Onset:
    """A detected note: time (s, on the replay's plan clock), bar, downward speed (m/s) then."""

    time_s: float
    note: str
    speed_m_s: float


class NoteDetector:
    """Step observer (`replay(..., step_observers=[...])`): bar speed threshold with re-arming.

    A bar sounds when its downward speed exceeds `on_speed_m_s` while armed. It is re-armed once
    it has stayed within `rest_m` of its rest height, slower than `rest_speed_m_s`, for `rest_s`
    seconds, so neither a held or resting mallet (bar pressed down, still) nor the bar's swing back
    through its rest height sounds again.
    """

    def __init__(
        self,
        xylo: Xylophone,
        on_speed_m_s: float = 0.1,
        rest_m: float = 0.001,
        rest_speed_m_s: float = 0.01,
        rest_s: float = 0.03,
    ) -> None:
        self.xylo = xylo
        self.on_speed_m_s = on_speed_m_s
        self.rest_m = rest_m
        self.rest_speed_m_s = rest_speed_m_s
        self.rest_s = rest_s
        self.onsets: list[Onset] = []
        self._adr: tuple[np.ndarray, np.ndarray] | None = None
        self._armed = np.ones(len(xylo.bars), dtype=bool)
        self._rest_since = np.zeros(len(xylo.bars))

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData, t_s: float) -> None:
        if self._adr is None:
            joints = [model.joint(f"{PREFIX}{b.note}") for b in self.xylo.bars]
            self._adr = (
                np.array([j.qposadr[0] for j in joints]),
                np.array([j.dofadr[0] for j in joints]),
            )
        qadr, vadr = self._adr
        z = data.qpos[qadr]
        v = data.qvel[vadr]
        rest = (np.abs(z) < self.rest_m) & (np.abs(v) < self.rest_speed_m_s)
        self._rest_since[~rest] = t_s
        self._armed |= rest & (t_s - self._rest_since >= self.rest_s)
        hit = self._armed & (-v > self.on_speed_m_s)
        for i in np.flatnonzero(hit):
            self.onsets.append(Onset(float(t_s), self.xylo.bars[i].note, float(-v[i])))
        self._armed &= ~hit
