"""`ToolPlan`: the embodiment-agnostic output of perception (docs/design.md §1, §3).

For each tool seen in the plan video: a timed TCP trajectory `T_base_tcp` (N x 4 x 4, metres, base
frame), per-frame validity and rigid-fit residual (metres), how each frame's pose was obtained
(`status`), and an effector state.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tcidm_core.effector import EffectorState, NoEffector, effector_from_json
from tcidm_core.errors import MissingFileError, PlanFormatError, ShapeError, UnknownToolError
from tcidm_core.validate import as_array, check_poses, check_times, finite_number

FRAME_STATUSES = ("measured", "reacquired", "extrapolated", "held")
"""How a frame's pose was obtained: `measured` from this frame's image (and depth);
`reacquired` measured again after frames that were not, by a search from the model;
`extrapolated` predicted by the motion model while the tool was not seen; `held` the last pose
kept. `valid` is True exactly for `measured` and `reacquired` frames."""
MEASURED_STATUSES = ("measured", "reacquired")


@dataclass(frozen=True)
class ToolTrack:
    """One tool's trajectory. Arrays have N frames, matching the plan's `times`."""

    name: str
    T_base_tcp: np.ndarray
    valid: np.ndarray
    residual_m: np.ndarray
    effector: EffectorState = field(default_factory=NoEffector)
    status: tuple[str, ...] | None = None
    """Per frame, one of `FRAME_STATUSES` (None: `measured` where valid, else `held`)."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise PlanFormatError(f"tool name must be a non-empty string, got {self.name!r}")
        T = as_array(self.T_base_tcp, (None, 4, 4), f"tool {self.name!r} T_base_tcp")
        check_poses(T, f"tool {self.name!r} T_base_tcp")
        n = T.shape[0]
        valid = _booleans(self.valid)
        if valid is None or valid.shape != (n,):
            got = repr(self.valid)[:60] if valid is None else f"shape {valid.shape}"
            raise ShapeError(f"tool {self.name!r} valid: expected {n} booleans, got {got}")
        residual = as_array(self.residual_m, (n,), f"tool {self.name!r} residual_m")
        self.effector.check_length(n, self.name)
        valid = valid.astype(bool)
        if self.status is None:
            status = tuple("measured" if v else "held" for v in valid)
        else:
            status = tuple(self.status)
            bad = sorted({s for s in status if s not in FRAME_STATUSES}, key=str)
            if len(status) != n or bad:
                raise PlanFormatError(
                    f"tool {self.name!r} status: expected {n} of {list(FRAME_STATUSES)}, got "
                    f"{len(status)} values" + (f" with {bad}" if bad else "")
                )
            if any((s in MEASURED_STATUSES) != v for s, v in zip(status, valid)):
                raise PlanFormatError(
                    f"tool {self.name!r}: valid must be true exactly where status is one of "
                    f"{list(MEASURED_STATUSES)}"
                )
        object.__setattr__(self, "status", status)
        object.__setattr__(self, "T_base_tcp", T)
        object.__setattr__(self, "valid", valid)
        object.__setattr__(self, "residual_m", residual)


@dataclass(frozen=True)
class ToolPlan:
    """Timed trajectories of one or more named tools. `times` in seconds, strictly increasing."""

    fps: float
    times: np.ndarray
    tools: tuple[ToolTrack, ...]

    def __post_init__(self) -> None:
        times = as_array(self.times, (None,), "times")
        check_times(times)
        if not (finite_number(self.fps) and self.fps > 0):
            raise PlanFormatError(f"fps must be a positive finite number, got {self.fps!r}")
        tools = tuple(self.tools)
        if not tools:
            raise PlanFormatError("a ToolPlan needs at least one tool")
        names = [t.name for t in tools]
        if len(set(names)) != len(names):
            raise PlanFormatError(f"tool names must be unique, got {names}")
        for t in tools:
            if t.T_base_tcp.shape[0] != times.shape[0]:
                raise ShapeError(
                    f"tool {t.name!r}: {t.T_base_tcp.shape[0]} poses but {times.shape[0]} times"
                )
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "tools", tools)

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def tool_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tools)

    def tool(self, name: str) -> ToolTrack:
        for t in self.tools:
            if t.name == name:
                return t
        raise UnknownToolError(f"no tool {name!r} in this plan; tools are {list(self.tool_names)}")

    @classmethod
    def single(
        cls,
        name: str,
        times: np.ndarray,
        T_base_tcp: np.ndarray,
        effector: EffectorState | None = None,
        fps: float | None = None,
    ) -> ToolPlan:
        """A plan of one tool with every frame valid and zero residual."""
        times = np.asarray(times, dtype=np.float64)
        n = times.shape[0]
        if fps is None:
            fps = float(1.0 / np.median(np.diff(times))) if n > 1 else 30.0
        track = ToolTrack(
            name=name,
            T_base_tcp=T_base_tcp,
            valid=np.ones(n, dtype=bool),
            residual_m=np.zeros(n),
            effector=effector or NoEffector(),
        )
        return cls(fps=fps, times=times, tools=(track,))

    # ---------------------------------------------------------------- file I/O (docs/design.md §3)
    def to_json(self) -> dict[str, Any]:
        return {
            "fps": float(self.fps),
            "times": self.times.tolist(),
            "tools": [
                {
                    "name": t.name,
                    "T_base_tcp": t.T_base_tcp.tolist(),
                    "valid": t.valid.tolist(),
                    "residual_m": t.residual_m.tolist(),
                    "status": list(t.status or ()),
                    "effector": t.effector.to_json(),
                }
                for t in self.tools
            ],
        }

    def save(self, path: str | Path) -> Path:
        """Write `tool_plan.json` (to `path` itself, or into it when it is a folder)."""
        path = Path(path)
        if path.is_dir():
            path = path / "tool_plan.json"
        path.write_text(json.dumps(self.to_json()))
        return path

    @classmethod
    def from_json(cls, obj: Any) -> ToolPlan:
        if not isinstance(obj, dict):
            raise PlanFormatError("tool plan: expected a JSON object with 'fps', 'times', 'tools'")
        missing = [k for k in ("fps", "times", "tools") if k not in obj]
        if missing:
            raise PlanFormatError(f"tool plan: missing keys {missing}; expected fps, times, tools")
        if not isinstance(obj["tools"], list):
            raise PlanFormatError("tool plan: 'tools' must be a list of tool objects")
        tracks = []
        for i, t in enumerate(obj["tools"]):
            if not isinstance(t, dict):
                raise PlanFormatError(f"tool plan: tools[{i}] must be an object")
            need = [k for k in ("name", "T_base_tcp", "valid", "residual_m") if k not in t]
            if need:
                raise PlanFormatError(f"tool plan: tools[{i}] lacks keys {need}")
            name = t["name"]
            status = t.get("status")
            if status is not None and not (
                isinstance(status, list) and all(isinstance(v, str) for v in status)
            ):
                raise PlanFormatError(
                    f"tool plan: tools[{i}].status must be a list of {list(FRAME_STATUSES)}"
                )
            tracks.append(
                ToolTrack(
                    name=name,
                    T_base_tcp=t["T_base_tcp"],
                    valid=t["valid"],
                    residual_m=t["residual_m"],
                    effector=effector_from_json(t.get("effector", {"type": "none"}), name),
                    status=None if status is None else tuple(status),
                )
            )
        return cls(fps=obj["fps"], times=obj["times"], tools=tuple(tracks))

    @classmethod
    def load(cls, path: str | Path) -> ToolPlan:
        """Read `tool_plan.json` (a file, or a folder that holds one)."""
        path = Path(path)
        if path.is_dir():
            path = path / "tool_plan.json"
        if not path.is_file():
            raise MissingFileError(f"tool plan file not found: {path}")
        try:
            obj = json.loads(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise PlanFormatError(
                f"{path}: not UTF-8 text (byte {exc.start}); expected a JSON tool plan"
            ) from None
        except json.JSONDecodeError as exc:
            raise PlanFormatError(
                f"{path}: malformed JSON ({exc.msg} at line {exc.lineno})"
            ) from None
        except RecursionError:
            raise PlanFormatError(f"{path}: JSON nested too deeply; expected a tool plan") from None
        return cls.from_json(obj)


def _booleans(value: object) -> np.ndarray | None:
    """`value` as a bool array when it holds only booleans (or 0 / 1), else None."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError):  # a ragged nesting
        return None
    if arr.dtype.kind == "b":
        return arr
    if arr.dtype.kind in "iu" and np.isin(arr, (0, 1)).all():
        return arr.astype(bool)
    return None
