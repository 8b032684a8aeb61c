"""`JointPlan`: what an embodiment plugin emits for a `ToolPlan` (docs/design.md §3, `joint_plan.npz`).

`q` (N x nq, radians or metres) are the arm joint positions, `ctrl` (N x nu) the actuator commands
(arm position targets and effector commands), and per waypoint the IK residuals and a reachable flag.
`times` (s) are when each waypoint is to be reached: the ToolPlan's times, stretched where the
joint path needed more time to stay within its velocity and acceleration limits
(`tcidm_core/ik/retime.py`); `tool_plan_times` (s) keeps the ToolPlan's time of each waypoint.
"""

from __future__ import annotations

import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tcidm_core.errors import JointMismatchError, MissingFileError, PlanFormatError, ShapeError
from tcidm_core.validate import as_array, check_times

_KEYS = (
    "times",
    "q",
    "joint_names",
    "ctrl",
    "actuator_names",
    "ik_pos_err_m",
    "ik_rot_err_rad",
    "reachable",
)
_OPTIONAL_KEYS = ("tool_plan_times",)


@dataclass(frozen=True)
class JointPlan:
    times: np.ndarray
    q: np.ndarray
    joint_names: tuple[str, ...]
    ctrl: np.ndarray
    actuator_names: tuple[str, ...]
    ik_pos_err_m: np.ndarray
    ik_rot_err_rad: np.ndarray
    reachable: np.ndarray
    tool_plan_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The ToolPlan's time (s) of each waypoint before retiming; empty: the same as `times`."""

    def __post_init__(self) -> None:
        times = as_array(self.times, (None,), "times")
        check_times(times)
        n = times.shape[0]
        joint_names = _names(self.joint_names, "joint_names")
        actuator_names = _names(self.actuator_names, "actuator_names")
        q = as_array(self.q, (n, len(joint_names)), "q")
        ctrl = as_array(self.ctrl, (n, len(actuator_names)), "ctrl")
        pos = as_array(self.ik_pos_err_m, (n,), "ik_pos_err_m")
        rot = as_array(self.ik_rot_err_rad, (n,), "ik_rot_err_rad")
        reach = np.asarray(self.reachable)
        if reach.dtype.kind != "b" or reach.shape != (n,):
            raise ShapeError(f"reachable: expected {n} booleans, got {reach.dtype} {reach.shape}")
        if self.tool_plan_times is None or np.size(self.tool_plan_times) == 0:
            planned = times.copy()
        else:
            planned = as_array(self.tool_plan_times, (n,), "tool_plan_times")
            check_times(planned)
        for k, v in {
            "times": times,
            "q": q,
            "ctrl": ctrl,
            "ik_pos_err_m": pos,
            "ik_rot_err_rad": rot,
            "joint_names": joint_names,
            "actuator_names": actuator_names,
            "reachable": reach.astype(bool),
            "tool_plan_times": planned,
        }.items():
            object.__setattr__(self, k, v)

    @property
    def n_waypoints(self) -> int:
        return int(self.times.shape[0])

    @property
    def unreachable_waypoints(self) -> np.ndarray:
        """Indices of the waypoints whose IK residual exceeds the tolerance."""
        return np.flatnonzero(~self.reachable)

    def require_joints(self, joint_names: tuple[str, ...] | list[str]) -> None:
        """Raise `JointMismatchError` unless this plan's joints are exactly `joint_names`."""
        if tuple(joint_names) != self.joint_names:
            raise JointMismatchError(
                f"joint plan has {len(self.joint_names)} joints {list(self.joint_names)}, "
                f"the embodiment expects {len(joint_names)}: {list(joint_names)}"
            )

    def save(self, path: str | Path) -> Path:
        """Write `joint_plan.npz` (to `path`, or into it when it is a folder)."""
        path = Path(path)
        if path.is_dir():
            path = path / "joint_plan.npz"
        np.savez(
            path,
            times=self.times,
            q=self.q,
            joint_names=np.array(self.joint_names, dtype=str),
            ctrl=self.ctrl,
            actuator_names=np.array(self.actuator_names, dtype=str),
            ik_pos_err_m=self.ik_pos_err_m,
            ik_rot_err_rad=self.ik_rot_err_rad,
            reachable=self.reachable,
            tool_plan_times=self.tool_plan_times,
        )
        return path

    @classmethod
    def load(cls, path: str | Path) -> JointPlan:
        path = Path(path)
        if path.is_dir():
            path = path / "joint_plan.npz"
        if not path.is_file():
            raise MissingFileError(f"joint plan file not found: {path}")
        single = (
            f"{path}: a single .npy array, not an .npz joint plan; expected the arrays "
            f"{list(_KEYS)}"
        )
        try:
            npz = np.load(path, allow_pickle=False)
            if not isinstance(npz, np.lib.npyio.NpzFile):
                raise PlanFormatError(single)
            with npz:
                missing = [k for k in _KEYS if k not in npz.files]
                if missing:
                    raise PlanFormatError(f"{path}: missing arrays {missing}; expected {_KEYS}")
                data = {k: npz[k] for k in _KEYS + _OPTIONAL_KEYS if k in npz.files}
        except (zipfile.BadZipFile, ValueError, OSError, EOFError, zlib.error) as exc:
            raise PlanFormatError(
                f"{path}: not a readable .npz joint plan ({_reason(exc)})"
            ) from None
        except (NotImplementedError, RuntimeError) as exc:
            # zipfile's refusals of a member's flags: an unsupported compression or feature
            # (NotImplementedError), an encrypted member (RuntimeError).
            raise PlanFormatError(
                f"{path}: not a readable .npz joint plan (a zip feature numpy cannot read: "
                f"{_reason(exc)})"
            ) from None
        return cls(
            times=data["times"],
            q=data["q"],
            joint_names=_names(data["joint_names"], "joint_names"),
            ctrl=data["ctrl"],
            actuator_names=_names(data["actuator_names"], "actuator_names"),
            ik_pos_err_m=data["ik_pos_err_m"],
            ik_rot_err_rad=data["ik_rot_err_rad"],
            reachable=data["reachable"],
            tool_plan_times=data.get("tool_plan_times", np.zeros(0)),
        )


def _reason(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200] or type(exc).__name__


def _names(value: object, what: str) -> tuple[str, ...]:
    """Distinct non-empty names from a sequence or a 1-D string array, else a `ShapeError`."""
    if isinstance(value, np.ndarray):
        if value.ndim != 1 or (value.size and value.dtype.kind != "U"):
            raise ShapeError(
                f"{what}: expected a 1-D array of names (strings), got {value.dtype} {value.shape}"
            )
        items = value.tolist()
    elif isinstance(value, (tuple, list)):
        items = list(value)
    else:
        raise ShapeError(f"{what}: expected a sequence of names, got {type(value).__name__}")
    if not all(isinstance(v, str) and v for v in items) or len(set(items)) != len(items):
        raise ShapeError(f"{what}: expected distinct non-empty names, got {items[:8]!r}")
    return tuple(items)
