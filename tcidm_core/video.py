"""MP4 files that browsers play: H.264 (yuv420p) through the ffmpeg that imageio-ffmpeg ships.

OpenCV's `VideoWriter` on a pip wheel writes MPEG-4 part 2 (`mp4v`), which browsers do not play;
every result video (`overlay.mp4`, `execution.mp4`, `side_by_side.mp4`, replays) goes through
`Mp4Writer` instead. The plan bundles written as a world model's stand-in (`tcidm render`, the
xylophone, hand-task and Meta-World bundles, all through `tcidm_core.bundle_writer`) are still
`mp4v`: their pixels are perception's input, and every measured figure so far was made on them.
Frames are 8-bit RGB or BGR (H, W, 3) of one size; an odd width or height is padded by one black
pixel (4:2:0 needs even sizes).
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from tcidm_core.errors import TcidmError

CRF = 18
"""x264 constant rate factor: 18 is visually lossless for rendered frames."""


class Mp4Writer:
    """`write_rgb` / `write_bgr` frames at `fps` (Hz) into the H.264 MP4 file `path`."""

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self.fps = float(fps)
        self.frames = 0
        self._size: tuple[int, int] | None = None  # (width, height) as written, even
        self._gen: Any = None
        if not self.fps > 0:
            raise TcidmError(f"video {self.path}: fps must be positive, got {fps}")
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def write_bgr(self, frame: np.ndarray) -> None:
        self.write_rgb(np.ascontiguousarray(np.asarray(frame)[..., ::-1]))

    def write_rgb(self, frame: np.ndarray) -> None:
        img = np.asarray(frame)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise TcidmError(
                f"video {self.path}: expected (H, W, 3) uint8 frames, got {img.shape} {img.dtype}"
            )
        h, w = img.shape[:2]
        if self._gen is None:
            self._open(w + w % 2, h + h % 2)
        assert self._size is not None
        if (w + w % 2, h + h % 2) != self._size:
            raise TcidmError(
                f"video {self.path}: frame {self.frames} is {w}x{h}, the video {self._size[0]}x"
                f"{self._size[1]}"
            )
        if (w, h) != self._size:
            img = np.pad(img, ((0, self._size[1] - h), (0, self._size[0] - w), (0, 0)))
        self._gen.send(np.ascontiguousarray(img).tobytes())
        self.frames += 1

    def _open(self, width: int, height: int) -> None:
        import imageio_ffmpeg

        self._size = (width, height)
        self._gen = imageio_ffmpeg.write_frames(
            str(self.path),
            (width, height),
            fps=self.fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=1,
            output_params=["-crf", str(CRF), "-preset", "veryfast", "-movflags", "+faststart"],
            ffmpeg_log_level="error",
        )
        self._gen.send(None)

    def close(self) -> None:
        if self._gen is not None:
            self._gen.close()
            self._gen = None

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
