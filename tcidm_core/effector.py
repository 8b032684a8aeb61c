"""Abstract effector states, one per tool and frame (docs/design.md §1, §3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tcidm_core.errors import ConfigError, PlanFormatError, ShapeError
from tcidm_core.validate import as_array

HAND_KEYPOINTS = 21
"""Hand keypoints per frame, MediaPipe/OpenPose order (0 wrist, 1-4 thumb, ... 17-20 pinky)."""


@dataclass(frozen=True)
class NoEffector:
    """A rigid tool (mallet): no internal state."""

    type: Literal["none"] = "none"

    def check_length(self, n: int, tool: str) -> None:
        return None

    def to_json(self) -> dict[str, Any]:
        return {"type": "none"}


@dataclass(frozen=True)
class GripperState:
    """Parallel-gripper aperture per frame: `aperture` normalised (0 closed, 1 open), `aperture_m`."""

    aperture: np.ndarray
    aperture_m: np.ndarray
    type: Literal["gripper"] = "gripper"

    def __post_init__(self) -> None:
        a = as_array(self.aperture, (None,), "effector.aperture")
        a_m = as_array(self.aperture_m, (a.shape[0],), "effector.aperture_m")
        bad = np.flatnonzero((a < -1e-9) | (a > 1 + 1e-9))
        if bad.size:
            k = int(bad[0])
            raise ShapeError(
                f"effector.aperture: {a[k]:g} at frame {k}; a normalised aperture must lie in "
                "[0, 1] (0 closed, 1 open)"
            )
        bad = np.flatnonzero(a_m < 0)
        if bad.size:
            k = int(bad[0])
            raise ShapeError(
                f"effector.aperture_m: {a_m[k]:g} at frame {k}; an aperture in metres must be >= 0"
            )
        object.__setattr__(self, "aperture", a)
        object.__setattr__(self, "aperture_m", a_m)

    @classmethod
    def from_metres(cls, aperture_m: np.ndarray, stroke_m: float) -> GripperState:
        a_m = np.clip(np.asarray(aperture_m, dtype=np.float64), 0.0, stroke_m)
        return cls(aperture=a_m / stroke_m, aperture_m=a_m)

    def check_length(self, n: int, tool: str) -> None:
        if self.aperture.shape[0] != n:
            raise ShapeError(
                f"tool {tool!r}: effector has {self.aperture.shape[0]} frames, expected {n}"
            )

    def to_json(self) -> dict[str, Any]:
        return {
            "type": "gripper",
            "aperture": self.aperture.tolist(),
            "aperture_m": self.aperture_m.tolist(),
        }


@dataclass(frozen=True)
class HandState:
    """Human-hand keypoints per frame: (N, 21, 3) in the wrist frame, metres; `confidence`
    (N,) in [0, 1] per frame where perception says how sure it is (the detector's score; 0 where
    no hand was detected and the keypoints are bridged), None where it does not."""

    keypoints: np.ndarray
    handedness: Literal["left", "right"]
    confidence: np.ndarray | None = None
    type: Literal["hand"] = "hand"

    def __post_init__(self) -> None:
        kp = as_array(self.keypoints, (None, HAND_KEYPOINTS, 3), "effector.keypoints")
        if self.handedness not in ("left", "right"):
            raise ShapeError(
                f"effector.handedness: expected 'left' or 'right', got {self.handedness!r}"
            )
        object.__setattr__(self, "keypoints", kp)
        if self.confidence is not None:
            c = as_array(self.confidence, (kp.shape[0],), "effector.confidence")
            if np.any((c < 0.0) | (c > 1.0)):
                raise ShapeError(
                    f"effector.confidence: expected values in [0, 1], got {c.min():g}..{c.max():g}"
                )
            object.__setattr__(self, "confidence", c)

    def check_length(self, n: int, tool: str) -> None:
        if self.keypoints.shape[0] != n:
            raise ShapeError(
                f"tool {tool!r}: effector has {self.keypoints.shape[0]} frames, expected {n}"
            )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "type": "hand",
            "keypoints": self.keypoints.tolist(),
            "handedness": self.handedness,
        }
        if self.confidence is not None:
            out["confidence"] = self.confidence.tolist()
        return out


EffectorState = NoEffector | GripperState | HandState
EFFECTOR_TYPES = ("gripper", "hand", "none")


def effector_from_json(obj: Any, tool: str) -> EffectorState:
    """Parse a tool's `effector` object from `tool_plan.json`."""
    if not isinstance(obj, dict) or "type" not in obj:
        raise PlanFormatError(
            f"tool {tool!r}: 'effector' must be an object with a 'type' in {EFFECTOR_TYPES}"
        )
    kind = obj["type"]
    try:
        if kind == "none":
            return NoEffector()
        if kind == "gripper":
            return GripperState(aperture=obj["aperture"], aperture_m=obj["aperture_m"])
        if kind == "hand":
            return HandState(
                keypoints=obj["keypoints"],
                handedness=obj["handedness"],
                confidence=obj.get("confidence"),
            )
    except KeyError as exc:
        raise PlanFormatError(f"tool {tool!r}: effector of type {kind!r} lacks key {exc}") from None
    raise PlanFormatError(
        f"tool {tool!r}: unknown effector type {kind!r}; expected one of {EFFECTOR_TYPES}"
    )


def binary_grip(aperture: np.ndarray, close_below: float, open_above: float) -> np.ndarray:
    """Close (True) from the first frame below `close_below` until the first frame above
    `open_above` (normalised apertures): hysteresis, so that a noisy estimate near the object's
    width never drops a grasp. The command of any binary gripper plugin (`BinaryGripTable`)."""
    if not 0.0 <= close_below <= open_above <= 1.0:
        raise ConfigError(
            f"[effector]: need 0 <= close_below <= open_above <= 1, got close_below = "
            f"{close_below}, open_above = {open_above}"
        )
    closed = np.zeros(aperture.shape[0], dtype=bool)
    state = False
    for k, a in enumerate(aperture):
        state = a < close_below if not state else a <= open_above
        closed[k] = state
    return closed
