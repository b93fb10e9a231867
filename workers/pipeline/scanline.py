"""Piecewise scanlines: turning points → Bresenham pixels and arclength.

A scanline follows one lane or movement, its first point is where traffic enters. Row ``r`` of
an STmap is pixel ``r`` of :meth:`Scanline.pixels`; ``s_px`` is the distance in pixels from the
first point along the polyline (:meth:`Scanline.arclength`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from pipeline.errors import ScanlineError

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def bresenham(x0: int, y0: int, x1: int, y1: int) -> IntArray:
    """Pixels of the digital straight line between two integer points (all octants).

    Parameters
    ----------
    x0, y0, x1, y1 : int
        End points, both included.

    Returns
    -------
    ndarray of int64, shape (n, 2)
        ``(x, y)`` pixels from ``(x0, y0)`` to ``(x1, y1)``, 8-connected, ``n = max(|dx|, |dy|) + 1``.
    """
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    n = max(dx, dy) + 1
    out = np.empty((n, 2), dtype=np.int64)
    if dx >= dy:
        # x-major: the decision parameter p_k of the seed's algorithm, vectorised.
        k = np.arange(n, dtype=np.int64)
        # y offset = floor((2*k*dy + dx) / (2*dx)) reproduces the integer Bresenham choice.
        yoff = (2 * k * dy + dx) // (2 * dx) if dx > 0 else np.zeros(n, dtype=np.int64)
        out[:, 0] = x0 + sx * k
        out[:, 1] = y0 + sy * yoff
    else:
        k = np.arange(n, dtype=np.int64)
        xoff = (2 * k * dx + dy) // (2 * dy)
        out[:, 0] = x0 + sx * xoff
        out[:, 1] = y0 + sy * k
    return out


@dataclass(frozen=True)
class Scanline:
    """One piecewise-linear scanline.

    Attributes
    ----------
    id : str
        Unique name (used for file names and CSV rows).
    points : ndarray of float64, shape (N, 2)
        Turning points ``(u, v)`` in full-frame pixels, first point where traffic enters.
    movement : str or None
        Optional description (``"southbound left"``).
    """

    id: str
    points: FloatArray
    movement: str | None = None

    def pixels(self) -> IntArray:
        """Bresenham pixels of every segment, joints not duplicated.

        Returns
        -------
        ndarray of int64, shape (L, 2)
            ``(u, v)`` integer pixel coordinates; row ``r`` of an STmap samples pixel ``r``.
        """
        return self._geometry[0]

    def arclength(self) -> FloatArray:
        """Distance in pixels from the first point along the polyline, per scanline pixel.

        Each pixel is projected onto its segment, so the distance is the true polyline length
        (not the 1/√2 staircase of the pixel chain). Non-decreasing, starts at 0.

        Returns
        -------
        ndarray of float64, shape (L,)
        """
        return self._geometry[1]

    @property
    def length(self) -> int:
        """Number of pixels ``L``."""
        return int(self.pixels().shape[0])

    @cached_property
    def _geometry(self) -> tuple[IntArray, FloatArray]:
        pts = np.asarray(self.points, dtype=np.float64)
        ipts = np.rint(pts).astype(np.int64)
        chunks: list[IntArray] = []
        svals: list[FloatArray] = []
        s0 = 0.0
        for i in range(len(ipts) - 1):
            seg = bresenham(
                int(ipts[i, 0]), int(ipts[i, 1]), int(ipts[i + 1, 0]), int(ipts[i + 1, 1])
            )
            a = pts[i]
            b = pts[i + 1]
            d = b - a
            seg_len = float(np.hypot(d[0], d[1]))
            proj = ((seg - a) @ d) / (seg_len if seg_len > 0 else 1.0)
            proj = np.clip(proj, 0.0, seg_len)
            if i > 0:
                seg = seg[1:]
                proj = proj[1:]
            chunks.append(seg)
            svals.append(s0 + proj)
            s0 += seg_len
        pix = np.concatenate(chunks, axis=0)
        s = np.maximum.accumulate(np.concatenate(svals))
        s = s - s[0]
        return pix, s


def _as_points(raw: Any, sid: str) -> FloatArray:
    try:
        pts = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ScanlineError(f"scanline {sid!r}: points must be a list of [u, v] numbers") from exc
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ScanlineError(f"scanline {sid!r}: points must be a list of [u, v] pairs")
    if not np.all(np.isfinite(pts)):
        raise ScanlineError(f"scanline {sid!r}: points must be finite numbers")
    return pts


def make_scanline(
    sid: str,
    points: Sequence[Sequence[float]] | FloatArray,
    movement: str | None = None,
    frame_size: tuple[int, int] | None = None,
) -> Scanline:
    """Validate and build one :class:`Scanline`.

    Parameters
    ----------
    sid : str
        Identifier, non-empty.
    points : array_like, shape (N, 2)
        Turning points ``(u, v)``.
    movement : str, optional
    frame_size : (w, h), optional
        When given, every point must lie inside ``[0, w-1] x [0, h-1]``.

    Raises
    ------
    ScanlineError
        Fewer than 2 points, a point outside the frame, or a zero-length segment.
    """
    if not isinstance(sid, str) or not sid.strip():
        raise ScanlineError("every scanline needs a non-empty string 'id'")
    pts = _as_points(points, sid)
    if pts.shape[0] < 2:
        raise ScanlineError(f"scanline {sid!r}: needs at least 2 points, got {pts.shape[0]}")
    if frame_size is not None:
        w, h = frame_size
        bad = (pts[:, 0] < 0) | (pts[:, 0] > w - 1) | (pts[:, 1] < 0) | (pts[:, 1] > h - 1)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ScanlineError(
                f"scanline {sid!r}: point {i} {pts[i].tolist()} is outside the {w}x{h} frame"
            )
    ipts = np.rint(pts).astype(np.int64)
    seg = np.abs(np.diff(ipts, axis=0)).max(axis=1)
    if np.any(seg == 0):
        i = int(np.argmax(seg == 0))
        raise ScanlineError(
            f"scanline {sid!r}: segment {i} from {pts[i].tolist()} to {pts[i + 1].tolist()} "
            "has zero length"
        )
    if movement is not None and not isinstance(movement, str):
        raise ScanlineError(f"scanline {sid!r}: 'movement' must be a string")
    pts.setflags(write=False)
    return Scanline(id=sid, points=pts, movement=movement)


def parse_scanlines(obj: Any, frame_size: tuple[int, int] | None = None) -> list[Scanline]:
    """Parse the SCANLINES.json content.

    Parameters
    ----------
    obj : dict
        ``{"scanlines": [{"id": ..., "points": [[u, v], ...], "movement": ...}, ...]}``.
    frame_size : (w, h), optional
        Frame size used to reject points outside the frame.

    Returns
    -------
    list of Scanline

    Raises
    ------
    ScanlineError
        On any structural problem, duplicated ids or invalid geometry.
    """
    if not isinstance(obj, Mapping) or "scanlines" not in obj:
        raise ScanlineError('scanlines JSON must be an object with a "scanlines" list')
    items = obj["scanlines"]
    if not isinstance(items, list) or not items:
        raise ScanlineError('"scanlines" must be a non-empty list')
    out: list[Scanline] = []
    seen: set[str] = set()
    for k, item in enumerate(items):
        if not isinstance(item, Mapping):
            raise ScanlineError(f"scanline #{k} must be an object with 'id' and 'points'")
        sid = item.get("id")
        if not isinstance(sid, str) or not sid.strip():
            raise ScanlineError(f"scanline #{k} needs a non-empty string 'id'")
        if sid in seen:
            raise ScanlineError(f"scanline id {sid!r} is used twice")
        if "/" in sid or "\\" in sid or sid in {".", ".."}:
            raise ScanlineError(f"scanline id {sid!r} must not contain path separators")
        seen.add(sid)
        if "points" not in item:
            raise ScanlineError(f"scanline {sid!r} has no 'points'")
        out.append(make_scanline(sid, item["points"], item.get("movement"), frame_size))
    return out


def scanlines_to_json(scanlines: Sequence[Scanline]) -> dict[str, Any]:
    """Inverse of :func:`parse_scanlines` (JSON-serialisable dict)."""
    res: list[dict[str, Any]] = []
    for sl in scanlines:
        d: dict[str, Any] = {"id": sl.id, "points": np.asarray(sl.points).tolist()}
        if sl.movement is not None:
            d["movement"] = sl.movement
        res.append(d)
    return {"scanlines": res}
