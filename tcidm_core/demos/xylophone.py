"""Play the xylophone with a two-mallet embodiment: scripted strikes, MuJoCo replay, note onsets.

`strike_plan` turns intended notes into a `ToolPlan` for the mallets: each strike drops the head
from `HOVER_M` above the bar's top face to `PRESS_M` below it on a minimum-jerk descent timed so
that the head reaches the top face at the note's onset, then lifts back; between strikes each
mallet travels above the bars. `play` replays a `JointPlan` in the xylophone scene and reports
the detected onsets (`NoteDetector`), robot-robot contacts and joint limit violations.

Geometry: world frame, metres; the mallet head's centre is the TCP, pointing down while playing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from tcidm_core.demos.melody import Note
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError, TcidmError
from tcidm_core.ik.retime import finite_difference_rates, limit_ratios
from tcidm_core.joint_plan import JointPlan
from tcidm_core.motion import Keyframe, min_jerk, sample_keyframes
from tcidm_core.sim.replay import ReplayResult, replay
from tcidm_core.sim.scene import FRONT_CAMERA, SIDE_CAMERA, Camera, compose_scene
from tcidm_core.sim.xylophone import NoteDetector, Onset, Xylophone, add_xylophone
from tcidm_core.tool_plan import ToolPlan, ToolTrack

HOVER_M = 0.04
"""Height of the mallet head's lowest point above the bar's top face between strikes."""
PRESS_M = 0.012
"""How far below the top face the strike aims (the bar gives way on its spring)."""
DOWN_S = 0.2
UP_S = 0.2
MIN_TRAVEL_S = 0.05
LIFT_THEN_TRAVEL_S = 0.3
"""With less time than `UP_S` + this before its next strike, a mallet lifts straight towards the
next bar's hover pose (no separate lift): no fast sideways dash between neighbouring bars."""
START_TRAVEL_S = 0.8
"""From the start pose (straight down) to the first strike: the mallet also leans over."""
CONTACT_LEAD_S = 0.015
"""The head touches the bar this long before the note's onset: the measured delay from contact to
the detected onset in this model (the bar must first reach `NoteDetector.on_speed_m_s`)."""
REST_TRAVEL_S = 0.35
"""A mallet with at least twice this long until its next strike goes back to its start pose in
between, out of the other mallet's way (two UR5 wrists cannot hover above neighbouring bars)."""
HEAD_DOWN = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Mallet orientation pointing straight down: tool z (out of the mallet) down, tool x along -y."""
TILT_RAD = 0.0
"""While playing, each mallet may lean outwards (its flange away from the xylophone's centre line)
by this angle. 0: straight down, which tracks best in the plan video; the dual UR5 faces itself
across the xylophone, so its wrists stay apart without leaning."""
FPS = 30.0
TAIL_S = 0.6
CAMERAS = (
    Camera(FRONT_CAMERA, pos_m=(1.25, 0.0, 0.85), target_m=(0.35, 0.0, 0.12), fovy_deg=50.0),
    Camera(SIDE_CAMERA, pos_m=(0.45, -1.2, 0.55), target_m=(0.38, 0.0, 0.15), fovy_deg=50.0),
)


def _crossing_fraction() -> float:
    """Fraction of the descent's duration at which the head reaches the top face."""
    target = HOVER_M / (HOVER_M + PRESS_M)
    s = np.linspace(0.0, 1.0, 20001)
    return float(s[np.searchsorted(min_jerk(s), target)])


def lean(side: float) -> np.ndarray:
    """World rotation that leans a mallet on the +y (`side` > 0) or -y side outwards."""
    a = -np.sign(side) * TILT_RAD
    return np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])


def head_pose(
    xylo: Xylophone,
    note: str,
    head_radius_m: float,
    above_m: float,
    R_base_tcp: np.ndarray = HEAD_DOWN,
) -> np.ndarray:
    """TCP pose with the head's lowest point `above_m` above the centre of `note`'s top face;
    `R_base_tcp` must point the mallet (tool z) down."""
    T = np.eye(4)
    T[:3, :3] = R_base_tcp
    T[:3, 3] = xylo.bar(note).centre_m + [0.0, 0.0, head_radius_m + above_m]
    return T


def strike_plan(
    embodiment: Embodiment,
    xylo: Xylophone,
    notes: Sequence[Note],
    head_radius_m: float,
    fps: float = FPS,
    q_start: np.ndarray | None = None,
) -> ToolPlan:
    """A `ToolPlan` for every tool of `embodiment` that plays `notes` (onsets on the plan clock).

    Tools start at their pose at `q_start` (default `home`), a tool without notes holds it, and a
    mallet returns there between strikes when it has time (`REST_TRAVEL_S`). Mallets strike with
    the start orientation (leaned outwards by `TILT_RAD`).
    """
    T_start = embodiment.fk(embodiment.home_q if q_start is None else q_start)
    tools = list(embodiment.config.tools)
    unknown = sorted({n.tool for n in notes} - set(tools))
    if unknown:
        raise ConfigError(f"notes for tool(s) {unknown}; {embodiment.name} has tools {tools}")
    if not notes:
        raise ConfigError("strike_plan: no notes to play")
    f = _crossing_fraction()
    end_s = max(n.time_s for n in notes) + (1.0 - f) * DOWN_S + UP_S + START_TRAVEL_S + TAIL_S
    tracks: list[ToolTrack] = []
    times = np.zeros(0)
    for tool in tools:
        keys = [Keyframe(0.0, T_start[tool])]
        side = float(np.sign(T_start[tool][1, 3] - xylo.pos_m[1]))
        T_rest = T_start[tool].copy()
        T_rest[:3, :3] = lean(side) @ T_start[tool][:3, :3]
        if T_rest[2, 2] > -0.9:
            raise ConfigError(
                f"{tool}: the mallet must point down at the start pose to play (tool z "
                f"{np.round(T_rest[:3, 2], 2).tolist()} in the base frame)"
            )
        own = sorted((n for n in notes if n.tool == tool), key=lambda n: n.time_s)
        for i, note in enumerate(own):
            t_hover = note.time_s - CONTACT_LEAD_S - f * DOWN_S
            if t_hover - keys[-1].time_s >= 2 * REST_TRAVEL_S:
                if len(keys) > 1:  # back to rest after the previous strike
                    keys.append(Keyframe(keys[-1].time_s + REST_TRAVEL_S, T_rest))
                travel = REST_TRAVEL_S if len(keys) > 1 else START_TRAVEL_S
                if t_hover - keys[-1].time_s > travel + 1e-6:  # wait there
                    keys.append(Keyframe(t_hover - travel, keys[-1].T_base_tcp))
            if t_hover - keys[-1].time_s < MIN_TRAVEL_S:
                raise ConfigError(
                    f"note {note.note} at {note.time_s:.3f} s for {tool}: this mallet needs "
                    f"{MIN_TRAVEL_S + f * DOWN_S + UP_S:.2f} s after its previous strike, got "
                    f"{t_hover - keys[-1].time_s + f * DOWN_S + UP_S:.3f} s"
                )
            hover = head_pose(xylo, note.note, head_radius_m, HOVER_M, T_rest[:3, :3])
            keys.append(Keyframe(t_hover, hover))
            press = head_pose(xylo, note.note, head_radius_m, -PRESS_M, T_rest[:3, :3])
            keys.append(Keyframe(t_hover + DOWN_S, press))
            t_next = own[i + 1].time_s - CONTACT_LEAD_S - f * DOWN_S if i + 1 < len(own) else np.inf
            if t_next - (t_hover + DOWN_S) >= UP_S + LIFT_THEN_TRAVEL_S:
                keys.append(Keyframe(t_hover + DOWN_S + UP_S, hover))
            # else: lift and move on to the next bar's hover in one smooth motion
        if len(keys) > 1:  # home again after the last strike
            keys.append(Keyframe(keys[-1].time_s + START_TRAVEL_S, T_rest))
        if keys[-1].time_s < end_s - 1e-9:
            keys.append(Keyframe(end_s, keys[-1].T_base_tcp))
        times, poses, _ = sample_keyframes(keys, fps)
        n = times.shape[0]
        tracks.append(ToolTrack(tool, poses, np.ones(n, dtype=bool), np.zeros(n)))
    return ToolPlan(fps=fps, times=times, tools=tuple(tracks))


def xylophone_scene(embodiment: Embodiment, xylo: Xylophone) -> mujoco.MjSpec:
    """The embodiment at its table with the xylophone and the `tcidm/front` / `tcidm/side` cameras."""
    spec = compose_scene(
        embodiment.robot_spec(), cameras=CAMERAS, timestep_s=embodiment.config.sim.timestep_s
    )
    add_xylophone(spec, xylo)
    return spec


class ContactMonitor:
    """Step observer: contacts between geoms of different arms (`left/...` vs `right/...`),
    and between the robot and the xylophone frame. Counts physics steps with such contact."""

    def __init__(self, prefixes: Sequence[str] = ("left/", "right/")) -> None:
        self.prefixes = tuple(prefixes)
        self.arm_arm_steps = 0
        self.mallet_mallet_steps = 0
        self.frame_steps = 0
        self._owner: np.ndarray | None = None
        self._mallet: np.ndarray | None = None
        self._frame: np.ndarray | None = None

    def _index(self, model: mujoco.MjModel) -> None:
        owner = np.full(model.ngeom, -1)
        mallet = np.zeros(model.ngeom, dtype=bool)
        frame = np.zeros(model.ngeom, dtype=bool)
        for g in range(model.ngeom):
            body = model.body(int(model.geom_bodyid[g])).name
            for i, p in enumerate(self.prefixes):
                if body.startswith(p):
                    owner[g] = i
            mallet[g] = "mallet" in body
            name = model.geom(g).name
            frame[g] = name.startswith("xylophone/rail") or name.startswith("xylophone/post")
        self._owner, self._mallet, self._frame = owner, mallet, frame

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData, t_s: float) -> None:
        if self._owner is None:
            self._index(model)
        assert self._owner is not None and self._mallet is not None and self._frame is not None
        arm = mallet = frame = False
        for c in data.contact[: data.ncon]:
            a, b = int(c.geom1), int(c.geom2)
            oa, ob = self._owner[a], self._owner[b]
            if oa >= 0 and ob >= 0 and oa != ob:
                arm = True
                mallet = mallet or bool(self._mallet[a] and self._mallet[b])
            if (oa >= 0 and self._frame[b]) or (ob >= 0 and self._frame[a]):
                frame = True
        self.arm_arm_steps += arm
        self.mallet_mallet_steps += mallet
        self.frame_steps += frame


def limit_violations(embodiment: Embodiment, plan: JointPlan) -> dict[str, int]:
    """Waypoints outside the position limits, steps above the velocity limits and waypoints
    above the acceleration limits (finite differences on the plan's times)."""
    lim = embodiment.limits
    q = plan.q
    pos = int(np.any((q < lim.lower - 1e-9) | (q > lim.upper + 1e-9), axis=1).sum())
    ratios = limit_ratios(finite_difference_rates(q, plan.times), lim)
    over = {k: int((r > 1 + 1e-6).sum()) for k, r in ratios.items() if k != "jerk"}
    return {"position": pos, **over}


@dataclass
class Performance:
    """What a replay played: onsets, contacts, limits, and the replay itself."""

    onsets: list[Onset]
    contacts: dict[str, int]
    violations: dict[str, int]
    replay: ReplayResult
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def played(self) -> list[tuple[float, str]]:
        return [(o.time_s, o.note) for o in self.onsets]


def play(
    embodiment: Embodiment,
    xylo: Xylophone,
    joint_plan: JointPlan,
    video_path: Path | None = None,
    camera: str = FRONT_CAMERA,
    observers: Sequence[Any] = (),
    spec: mujoco.MjSpec | None = None,
) -> Performance:
    """Replay `joint_plan` in the xylophone scene; detect notes and contacts at every step."""
    detector = NoteDetector(xylo)
    contacts = ContactMonitor()
    result = replay(
        embodiment,
        joint_plan,
        spec if spec is not None else xylophone_scene(embodiment, xylo),
        video_path=video_path,
        camera=camera,
        hold_s=0.3,
        observers=observers,
        step_observers=[detector, contacts],
    )
    if np.any(~np.isfinite(joint_plan.q)):
        raise TcidmError("play: the joint plan has non-finite values")
    return Performance(
        onsets=detector.onsets,
        contacts={
            "arm_arm_steps": contacts.arm_arm_steps,
            "mallet_mallet_steps": contacts.mallet_mallet_steps,
            "robot_frame_steps": contacts.frame_steps,
        },
        violations=limit_violations(embodiment, joint_plan),
        replay=result,
    )
