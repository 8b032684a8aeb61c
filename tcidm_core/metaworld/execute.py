"""Follow a plan inside Meta-World's own environment, through its own action interface.

Meta-World's arm is a mocap weld: an action is a mocap displacement (x, y, z in units of
`action_scale`, 1 cm, clipped to +-1) and a gripper effort (+1 closes with full force, -1 opens).
The hand's orientation is fixed by the environment, so a plan is followed by its TCP positions.
The tracking controller puts the mocap where the hand must be at the next control step (the
planned TCP minus the TCP's current offset from the hand) plus the integral of the TCP's error
(`gain` of it per step), which the weld's sag, lag and contact forces leave; the integral keeps
only what the action's clip (1 cm a step) and Meta-World's mocap bounds let through. The
gripper follows the plan's binary open/closed command. Meta-World's unmodified physics and its
`info["success"]` decide; an episode counts as solved if it succeeds at any step (the usual
Meta-World protocol), within `max_steps` (500) control steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcidm_core.metaworld.env import CONTROL_HZ, make_env, tcp_pose

GAIN = 0.05
"""Share of the current TCP error added to the mocap target's integral each control step."""
LEAD_S = 0.0
"""How far (s) the mocap leads the planned TCP. Oracle replay, MT50: lead 0.025 s with gain
0.15 solved 40 of 50 at held-out seed 1, lead 0 with gain 0.05 43 of 50 (chosen on seed 0)."""


@dataclass(frozen=True)
class Execution:
    """Meta-World's verdict and how well the TCP followed the plan (m)."""

    success: bool
    success_step: int | None
    steps: int
    tcp_err_m: np.ndarray
    """Per control step while the plan runs: |planned - achieved TCP position| (m)."""


def execute_positions(
    task: str,
    seed: int,
    times_s: np.ndarray,
    p_base_tcp: np.ndarray,
    closed: np.ndarray,
    T_hand_tcp: np.ndarray,
    max_steps: int = 500,
    gain: float = GAIN,
    lead_s: float = LEAD_S,
) -> Execution:
    """Run the TCP positions `p_base_tcp` (N, 3; base frame, m) at `times_s` (N,; s from the
    plan's first frame, which is the environment's reset) with the gripper `closed` (N,) in a
    fresh environment of `task` / `seed`, until Meta-World reports success or `max_steps`."""
    env = make_env(task, seed)
    try:
        env.reset()
        t_end = float(times_s[-1])
        first: int | None = None
        errors = []
        integral = np.zeros(3)
        step = 0
        while step < max_steps:
            t_next = (step + 1) / CONTROL_HZ + lead_s
            p_now = tcp_pose(env, T_hand_tcp)[:3, 3]
            p_ref = _at(times_s, p_base_tcp, step / CONTROL_HZ)
            if step / CONTROL_HZ <= t_end:
                errors.append(float(np.linalg.norm(p_ref - p_now)))
            hand_now = env.data.body("hand").xpos
            integral += gain * (p_ref - p_now)
            feedforward = _at(times_s, p_base_tcp, t_next) - (p_now - hand_now)
            move = (feedforward + integral - env.data.mocap_pos[0]) / env.action_scale
            k = min(
                int(np.searchsorted(times_s, step / CONTROL_HZ, side="right")) - 1, len(closed) - 1
            )
            effort = 1.0 if closed[max(k, 0)] else -1.0
            _, _, _, truncated, info = env.step(np.append(np.clip(move, -1.0, 1.0), effort))
            step += 1
            # Anti-windup: the integral keeps only what the action and workspace clips let through.
            integral = env.data.mocap_pos[0] - feedforward
            if info["success"]:
                first = step
                break
            if truncated:
                break
        return Execution(first is not None, first, step, np.array(errors))
    finally:
        env.close()


def _at(times_s: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
    """Linear interpolation of positions (N, 3) at time t (held at the ends)."""
    return np.array([np.interp(t, times_s, p[:, i]) for i in range(3)])
