"""The IK interface shared by every backend, and the limit-safe trajectory solve around it.

A backend only solves raw joint positions and computes forward kinematics. `solve_trajectory`
wraps it: it enforces joint position and velocity limits on what the backend returned, then
recomputes the residuals from forward kinematics so that the reported errors and reachable flags
describe the joint trajectory actually emitted.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from tcidm_core import geometry
from tcidm_core.errors import ConfigError, IKError
from tcidm_core.validate import finite_number


@dataclass(frozen=True)
class IKSettings:
    """IK options (the `[ik]` table of an embodiment TOML). Costs are mink-scale."""

    backend: str = "mink"
    """A registered IK backend (`tcidm_register_ik_backends`), checked at `Registry.create`."""
    iterations: int = 3
    """QP iterations per waypoint."""
    start_iterations: int = 300
    """Iterations for the first waypoint when no measured q0 is given (no velocity limit)."""
    pos_tol_m: float = 1e-3
    rot_tol_rad: float = float(np.deg2rad(0.1))
    position_cost: float = 1.0
    orientation_cost: float = 1.0
    posture_cost: float = 1e-3
    lm_damping: float = 1.0
    damping: float = 1e-6
    solver: str = "daqp"

    @classmethod
    def from_dict(cls, table: dict[str, Any], where: str = "[ik]") -> IKSettings:
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {unknown}; valid keys are {sorted(known)}")
        values: dict[str, Any] = {}
        for key, value in table.items():
            default = getattr(cls, key)
            if isinstance(default, str):
                if not isinstance(value, str):
                    raise ConfigError(f"{where}.{key}: expected a string, got {value!r}")
            elif isinstance(default, int) and not isinstance(default, bool):
                if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 1000:
                    raise ConfigError(
                        f"{where}.{key}: expected a positive integer (at most 1000), got {value!r}"
                    )
            elif not finite_number(value) or value < 0:
                raise ConfigError(f"{where}.{key}: expected a finite number >= 0, got {value!r}")
            values[key] = value
        return cls(**values)


@dataclass(frozen=True)
class ArmLimits:
    """Joint limits in the order of `joint_names`: positions (rad or m), velocities (rad/s or
    m/s), and where declared accelerations (rad/s^2) and jerks (rad/s^3)."""

    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray | None = None
    jerk: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name in ("lower", "upper", "velocity", "acceleration", "jerk"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != (n,):
                raise IKError(f"ArmLimits.{name}: expected {n} values, got shape {arr.shape}")
            if name not in ("lower", "upper") and not np.all(np.isfinite(arr) & (arr > 0)):
                raise IKError(f"ArmLimits.{name}: every value must be > 0, got {arr.tolist()}")
            object.__setattr__(self, name, arr)
        if np.any(self.lower >= self.upper):
            raise IKError("ArmLimits: need lower < upper for every joint")


@dataclass(frozen=True)
class IKSolution:
    """Per-waypoint result; errors are the worst over the tool frames solved together."""

    q: np.ndarray
    pos_err_m: np.ndarray
    rot_err_rad: np.ndarray
    reachable: np.ndarray
    velocity_clamped: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


class IKBackend(Protocol):
    """What a backend provides. Frames are the backend's own names for the TCP frames."""

    joint_names: tuple[str, ...]

    def fk(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Poses (4x4, base frame) of every target frame at joint positions `q` (nq,)."""
        ...

    def solve_raw(
        self,
        targets: dict[str, np.ndarray],
        dt_s: np.ndarray,
        q_start: np.ndarray,
    ) -> np.ndarray:
        """Track `targets` (frame -> N x 4 x 4) from `q_start`; waypoint k is reached in `dt_s[k]`.

        Returns q (N x nq). `dt_s[0]` is 0 when `q_start` is free to move without a velocity limit.
        """
        ...


def active_frames(backend: str, kind: str, frames: tuple[str, ...], targets: dict) -> list[str]:
    """The backend's frames that have targets, in backend order; IKError for unknown ones."""
    unknown = sorted(set(targets) - set(frames))
    if unknown or not targets:
        raise IKError(f"{backend}: targets for unknown {kind}(s) {unknown}; valid: {list(frames)}")
    return [f for f in frames if f in targets]


def pose_errors(T_target: np.ndarray, T_actual: np.ndarray) -> tuple[float, float]:
    """Position error (m) and rotation angle error (rad) between two 4x4 poses."""
    dp, dr = geometry.pose_errors(T_target, T_actual)
    return float(dp), float(dr)


def enforce_limits(
    q: np.ndarray, times_s: np.ndarray, limits: ArmLimits, q_first: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Clip `q` into the position limits and cap each step at the velocity limit.

    Returns the safe trajectory and a per-waypoint flag of where a step had to be capped. With
    `q_first` given, waypoint 0 is pinned to it (the robot's measured state at the first frame).
    """
    q = np.clip(np.array(q, dtype=np.float64), limits.lower, limits.upper)
    clamped = np.zeros(q.shape[0], dtype=bool)
    if q_first is not None:
        q_first = np.clip(q_first, limits.lower, limits.upper)
        clamped[0] = bool(np.any(np.abs(q[0] - q_first) > 1e-9))
        q[0] = q_first
    for k in range(1, q.shape[0]):
        # 1e-9 relative margin so that float round-off never reads as a violation downstream.
        max_step = limits.velocity * (times_s[k] - times_s[k - 1]) * (1.0 - 1e-9)
        step = q[k] - q[k - 1]
        capped = np.clip(step, -max_step, max_step)
        if np.any(capped != step):
            clamped[k] = True
            q[k] = q[k - 1] + capped
    return q, clamped


def solve_trajectory(
    backend: IKBackend,
    targets: dict[str, np.ndarray],
    times_s: np.ndarray,
    limits: ArmLimits,
    settings: IKSettings,
    q0: np.ndarray | None = None,
    q_home: np.ndarray | None = None,
) -> IKSolution:
    """Solve IK for every waypoint and return a limit-safe joint trajectory with its residuals.

    `q0` is the measured joint state at `times_s[0]`: the trajectory starts there. Without it, the
    first waypoint is solved freely from `q_home` (the plan then starts at that solution).
    """
    if tuple(limits.joint_names) != tuple(backend.joint_names):
        raise IKError(
            f"limits are for joints {list(limits.joint_names)}, "
            f"the backend solves {list(backend.joint_names)}"
        )
    n = int(times_s.shape[0])
    for frame, T in targets.items():
        if T.shape != (n, 4, 4):
            raise IKError(f"target {frame!r}: expected ({n}, 4, 4) poses, got {T.shape}")
    dt = np.diff(times_s, prepend=times_s[0])
    if q0 is not None:
        q_start = np.asarray(q0, dtype=np.float64)
    elif q_home is not None:
        q_start = np.asarray(q_home, dtype=np.float64)
    else:
        q_start = 0.5 * (limits.lower + limits.upper)
    if q0 is not None:
        # Measured at q0 at times_s[0]: waypoint 0 is q0 and the backend tracks the rest from
        # there under its velocity limit (dt_s[0] == 0 would let it jump freely away from q0).
        q_raw = np.empty((n, q_start.shape[0]))
        q_raw[0] = q_start
        if n > 1:
            rest = {frame: T[1:] for frame, T in targets.items()}
            q_raw[1:] = backend.solve_raw(rest, dt[1:], q_start)
    else:
        q_raw = backend.solve_raw(targets, dt, q_start)
    q, clamped = enforce_limits(q_raw, times_s, limits, q_first=q0)
    pos = np.zeros(n)
    rot = np.zeros(n)
    for k in range(n):
        poses = backend.fk(q[k])
        for frame, T in targets.items():
            dp, dr = pose_errors(T[k], poses[frame])
            pos[k] = max(pos[k], dp)
            rot[k] = max(rot[k], dr)
    reachable = (pos <= settings.pos_tol_m) & (rot <= settings.rot_tol_rad)
    return IKSolution(
        q=q, pos_err_m=pos, rot_err_rad=rot, reachable=reachable, velocity_clamped=clamped
    )
