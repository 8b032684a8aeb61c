"""`overlay.mp4`: the plan video with the tracked points and the estimated TCP axes drawn."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.perception.pipeline import PerceptionResult
from tcidm_core.video import Mp4Writer

AXIS_M = 0.05
AXIS_BGR = ((0, 0, 255), (0, 255, 0), (255, 0, 0))  # x red, y green, z blue
STATUS_BGR = {"reacquired": (255, 0, 255), "extrapolated": (0, 165, 255), "held": (128, 128, 128)}
"""Frames not measured draw the TCP axes in one colour: reacquired magenta, extrapolated
orange, held grey (and name it beside the frame number)."""


def write_overlay(
    path: Path, frames: np.ndarray, camera: PinholeCamera, result: PerceptionResult
) -> Path:
    """Draw every tool's tracks (yellow) and TCP axes on each frame; frames whose pose was not
    measured in one colour by status (`STATUS_BGR`)."""
    n, h, w = frames.shape[:3]
    writer = Mp4Writer(path, result.plan.fps)
    for t in range(n):
        img = cv2.cvtColor(frames[t], cv2.COLOR_RGB2BGR)
        label = f"frame {t}"
        for track in result.plan.tools:
            state = (track.status or ())[t] if track.status else "measured"
            if state != "measured":
                label += f"  {track.name}: {state}"
            for u, v in result.traces[track.name].tracks_uv[t]:
                cv2.circle(img, (int(round(u)), int(round(v))), 2, (0, 255, 255), -1)
            T = track.T_base_tcp[t]
            pts = np.vstack([T[:3, 3], T[:3, 3] + AXIS_M * T[:3, :3].T])
            uv, z = camera.project(pts)
            if np.all(z > 0):
                o = tuple(int(c) for c in np.round(uv[0]))
                for k in range(3):
                    colour = STATUS_BGR.get(state, AXIS_BGR[k])
                    cv2.line(img, o, tuple(int(c) for c in np.round(uv[k + 1])), colour, 2)
        cv2.putText(img, label, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        writer.write_bgr(img)
    writer.close()
    return path
