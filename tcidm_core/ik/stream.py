"""A JointPlan streamed at a controller's rate (e.g. 1 kHz) within every joint limit (ruckig).

A JointPlan holds one joint configuration per ToolPlan frame (30 Hz), retimed so that its
waypoints' finite differences keep the velocity, acceleration and jerk limits (`ik/retime.py`).
A controller such as the Franka's wants a command every millisecond, and checks the positions it
receives the same way, by differentiating them at its own rate. `stream_plan` joins consecutive
waypoints with jerk-limited segments computed by ruckig (time-optimal trajectories with
piecewise-constant jerk) and samples them at `rate_hz`:

- The stream starts at rest at `q[0]` and ends at rest at `q[-1]`, as a controller expects.
- It passes through **every waypoint exactly** (position), at a velocity and acceleration
  estimated from the waypoints (`waypoint_states`: shape-preserving slopes, zero at a reversal or
  a rest, so it does not overshoot a waypoint). No intermediate states are added and it never
  stops at a waypoint that the plan moves through, except where ruckig cannot reach that state in
  time (below).
- Each segment takes at least the plan's interval (never faster than the plan, as the retime);
  ruckig lengthens it where the limits need more time. Where the time-synchronised segment of
  all joints would take much longer than the plan (ruckig's "blocked" durations for a joint with
  a moving start and end), the waypoint's velocity and acceleration are scaled down (to 75 %,
  50 %, 25 %, finally 0: a stop at that waypoint), keeping the shortest segment.
- Between waypoints the joints follow ruckig's profiles, not the straight lines between the
  waypoints: `Stream.deviation_rad` is the largest difference (rad) from the piecewise-linear
  plan at the same fraction of each segment.

Limits: joint ranges and velocities (the URDF), accelerations and jerks (`[limits.ARM]`, read by
`ik/rate_limits.py`): the embodiment's `ArmLimits`, the same as the retime's. Where an
embodiment declares no jerk (the maker publishes none, e.g. the UR5), the stream uses
`acceleration / JERK_RAMP_S` (`Stream.jerk_derived`). Ruckig plans to `MARGIN` of each limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tcidm_core.errors import StreamError
from tcidm_core.ik.base import ArmLimits
from tcidm_core.joint_plan import JointPlan

MARGIN = 0.99
"""Fraction of each velocity, acceleration and jerk limit given to ruckig: the stream keeps 1 %
of headroom, so a controller's own differentiation and rounding never read a sample over."""

JERK_RAMP_S = 0.01
"""Where no jerk limit is declared: the time (s) to ramp to full acceleration, jerk = a_max /
JERK_RAMP_S (a conservative engineering figure: the Panda's published values give 2 ms)."""

MAX_RATE_HZ = 10_000.0
"""Highest stream rate accepted (controllers run at 125 Hz to 1 kHz)."""

SCALES = (1.0, 0.75, 0.5, 0.25, 0.0)
"""Waypoint velocity / acceleration scales tried, in order, for a segment that runs long."""

LONG_SEGMENT = 1.05
"""A segment longer than this times the plan's interval tries the next scale."""

STATE_MARGIN = 0.98
"""Waypoint velocities and accelerations are kept within this fraction of ruckig's limits."""


@dataclass(frozen=True)
class Stream:
    """A JointPlan sampled at `rate_hz`: sample i is at `times[i] = i / rate_hz` (s, from the
    stream's start), with joint positions `q` (M x nq, rad or m, the plan's `joint_names`
    order), velocities `qd` (rad/s) and accelerations `qdd` (rad/s^2) from ruckig's profiles.

    `waypoint_times` (N,) are when the stream passes each waypoint (s); `waypoint_index` (M,) is
    the fractional waypoint of each sample (k + fraction of segment k), used to interpolate the
    plan's effector commands; `limits` are the limits it keeps (with the derived jerk, if any).
    """

    rate_hz: float
    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    joint_names: tuple[str, ...]
    waypoint_times: np.ndarray
    waypoint_index: np.ndarray
    limits: ArmLimits
    jerk_derived: bool
    plan_duration_s: float
    """The JointPlan's duration (s, its retimed `times`)."""
    deviation_rad: float
    """Largest |stream - piecewise-linear plan| (rad) over samples and joints."""
    deviation_joint: str
    deviation_time_s: float
    scaled_waypoints: int
    """Waypoints whose velocity / acceleration had to be scaled down (0 = stop there)."""
    stopped_waypoints: int
    """Interior waypoints where the stream stops although the plan moves through them."""
    seconds: float
    """Wall time (s) the streaming took."""

    @property
    def n_samples(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.times[-1])

    def effector_ctrl(self, plan: JointPlan) -> tuple[tuple[str, ...], np.ndarray]:
        """The plan's effector actuator commands (those not named like a joint) at every sample
        (M x n_effector), interpolated linearly between waypoints as `sim.replay` does."""
        names = tuple(a for a in plan.actuator_names if a not in plan.joint_names)
        grid = np.arange(plan.n_waypoints, dtype=np.float64)
        values = np.zeros((self.n_samples, len(names)))
        for j, name in enumerate(names):
            column = plan.ctrl[:, plan.actuator_names.index(name)]
            values[:, j] = np.interp(self.waypoint_index, grid, column)
        return names, values

    def summary(self) -> dict[str, object]:
        """Figures for reports (durations in s, deviation in rad)."""
        return {
            "rate_hz": self.rate_hz,
            "samples": self.n_samples,
            "duration_s": self.duration_s,
            "plan_duration_s": self.plan_duration_s,
            "stretch": self.duration_s / self.plan_duration_s if self.plan_duration_s else 1.0,
            "deviation_rad": self.deviation_rad,
            "deviation_joint": self.deviation_joint,
            "deviation_time_s": self.deviation_time_s,
            "scaled_waypoints": self.scaled_waypoints,
            "stopped_waypoints": self.stopped_waypoints,
            "jerk": f"derived, a_max / {JERK_RAMP_S:g} s" if self.jerk_derived else "declared",
            "ms": self.seconds * 1e3,
        }


def check_rate(rate_hz: float) -> float:
    """`rate_hz` as a float in (0, MAX_RATE_HZ], else a `StreamError` naming it."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        rate = math.nan
    if not (math.isfinite(rate) and 0.0 < rate <= MAX_RATE_HZ):
        raise StreamError(
            f"--rate: {rate_hz!r} Hz is not valid; expected a number > 0 and <= {MAX_RATE_HZ:g} "
            "(e.g. 1000 for a Franka, 500 for a UR e-series)"
        )
    return rate


def stream_limits(limits: ArmLimits) -> tuple[ArmLimits, bool]:
    """`limits` with a jerk for every joint (declared, else `acceleration / JERK_RAMP_S`), and
    whether it was derived. Needs accelerations (every embodiment declares them)."""
    if limits.acceleration is None:
        raise StreamError("stream: the limits have no joint accelerations ([limits.ARM])")
    if limits.jerk is not None:
        return limits, False
    return replace(limits, jerk=limits.acceleration / JERK_RAMP_S), True


def waypoint_states(
    q: np.ndarray, times_s: np.ndarray, limits: ArmLimits
) -> tuple[np.ndarray, np.ndarray]:
    """Velocities (rad/s) and accelerations (rad/s^2) at waypoints `q` (N x nq) at `times_s`.

    Velocities are shape-preserving slopes (a weighted harmonic mean of the neighbouring
    segments' slopes; zero where they differ in sign or one is zero, and at both ends);
    accelerations the central difference of those. Both are brought inside what ruckig accepts
    as a target: |v| and |a| within `STATE_MARGIN` of the limits, and the velocity reached after
    bringing the acceleration to zero at full jerk, v + a|a| / 2j, within the velocity limit.
    `limits` must have jerks (`stream_limits`).
    """
    assert limits.acceleration is not None and limits.jerk is not None
    n = q.shape[0]
    v = np.zeros_like(q)
    a = np.zeros_like(q)
    if n < 3:
        return v, a
    h = np.diff(times_s)
    slope = np.diff(q, axis=0) / h[:, None]
    w1 = (2.0 * h[1:] + h[:-1])[:, None]
    w2 = (h[1:] + 2.0 * h[:-1])[:, None]
    s0, s1 = slope[:-1], slope[1:]
    same = s0 * s1 > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = (w1 + w2) / (w1 / s0 + w2 / s1)
    v[1:-1] = np.where(same, mean, 0.0)
    v_cap = STATE_MARGIN * MARGIN * limits.velocity
    a_cap = STATE_MARGIN * MARGIN * limits.acceleration
    j_cap = MARGIN * limits.jerk
    v = np.clip(v, -v_cap, v_cap)
    a[1:-1] = (v[2:] - v[:-2]) / (times_s[2:] - times_s[:-2])[:, None]
    a = np.clip(a, -a_cap, a_cap)
    # Accelerating further (a with the sign of v) must not carry v over its limit on the ramp.
    room = np.maximum(v_cap - np.abs(v), 0.0)
    a_room = np.sqrt(2.0 * j_cap * room)
    speeding = a * v > 0.0
    a = np.where(speeding, np.sign(a) * np.minimum(np.abs(a), a_room), a)
    return v, a


def stream_plan(plan: JointPlan, limits: ArmLimits, rate_hz: float = 1000.0) -> Stream:
    """Stream `plan` at `rate_hz` within `limits` (the embodiment's `ArmLimits`, in the plan's
    joint order); see the module docstring for how it meets the waypoints."""
    import time

    from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

    start = time.perf_counter()
    rate = check_rate(rate_hz)
    if tuple(limits.joint_names) != plan.joint_names:
        raise StreamError(
            f"stream: the limits are for joints {list(limits.joint_names)}, the plan has "
            f"{list(plan.joint_names)}"
        )
    limits, derived = stream_limits(limits)
    assert limits.acceleration is not None and limits.jerk is not None
    q = plan.q
    t = plan.times - plan.times[0]
    n, dof = q.shape
    outside = np.flatnonzero(np.any((q < limits.lower) | (q > limits.upper), axis=1))
    if outside.size:
        raise StreamError(
            f"stream: waypoint(s) {outside[:5].tolist()} outside the joint ranges; expected "
            "every waypoint within [lower, upper] (an IK plan always is)"
        )
    v, a = waypoint_states(q, t, limits)
    otg = Ruckig(dof)
    inp = InputParameter(dof)
    inp.max_velocity = (MARGIN * limits.velocity).tolist()
    inp.max_acceleration = (MARGIN * limits.acceleration).tolist()
    inp.max_jerk = (MARGIN * limits.jerk).tolist()
    inp.min_position = limits.lower.tolist()
    inp.max_position = limits.upper.tolist()
    segments: list[Trajectory] = []
    state = (q[0], np.zeros(dof), np.zeros(dof))
    scaled = stopped = 0
    for k in range(n - 1):
        inp.current_position, inp.current_velocity, inp.current_acceleration = (
            x.tolist() for x in state
        )
        inp.target_position = q[k + 1].tolist()
        inp.minimum_duration = float(t[k + 1] - t[k])
        best: tuple[Trajectory, float] | None = None
        for s in SCALES:
            inp.target_velocity = (s * v[k + 1]).tolist()
            inp.target_acceleration = (s * a[k + 1]).tolist()
            trajectory = Trajectory(dof)
            try:
                result = otg.calculate(inp, trajectory)
            except RuckigError:  # ruckig's own check of the target state
                continue
            if result not in (Result.Working, Result.Finished):
                continue
            if best is None or trajectory.duration < best[0].duration - 1e-9:
                best = (trajectory, s)
            if trajectory.duration <= LONG_SEGMENT * inp.minimum_duration:
                break
        if best is None:
            raise StreamError(
                f"stream: no jerk-limited segment from waypoint {k} to {k + 1} stays within "
                "the joint limits"
            )
        trajectory, s = best
        if s < 1.0 and np.any(v[k + 1] != 0.0):
            scaled += 1
            stopped += int(s == 0.0 and k + 1 < n - 1)
        segments.append(trajectory)
        state = (q[k + 1], s * v[k + 1], s * a[k + 1])
    return _sample(plan, segments, limits, derived, rate, scaled, stopped, start)


def _sample(
    plan: JointPlan,
    segments: list,  # ruckig Trajectory per segment
    limits: ArmLimits,
    derived: bool,
    rate: float,
    scaled: int,
    stopped: int,
    start: float,
) -> Stream:
    """Sample the joined segments at `rate` (the last sample: the end, at rest, held)."""
    import time

    q_plan = plan.q
    n, dof = q_plan.shape
    durations = np.array([s.duration for s in segments], dtype=np.float64)
    t_way = np.concatenate([[0.0], np.cumsum(durations)])
    m = int(math.ceil(t_way[-1] * rate - 1e-9)) + 1
    times = np.arange(m, dtype=np.float64) / rate
    q = np.repeat(q_plan[-1:], m, axis=0)
    qd = np.zeros((m, dof))
    qdd = np.zeros((m, dof))
    index = np.full(m, float(n - 1))
    if n > 1:
        seg = np.clip(np.searchsorted(t_way, times, side="right") - 1, 0, n - 2)
        for i in np.flatnonzero(times < t_way[-1]):
            k = int(seg[i])
            tau = float(times[i] - t_way[k])
            p, vel, acc = segments[k].at_time(tau)
            q[i], qd[i], qdd[i] = p, vel, acc
            index[i] = k + min(tau / durations[k], 1.0) if durations[k] > 0 else k
        lo = np.floor(index).astype(int).clip(0, n - 2)
        frac = (index - lo)[:, None]
        linear = (1.0 - frac) * q_plan[lo] + frac * q_plan[lo + 1]
        dev = np.abs(q - linear)
        worst = np.unravel_index(int(np.argmax(dev)), dev.shape)
        deviation, joint, when = float(dev[worst]), plan.joint_names[worst[1]], times[worst[0]]
    else:
        deviation, joint, when = 0.0, plan.joint_names[0] if plan.joint_names else "", 0.0
    return Stream(
        rate_hz=rate,
        times=times,
        q=q,
        qd=qd,
        qdd=qdd,
        joint_names=plan.joint_names,
        waypoint_times=t_way,
        waypoint_index=index,
        limits=limits,
        jerk_derived=derived,
        plan_duration_s=float(plan.times[-1] - plan.times[0]),
        deviation_rad=deviation,
        deviation_joint=joint,
        deviation_time_s=float(when),
        scaled_waypoints=scaled,
        stopped_waypoints=stopped,
        seconds=time.perf_counter() - start,
    )
