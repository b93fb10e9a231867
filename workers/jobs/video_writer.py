"""H.264 video writing (PyAV / libx264, yuv420p) for generated scenarios."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any

import av
import cv2
import numpy as np
import numpy.typing as npt


class VideoWriter:
    """Encode BGR frames to an H.264 MP4.

    Parameters
    ----------
    path : Path
        Output file (``.mp4``).
    width, height : int
        Frame size (even numbers).
    fps : float
        Frame rate.
    crf : int
        x264 constant rate factor (18 = visually lossless, 23 default, 28 low quality).
    preset : str
        x264 preset (``ultrafast`` … ``veryslow``).
    gop : int, optional
        Keyframe interval in frames (default: 2 s).
    """

    def __init__(
        self,
        path: Path,
        width: int,
        height: int,
        fps: float,
        crf: int = 23,
        preset: str = "veryfast",
        gop: int | None = None,
    ) -> None:
        if width % 2 or height % 2:
            raise ValueError(f"frame size must be even for yuv420p, got {width}x{height}")
        self.path = Path(path)
        self.width = int(width)
        self.height = int(height)
        self._container: Any = av.open(str(self.path), mode="w")
        rate = Fraction(fps).limit_denominator(1001)
        stream: Any = self._container.add_stream("libx264", rate=rate)
        stream.width = self.width
        stream.height = self.height
        stream.pix_fmt = "yuv420p"
        stream.time_base = 1 / rate
        g = int(gop if gop is not None else max(1, round(2 * fps)))
        stream.options = {"crf": str(int(crf)), "preset": preset, "g": str(g), "bf": "2"}
        stream.thread_type = "AUTO"
        self._stream = stream
        self._n = 0
        self._closed = False

    def write(self, bgr: npt.NDArray[np.uint8]) -> None:
        """Encode one BGR frame of the configured size."""
        if bgr.shape[:2] != (self.height, self.width):
            raise ValueError(
                f"frame is {bgr.shape[1]}x{bgr.shape[0]}, expected {self.width}x{self.height}"
            )
        i420 = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2YUV_I420), dtype=np.uint8)
        frame = av.VideoFrame.from_ndarray(i420, format="yuv420p")
        frame.pts = self._n
        self._n += 1
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    @property
    def frames_written(self) -> int:
        """Number of frames written so far."""
        return self._n

    def close(self) -> None:
        """Flush the encoder and close the file."""
        if self._closed:
            return
        self._closed = True
        for packet in self._stream.encode(None):
            self._container.mux(packet)
        self._container.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
