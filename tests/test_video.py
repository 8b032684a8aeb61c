"""Videos tcidm writes are H.264 (browsers play them) and read back frame for frame."""

from __future__ import annotations

from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np
import pytest

from tcidm_core.errors import TcidmError
from tcidm_core.video import Mp4Writer


def test_frames_written_as_h264_read_back_with_their_colours(tmp_path: Path) -> None:
    path = tmp_path / "v.mp4"
    with Mp4Writer(path, fps=30) as writer:
        for k in range(12):
            frame = np.zeros((48, 65, 3), np.uint8)  # odd width: padded to 66
            frame[:, : 5 * k] = (0, 0, 255)  # BGR red
            writer.write_bgr(frame)
    meta = next(imageio_ffmpeg.read_frames(str(path)))
    assert meta["codec"].startswith("h264") and meta["fps"] == pytest.approx(30.0)
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    assert len(frames) == 12 and frames[0].shape == (48, 66, 3)
    assert frames[-1][24, 10, 2] > 240 and frames[-1][24, 60, 2] < 15


def test_frames_of_another_size_or_type_are_refused(tmp_path: Path) -> None:
    writer = Mp4Writer(tmp_path / "v.mp4", fps=10)
    writer.write_rgb(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(TcidmError, match=r"frame 1 is 10x8, the video 8x8"):
        writer.write_rgb(np.zeros((8, 10, 3), np.uint8))
    with pytest.raises(TcidmError, match=r"expected \(H, W, 3\) uint8"):
        writer.write_rgb(np.zeros((8, 8), np.float32))
    writer.close()
