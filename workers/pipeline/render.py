"""Pictures of STmaps with the detected trajectories drawn over them (seed's Figure 10)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from pipeline.engine import EngineTrack

U8 = npt.NDArray[np.uint8]


def track_colour(k: int) -> tuple[int, int, int]:
    """A saturated BGR colour for track number ``k`` (golden-angle hues)."""
    hue = int((k * 137.508) % 180)
    hsv = np.array([[[hue, 230, 255]]], dtype=np.uint8)
    b, g, r = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0]
    return int(b), int(g), int(r)


def render_stmap(
    grey: U8,
    stride: int,
    tracks: Sequence[EngineTrack],
    thickness: int = 2,
) -> U8:
    """Draw front trajectories over an STmap.

    Parameters
    ----------
    grey : ndarray of uint8, shape (L, W)
        STmap picture: rows = scanline pixels (entry at the top), column ``j`` = frame
        ``j * stride``.
    stride : int
        Frames per picture column.
    tracks : sequence of EngineTrack
        Tracks of this scanline (their ``rows`` are STmap rows).
    thickness : int
        Line width in pixels.

    Returns
    -------
    ndarray of uint8, shape (L, W, 3)
        BGR picture.
    """
    img = np.asarray(cv2.cvtColor(np.ascontiguousarray(grey), cv2.COLOR_GRAY2BGR), dtype=np.uint8)
    if img.size == 0:
        return img
    scale = 1.0 / max(1, stride)
    for k, t in enumerate(tracks):
        col = track_colour(k)
        x = t.frames.astype(np.float64) * scale
        pts = np.stack([x, t.rows], axis=1)
        pts = np.rint(pts).astype(np.int32)
        # keep one point per picture column to bound the polyline size
        _, first = np.unique(pts[:, 0], return_index=True)
        sel = pts[np.sort(np.concatenate([first, [len(pts) - 1]]))]
        cv2.polylines(img, [sel.reshape(-1, 1, 2)], False, col, thickness, cv2.LINE_AA)
        cv2.circle(img, (int(sel[0, 0]), int(sel[0, 1])), thickness + 1, col, -1)
    return img
