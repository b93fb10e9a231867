"""Spatial-temporal maps (STmaps): windowed stacking of scanline samples.

An STmap of a scanline with ``L`` pixels is an ``(L, T)`` grey image: row ``r`` is scanline
pixel ``r`` (0 = entry), column ``t`` is frame ``t``. All scanlines are sampled from the same
decoded frame, so one decode pass builds every STmap.

To keep memory bounded whatever the video length, frames are buffered in *time windows*: a
window has a core of ``core`` frames plus ``margin`` frames of context on both sides (overlap
with its neighbours). Each frame is pushed once; each core column is analysed exactly once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

U8 = npt.NDArray[np.uint8]


@dataclass(frozen=True)
class Window:
    """One time window of stacked samples.

    Attributes
    ----------
    start : int
        Global frame index of ``data[0]``.
    core_start, core_end : int
        Global frames ``[core_start, core_end)`` whose columns this window owns.
    data : ndarray of uint8, shape (n, P)
        Samples of frames ``[start, start + n)``, all scanlines concatenated (frame-major).
    first, last : bool
        Whether the window starts at frame 0 / ends at the last frame of the video.
    """

    start: int
    core_start: int
    core_end: int
    data: U8
    first: bool
    last: bool

    @property
    def stop(self) -> int:
        """Global frame index one past ``data[-1]``."""
        return self.start + int(self.data.shape[0])

    def stmap(self, offset: int, length: int) -> U8:
        """STmap of one scanline for the whole window.

        Parameters
        ----------
        offset, length : int
            Position of the scanline's pixels in the concatenated sample vector.

        Returns
        -------
        ndarray of uint8, shape (length, n)
            Contiguous copy, rows = scanline pixels, columns = frames ``start..stop-1``.
        """
        import cv2  # local: keeps this module importable without OpenCV

        block = np.ascontiguousarray(self.data[:, offset : offset + length])
        return np.asarray(cv2.transpose(block), dtype=np.uint8)


class WindowBuffer:
    """Stack per-frame sample vectors into overlapping time windows.

    Parameters
    ----------
    n_pixels : int
        ``P``, length of each sample vector.
    core : int
        Core frames per window.
    margin : int
        Context frames before and after the core.
    """

    def __init__(self, n_pixels: int, core: int, margin: int) -> None:
        if core < 1 or margin < 0:
            raise ValueError("core must be >= 1 and margin >= 0")
        core = max(core, 2 * margin, 1)
        self.n_pixels = int(n_pixels)
        self.core = int(core)
        self.margin = int(margin)
        self._buf = np.zeros((self.core + 2 * self.margin, self.n_pixels), dtype=np.uint8)
        self._f0 = 0  # global frame of _buf[0]
        self._n = 0  # frames stored
        self._c = 0  # next core start
        self._shift: tuple[int, int] | None = None  # deferred (from, count) after a window
        self.frames = 0

    @property
    def nbytes(self) -> int:
        """Bytes held by the buffer (constant)."""
        return int(self._buf.nbytes)

    def push(self, samples: U8) -> Window | None:
        """Append one frame; return a window when its core plus margin is complete.

        Parameters
        ----------
        samples : ndarray of uint8, shape (P,)

        Notes
        -----
        A returned window's ``data`` is a view of the buffer: it is valid until the next call.
        """
        self._apply_shift()
        self._buf[self._n] = samples
        self._n += 1
        self.frames += 1
        if self._f0 + self._n == self._c + self.core + self.margin:
            return self._emit(last=False)
        return None

    def push_block(self, block: U8) -> list[Window]:
        """Append several frames, shape (n, P); return (copies of) the windows completed."""
        out: list[Window] = []
        for row in block:
            w = self.push(row)
            if w is not None:
                out.append(
                    Window(w.start, w.core_start, w.core_end, w.data.copy(), w.first, w.last)
                )
        return out

    def _apply_shift(self) -> None:
        if self._shift is not None:
            k, n_keep = self._shift
            self._buf[:n_keep] = self._buf[k : k + n_keep]
            self._shift = None

    def finish(self) -> Window | None:
        """Return the final (possibly shorter) window after the last frame."""
        self._apply_shift()
        if self._f0 + self._n <= self._c:
            return None
        return self._emit(last=True)

    def _emit(self, last: bool) -> Window:
        stop = self._f0 + self._n
        core_end = stop if last else self._c + self.core
        win = Window(
            start=self._f0,
            core_start=self._c,
            core_end=core_end,
            data=self._buf[: self._n],
            first=self._c == 0,
            last=last,
        )
        if not last:
            keep_from = core_end - self.margin
            k = keep_from - self._f0
            n_keep = self._n - k
            self._shift = (k, n_keep)  # done at the next push: `win.data` stays valid until then
            self._f0 = keep_from
            self._n = n_keep
            self._c = core_end
        else:
            self._c = core_end
        return win


class PictureAccumulator:
    """Time-subsampled copy of a whole STmap for pictures, with bounded width.

    Columns are kept every ``stride`` frames; when ``max_cols`` is reached every second
    column is dropped and the stride doubles, so memory is ``L * max_cols`` bytes at most.

    The buffer starts ``expected_cols`` wide and doubles when it fills (up to ``max_cols``):
    a short clip does not pay for a buffer sized for the longest one (on a virtual machine the
    first write to each page of a 10 MB buffer costs tens of milliseconds per scanline).
    When ``expected_cols`` frames would not fit in ``max_cols`` columns, the accumulator starts
    at the stride the whole clip ends with (the smallest power of two that fits it), and the
    buffer is only as wide as that needs: the picture is the same column for column, but a
    20-minute clip no longer holds ``max_cols`` columns at stride 1 that are halved later
    (its peak memory over a 2-minute clip's fell from 1.20x to 1.11x; bench/README.md).

    Parameters
    ----------
    length : int
        Rows ``L``.
    max_cols : int
        Width cap.
    expected_cols : int, optional
        Frames the clip is expected to have (its frame count, when known): sets the initial
        stride and width; default 1024. A wrong estimate costs at most a coarser picture
        (too many frames announced) or a regrown buffer (too few).
    """

    def __init__(self, length: int, max_cols: int, expected_cols: int | None = None) -> None:
        self.length = int(length)
        self.max_cols = int(max(2, max_cols))
        cap = 1024 if not expected_cols or expected_cols < 1 else int(expected_cols)
        self.stride = 1
        while -(-cap // self.stride) > self.max_cols:
            self.stride *= 2
        cols = -(-cap // self.stride)
        self._img = np.zeros((self.length, min(self.max_cols, max(2, cols))), dtype=np.uint8)
        self._n = 0
        self.frames = 0

    def _reserve(self, cols: int) -> None:
        """Make room for ``cols`` columns (``cols <= max_cols``)."""
        cap = self._img.shape[1]
        if cols <= cap:
            return
        grown = np.empty((self.length, min(self.max_cols, max(cols, 2 * cap))), dtype=np.uint8)
        grown[:, : self._n] = self._img[:, : self._n]
        self._img = grown

    def add(self, cols: U8, frame0: int) -> None:
        """Add core columns.

        Parameters
        ----------
        cols : ndarray of uint8, shape (L, n)
            STmap columns of frames ``frame0 .. frame0 + n - 1``.
        frame0 : int
            Global frame of the first column.
        """
        n = int(cols.shape[1])
        self.frames = max(self.frames, frame0 + n)
        j = 0
        while j < n:
            j += (-(frame0 + j)) % self.stride
            if j >= n:
                break
            if self._n == self.max_cols:
                half = (self._n + 1) // 2
                self._img[:, :half] = self._img[:, 0 : self._n : 2]
                self._n = half
                self.stride *= 2
                continue
            k = min(len(range(j, n, self.stride)), self.max_cols - self._n)
            self._reserve(self._n + k)
            stop = j + (k - 1) * self.stride + 1
            self._img[:, self._n : self._n + k] = cols[:, j : stop : self.stride]
            self._n += k
            j = stop

    def image(self) -> U8:
        """The accumulated picture, shape (L, W), column ``j`` = frame ``j * stride``."""
        return self._img[:, : self._n]
