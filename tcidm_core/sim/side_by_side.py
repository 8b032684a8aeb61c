"""Plan | execution videos side by side, frame by frame, like the paper's figures."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tcidm_core.errors import VideoError
from tcidm_core.video import Mp4Writer


def _frames(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    if not frames:
        raise VideoError(f"{path}: no frames could be read")
    return frames


def _label(frame: np.ndarray, text: str) -> np.ndarray:
    out = frame.copy()
    cv2.rectangle(out, (0, 0), (12 + 11 * len(text), 28), (0, 0, 0), -1)
    cv2.putText(out, text, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def side_by_side(
    plan_video: Path,
    execution_video: Path,
    out: Path,
    fps: float,
    labels: tuple[str, str] = ("plan (video)", "execution (MuJoCo)"),
) -> Path:
    """Write `out`: each plan frame (left) beside the execution frame of the same index (right,
    scaled to the plan's height); the shorter video holds its last frame."""
    left, right = _frames(Path(plan_video)), _frames(Path(execution_video))
    h = left[0].shape[0]
    scale = h / right[0].shape[0]
    w_right = int(round(right[0].shape[1] * scale))
    with Mp4Writer(out, fps) as writer:
        for k in range(max(len(left), len(right))):
            a = _label(left[min(k, len(left) - 1)], labels[0])
            b = cv2.resize(
                right[min(k, len(right) - 1)], (w_right, h), interpolation=cv2.INTER_AREA
            )
            writer.write_bgr(np.hstack([a, _label(b, labels[1])]))
    return Path(out)
