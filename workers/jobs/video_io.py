"""Fast video reading for the scanline engine (PyAV).

Only the planes the engine needs are touched: for every decoded frame the scanline pixels are
gathered from numpy views of the decoder's Y buffer (and, for the chroma cue, of its U and V
buffers at their own subsampled resolution), so no frame is ever converted to BGR. Decoding runs
with ``thread_type="AUTO"`` (frame + slice threads), which on H.264 reaches the speed of
``ffmpeg -f null``.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any

import av
import numpy as np
import numpy.typing as npt

from pipeline.errors import VideoError
from simt_api.streams import public_url

log = logging.getLogger(__name__)

#: pixel formats whose plane 0 is 8-bit luma that can be read directly
_LUMA8_FORMATS = {
    "yuv420p",
    "yuvj420p",
    "yuv422p",
    "yuvj422p",
    "yuv444p",
    "yuvj444p",
    "yuv440p",
    "yuvj440p",
    "yuv411p",
    "yuv410p",
    "nv12",
    "nv21",
    "nv16",
    "gray",
}

#: semi-planar formats: plane 1 interleaves U and V (byte offsets of U, V in a pair)
_CHROMA_SEMI = {"nv12": (0, 1), "nv21": (1, 0), "nv16": (0, 1)}

#: a stream that ends before this fraction of its announced frames is reported truncated
TRUNCATION_FRACTION = 0.9

_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


#: top-level ISO BMFF (MP4, MOV, 3GP) box types that may open a file
_BMFF_FIRST = {b"ftyp", b"moov", b"mdat", b"free", b"skip", b"wide", b"pnot", b"uuid"}


def mp4_problem(path: Path) -> str | None:
    """Why an MP4 / MOV file that FFmpeg cannot open is broken, from its top-level boxes.

    A camera or recorder that is stopped before it finishes writes the frames (``mdat``) but
    not the index (``moov``) that an MP4 keeps after them, and FFmpeg then only says "invalid
    data". This walks the box headers (8 or 16 bytes each) and names the cause.

    Returns
    -------
    str or None
        A sentence for the error message, or None when the file is not an ISO BMFF file or
        its boxes look complete.
    """
    has_moov = False
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            if fh.read(8)[4:8] not in _BMFF_FIRST:
                return None
            pos = 0
            while pos + 8 <= size:
                fh.seek(pos)
                head = fh.read(16)
                box_size, kind = int.from_bytes(head[:4], "big"), head[4:8]
                if box_size == 1:
                    if len(head) < 16:
                        break
                    box_size = int.from_bytes(head[8:16], "big")
                elif box_size == 0:
                    box_size = size - pos
                if box_size < 8:
                    return None  # not a box structure after all
                has_moov = has_moov or kind == b"moov"
                if pos + box_size > size:
                    hint = "" if has_moov else (
                        " (the recording was cut off before its index, the 'moov' box, was written)"
                    )
                    return (
                        f"the file is truncated: its '{kind.decode('latin-1')}' box needs "
                        f"{pos + box_size} bytes and the file has {size}{hint}"
                    )
                pos += box_size
    except OSError:
        return None
    if not has_moov:
        return (
            "the file has no index (no 'moov' box): the recording was stopped before it was "
            "finished, or the file is still being written"
        )
    return None


def is_stream(source: Path | str) -> bool:
    """Is ``source`` a stream (``rtsp://…``, ``tcp://…``, ``http://…``, ``-`` for stdin)?"""
    text = str(source)
    return text == "-" or bool(_URL.match(text))


def stream_name(source: Path | str) -> str:
    """``source`` fit for logs and outputs: a URL without its user and password."""
    text = str(source)
    return public_url(text) if is_stream(text) else text


class VideoReader:
    """Open a video file or stream and stream scanline samples of its luma plane.

    Parameters
    ----------
    path : Path or str
        Video file, or a stream: a URL (``rtsp://``, ``tcp://``, ``udp://``, ``http://``, …)
        or ``-`` for standard input (e.g. ``ffmpeg … -f mpegts - | simt process - …``).
    timeout_s : float
        A stream that sends nothing for this long (or cannot be opened within it) is an error.

    Attributes
    ----------
    stream : bool
        The source is a stream: no frame count is known, and its end is not checked against one.
    name : str
        The file name, or the URL without its credentials (for messages and outputs).
    fps : float
        Average frame rate (frames per second).
    width, height : int
        Frame size in pixels.
    expected_frames : int
        Number of frames announced by the container (0 when unknown).
    frames_read : int
        Frames decoded so far.

    Raises
    ------
    VideoError
        If the file is missing, cannot be opened or has no decodable video stream.
    """

    def __init__(self, path: Path | str, *, timeout_s: float = 10.0) -> None:
        self.stream = is_stream(path)
        self.path = Path(stream_name(path))  # a stream's without its credentials
        #: the name in messages: the file name, or the URL without credentials
        self.name = stream_name(path) if self.stream else self.path.name
        if self.stream:
            # a live source: no size to check, no frame count; give up on a silent one
            target = "pipe:0" if str(path) == "-" else str(path)
            self._secret = target
            options = {"rw_timeout": str(round(timeout_s * 1e6))}
            if target.startswith(("rtsp://", "rtsps://")):
                options["rtsp_transport"] = "tcp"
            # a camera or relay that is not up yet (refused, reset) is tried again until the
            # timeout: live sources come and go
            deadline = time.monotonic() + timeout_s
            while True:
                try:
                    self._container: Any = av.open(target, mode="r", options=options,
                                                   timeout=timeout_s)  # fmt: skip
                    break
                except (av.error.FFmpegError, OSError, ValueError) as exc:
                    if time.monotonic() + 0.5 < deadline:
                        time.sleep(0.5)
                        continue
                    raise VideoError(f"cannot open stream {self.name}: {self._public(exc)}") from exc
        else:
            self._secret = ""
            if not self.path.is_file():
                raise VideoError(f"video file not found: {self.path}")
            if self.path.stat().st_size == 0:
                raise VideoError(f"video file is empty: {self.path}")
            try:
                self._container = av.open(str(self.path), mode="r")
            except (av.error.FFmpegError, OSError, ValueError) as exc:
                why = mp4_problem(self.path)
                raise VideoError(f"cannot open video {self.name}: {why or exc}") from exc
        if not self._container.streams.video:
            self._container.close()
            raise VideoError(f"no video stream in {self.name}")
        st = self._container.streams.video[0]
        st.thread_type = "AUTO"
        self._stream = st
        cc = st.codec_context
        self.width = int(cc.width or st.width or 0)
        self.height = int(cc.height or st.height or 0)
        if self.width <= 0 or self.height <= 0:
            self._container.close()
            raise VideoError(f"video {self.name} has no frame size (corrupt header?)")
        rate = st.average_rate or st.guessed_rate or st.base_rate
        self.fps = float(rate) if rate else 0.0
        if not np.isfinite(self.fps) or self.fps <= 0:
            self.fps = 30.0
            log.warning("video %s has no frame rate; assuming 30 fps", self.name)
        n = int(st.frames or 0)
        if n <= 0:
            dur: float | None = None
            if st.duration is not None and st.time_base is not None:
                dur = float(st.duration * Fraction(st.time_base))
            elif self._container.duration:
                dur = float(self._container.duration) / 1e6
            n = round(dur * self.fps) if dur else 0
        self.expected_frames = max(n, 0)
        self.codec = str(cc.name)
        self.frames_read = 0
        #: a stream that broke off after some frames: the error (those frames are still used)
        self.stream_error: str | None = None

    def _public(self, exc: BaseException) -> str:
        """An error's text with the stream's URL (and so its credentials) replaced by its name."""
        text = str(exc)
        return text.replace(self._secret, self.name) if self._secret else text

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> VideoReader:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Release the demuxer and decoder."""
        try:
            self._container.close()
        except Exception:  # pragma: no cover - closing twice or after an error
            pass

    # -- decoding ----------------------------------------------------------------------------
    def _frames(self) -> Iterator[Any]:
        try:
            yield from self._container.decode(self._stream)
        except av.error.FFmpegError as exc:
            if self.stream and self.frames_read > 0:
                # a live source that breaks off (network, camera restart): what came is kept
                self.stream_error = self._public(exc)
                log.warning("stream %s broke off after frame %d: %s", self.name,
                            self.frames_read, self.stream_error)  # fmt: skip
                return
            if self.frames_read == 0:
                raise VideoError(f"cannot decode video {self.name}: {self._public(exc)}") from exc
            raise VideoError(
                f"video {self.name} is truncated or corrupt after frame "
                f"{self.frames_read}: {self._public(exc)}"
            ) from exc

    def _check_end(self) -> None:
        if self.frames_read == 0:
            raise VideoError(f"video {self.name} contains no decodable frames")
        exp = self.expected_frames
        if exp > 10 and self.frames_read < TRUNCATION_FRACTION * exp:
            raise VideoError(
                f"video {self.name} is truncated: decoded {self.frames_read} of "
                f"{exp} announced frames"
            )

    def iter_samples(
        self, uv: npt.NDArray[np.integer[Any]], prefetch: int = 0, chroma: bool = False
    ) -> Iterator[npt.NDArray[np.uint8]]:
        """Decode every frame once and yield the luma values at the given pixels.

        Parameters
        ----------
        uv : ndarray of int, shape (P, 2)
            ``(u, v)`` pixel coordinates (all scanlines concatenated).
        prefetch : int
            When positive, decoding runs in a background thread up to this many frames
            ahead of the consumer, so the decoder keeps going while the consumer analyses
            a time window (only the samples are queued: ``prefetch * P`` bytes).
        chroma : bool
            Also yield each pixel's colourfulness ``|U - 128| + |V - 128|`` (capped at 255),
            read from the chroma planes at their subsampled resolution: a blue or red car can
            have the luma of the pavement, never its chroma. Grey video gives zeros.

        Yields
        ------
        ndarray of uint8, shape (P,) or (2P,) with ``chroma``
            Luma of the pixels in frame order, followed by their chroma when asked. The array
            is freshly allocated per frame.

        Raises
        ------
        VideoError
            Decoding error, no frame at all, or fewer frames than announced (truncated).
        """
        if prefetch > 0:
            from jobs.background import background_iter

            yield from background_iter(
                self.iter_samples(uv, chroma=chroma), prefetch, "simt-decode"
            )
            return
        uv = np.asarray(uv, dtype=np.int64)
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise ValueError("uv must have shape (P, 2)")
        if uv.size and (
            uv[:, 0].min() < 0
            or uv[:, 1].min() < 0
            or uv[:, 0].max() >= self.width
            or uv[:, 1].max() >= self.height
        ):
            raise VideoError(f"scanline pixels fall outside the {self.width}x{self.height} frame")
        u = uv[:, 0]
        v = uv[:, 1]
        flat: npt.NDArray[np.int64] | None = None
        line = -1
        sampler: _ChromaSampler | None = None
        n = int(u.shape[0])
        for frame in self._frames():
            fmt = frame.format.name
            if fmt not in _LUMA8_FORMATS:
                frame = frame.reformat(format="yuv420p" if chroma else "gray")
                fmt = frame.format.name
            plane = frame.planes[0]
            if plane.line_size != line:
                line = int(plane.line_size)
                flat = v * line + u
            buf = np.frombuffer(plane, dtype=np.uint8)
            assert flat is not None
            self.frames_read += 1
            if not chroma:
                yield buf[flat]
                continue
            out = np.zeros(2 * n, dtype=np.uint8)
            out[:n] = buf[flat]
            if fmt != "gray":
                if sampler is None or not sampler.fits(frame):
                    sampler = _ChromaSampler(frame, u, v)
                sampler.sample(frame, out[n:])
            yield out
        self._check_end()

    def iter_luma(self) -> Iterator[npt.NDArray[np.uint8]]:
        """Yield each frame's luma plane as a read-only view (valid until the next frame).

        Yields
        ------
        ndarray of uint8, shape (height, width)
        """
        for frame in self._frames():
            if frame.format.name not in _LUMA8_FORMATS:
                frame = frame.reformat(format="gray")
            plane = frame.planes[0]
            buf = np.frombuffer(plane, dtype=np.uint8)
            arr = buf[: plane.line_size * frame.height].reshape(frame.height, plane.line_size)
            self.frames_read += 1
            yield arr[:, : frame.width]
        self._check_end()


class _ChromaSampler:
    """Gather ``|U - 128| + |V - 128|`` at full-frame pixels from a frame's chroma planes."""

    def __init__(
        self, frame: Any, u: npt.NDArray[np.integer[Any]], v: npt.NDArray[np.integer[Any]]
    ) -> None:
        self.fmt = str(frame.format.name)
        planes = frame.planes
        w, h = int(frame.width), int(frame.height)
        self.lines = tuple(int(p.line_size) for p in planes[1:])
        p1 = planes[1]
        # the chroma planes' own resolution gives the subsampling (4:2:0, 4:2:2, 4:4:4, ...)
        cu = (u * int(p1.width)) // w
        cv = (v * int(p1.height)) // h
        if self.fmt in _CHROMA_SEMI:
            iu, iv = _CHROMA_SEMI[self.fmt]
            base = cv * self.lines[0] + 2 * cu
            self.idx = (base + iu, base + iv)
            self.semi = True
        else:
            self.idx = (cv * self.lines[0] + cu, cv * self.lines[1] + cu)
            self.semi = False

    def fits(self, frame: Any) -> bool:
        return str(frame.format.name) == self.fmt and self.lines == tuple(
            int(p.line_size) for p in frame.planes[1:]
        )

    def sample(self, frame: Any, out: npt.NDArray[np.uint8]) -> None:
        planes = frame.planes
        if self.semi:
            b = np.frombuffer(planes[1], dtype=np.uint8)
            cu, cv = b[self.idx[0]], b[self.idx[1]]
        else:
            cu = np.frombuffer(planes[1], dtype=np.uint8)[self.idx[0]]
            cv = np.frombuffer(planes[2], dtype=np.uint8)[self.idx[1]]
        s = np.abs(cu.astype(np.int16) - 128) + np.abs(cv.astype(np.int16) - 128)
        np.minimum(s, 255, out=s)
        out[:] = s


def probe(path: Path | str) -> dict[str, Any]:
    """Basic facts about a video without decoding it.

    Returns
    -------
    dict
        ``{"width", "height", "fps", "expected_frames", "codec"}``.
    """
    with VideoReader(path) as r:
        return {
            "width": r.width,
            "height": r.height,
            "fps": r.fps,
            "expected_frames": r.expected_frames,
            "codec": r.codec,
        }
