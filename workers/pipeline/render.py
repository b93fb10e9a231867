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


def _polyline(
    frames: npt.NDArray[np.float64], rows: npt.NDArray[np.float64], scale: float
) -> npt.NDArray[np.int32]:
    """Picture points ``(column, row)`` of a front, one per picture column (and the last), so
    the polyline stays small however many frames a column holds."""
    pts = np.rint(np.stack([frames * scale, rows], axis=1)).astype(np.int32)
    _, first = np.unique(pts[:, 0], return_index=True)
    return pts[np.sort(np.concatenate([first, [len(pts) - 1]]))]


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
        sel = _polyline(t.frames.astype(np.float64), t.rows, scale)
        cv2.polylines(img, [sel.reshape(-1, 1, 2)], False, col, thickness, cv2.LINE_AA)
        cv2.circle(img, (int(sel[0, 0]), int(sel[0, 1])), thickness + 1, col, -1)
    return img


#: BGR colour of a truth event's marker by its outcome (``simt evaluate --pictures``)
OUTCOME_COLOURS: dict[str, tuple[int, int, int]] = {
    "matched": (80, 200, 60),
    "no_track": (230, 60, 230),
    "track_lacks_event": (0, 215, 255),
    "off_early": (255, 170, 40),
    "off_late": (40, 110, 255),
}
_OUTCOME_LABELS = {
    "matched": "matched",
    "no_track": "no track",
    "track_lacks_event": "track lacks it",
    "off_early": "> tol early",
    "off_late": "> tol late",
}
LEGEND_MIN_WIDTH = 640


def render_evaluation(
    picture: U8,
    stride: float,
    truth: Sequence[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]],
    events: Sequence[tuple[str, float, str]],
    title: str = "",
) -> U8:
    """Ground truth and the fate of its events over an STmap picture from ``simt process``.

    Parameters
    ----------
    picture : ndarray of uint8, shape (L, W, 3)
        BGR STmap picture (rows = scanline pixels, column ``j`` = frame ``j * stride``), with
        the detected trajectories already drawn in colour.
    stride : float
        Frames per picture column.
    truth : sequence of (frames, rows)
        Each truth vehicle's front: frames and fractional STmap rows; drawn white on black.
    events : sequence of (kind, frame, outcome)
        Truth events: ``kind`` "entry" (marked on the first row) or "exit" (last row), the
        frame it happened at, and its outcome (a key of :data:`OUTCOME_COLOURS`).
    title : str
        First line of the legend strip.

    Returns
    -------
    ndarray of uint8, shape (L + legend, max(W, LEGEND_MIN_WIDTH), 3)
        The picture (padded to the legend's width) with a legend strip below.
    """
    img = np.ascontiguousarray(picture, dtype=np.uint8).copy()
    h, w = img.shape[:2]
    scale = 1.0 / max(stride, 1e-9)
    for frames_all, rows_all in truth:
        ok = np.isfinite(frames_all) & np.isfinite(rows_all)
        frames, rows = frames_all[ok], rows_all[ok]
        if len(frames) == 0:
            continue
        sel = _polyline(frames, rows, scale).reshape(-1, 1, 2)
        cv2.polylines(img, [sel], False, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.polylines(img, [sel], False, (255, 255, 255), 1, cv2.LINE_AA)
    counts: dict[str, int] = dict.fromkeys(OUTCOME_COLOURS, 0)
    for kind, frame, outcome in events:
        if not np.isfinite(frame):
            continue
        colour = OUTCOME_COLOURS.get(outcome, (128, 128, 128))
        counts[outcome] = counts.get(outcome, 0) + 1
        x = round(frame * scale)
        y = 0 if kind == "entry" else h - 1
        r = 3 if outcome == "matched" else 5
        cv2.circle(img, (x, y), r + 1, (0, 0, 0), -1, cv2.LINE_AA)
        cv2.circle(img, (x, y), r, colour, -1, cv2.LINE_AA)
    width = max(w, LEGEND_MIN_WIDTH)
    strip = 44
    out = np.full((h + strip, width, 3), 32, dtype=np.uint8)
    out[:h, :w] = img
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(out, title or "truth fronts: white; detected: colours; events: entry at the "
                "top row, exit at the bottom row", (6, h + 16), font, 0.42, (235, 235, 235), 1,
                cv2.LINE_AA)  # fmt: skip
    x = 6
    for key, colour in OUTCOME_COLOURS.items():
        cv2.circle(out, (x + 5, h + 33), 5, colour, -1, cv2.LINE_AA)
        label = f"{_OUTCOME_LABELS[key]} {counts.get(key, 0)}"
        cv2.putText(out, label, (x + 14, h + 37), font, 0.42, (235, 235, 235), 1, cv2.LINE_AA)
        x += 22 + cv2.getTextSize(label, font, 0.42, 1)[0][0]
    return out
