"""Vehicle strand detection on a preprocessed STmap.

Three features are fused (the seed's edge, colour and motion features):

* colour: Algorithm 3 — pixels outside the row background band ``[T1, T2]``;
* motion: equation (2) — time differencing with ``Δt`` and ``thrld``;
* edges: Canny, used to fill cracks next to colour/motion evidence.

The fused mask is cleaned morphologically, then crossing vehicles (short blobs that do not
progress along the scanline) are removed. :func:`column_runs` turns a mask into per-column
runs of foreground, the detections of :mod:`pipeline.trajectory`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import cv2
import numpy as np
import numpy.typing as npt

U8 = npt.NDArray[np.uint8]
B = npt.NDArray[np.bool_]
I64 = npt.NDArray[np.int64]
I32 = npt.NDArray[np.int32]


def background_mask(g: U8, t1: I64, t2: I64) -> B:
    """Algorithm 3 applied: ``True`` where ``t1[r] <= g[r, t] <= t2[r]`` (pavement).

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    t1, t2 : ndarray of int, shape (L,)

    Returns
    -------
    ndarray of bool, shape (L, T)
    """
    # compared as uint8 (no widened copy of the STmap): a band off 0..255 is clipped, an
    # empty one becomes 1..0, which no pixel is in
    empty = (t1 > 255) | (t2 < 0) | (t1 > t2)
    lo = np.where(empty, 1, np.clip(t1, 0, 255)).astype(np.uint8)
    hi = np.where(empty, 0, np.clip(t2, 0, 255)).astype(np.uint8)
    return np.asarray((g >= lo[:, None]) & (g <= hi[:, None]))


def time_difference(g: U8, dt: int = 2, thrld: int = 10) -> B:
    """Equation (2): ``|G(t) - G(t-Δt)| >= thrld`` and ``|G(t) - G(t+Δt)| >= thrld``.

    Columns closer than ``dt`` to either end are 0.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)

    Returns
    -------
    ndarray of bool, shape (L, T)
    """
    out = np.zeros(g.shape, dtype=bool)
    n = g.shape[1]
    if n <= 2 * dt:
        return out
    # cv2.absdiff on uint8 is the exact |difference| (no widened copies of the STmap)
    c = g[:, dt : n - dt]
    a: Any = cv2.absdiff(c, g[:, : n - 2 * dt])
    b: Any = cv2.absdiff(c, g[:, 2 * dt :])
    out[:, dt : n - dt] = (np.asarray(a) >= thrld) & (np.asarray(b) >= thrld)
    return out


#: How far (pixels along the scanline) a front measured on the fused mask lies ahead of the
#: vehicle's leading image edge: :func:`fuse` joins Canny edges dilated by a row within two
#: rows of the colour/motion seed, and an edge pixel lies on the road side of the boundary
#: as often as not. Measured on generated scenes against the truth's rendered leading edge
#: (bench/README.md §6): +2.0 px for standing fronts, +2.8 to +3.6 px for moving ones. The
#: georeferencing takes it off (:class:`pipeline.silhouette.FrontModel`, ``lead_px``).
FRONT_LEAD_PX = 2.5


def label_components(mask: U8) -> tuple[int, I32, I32]:
    """8-connected components of a mask: count (background included), the label image and
    the per-label stats of :func:`cv2.connectedComponentsWithStats`, typed for indexing
    (OpenCV's stubs give both as ``Mat``; no copy is made)."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    return int(n), cast("I32", lab), cast("I32", stats)


def fuse(
    colour: B,
    motion: B,
    edges: U8,
    close_rows: int,
    min_rows: int = 5,
) -> U8:
    """Fuse colour, motion and edge features into a strand mask.

    Parameters
    ----------
    colour, motion : ndarray of bool, shape (L, T)
        Foreground by background model and by time differencing.
    edges : ndarray of uint8, shape (L, T)
        Canny edges (0/255), not dilated: any dilation along time would shift the front
        of a moving strand by its speed.
    close_rows : int
        Height of the vertical closing that joins the parts of one vehicle.
    min_rows : int
        Foreground thinner than this along the scanline is removed (vertical opening).

    Returns
    -------
    ndarray of uint8, shape (L, T)
        0/255 mask.
    """
    seed: Any = ((colour | motion).astype(np.uint8)) * 255
    seed = cv2.medianBlur(seed, 3)
    # only along the scanline (rows): a dilation along time would move fronts forward
    near: Any = cv2.dilate(seed, np.ones((5, 1), np.uint8))
    e: Any = cv2.dilate(edges, np.ones((3, 1), np.uint8))
    m: Any = seed | (e & near)
    k = np.ones((max(1, close_rows), 3), np.uint8)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, k)
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    # thin horizontal lines are static structures (edges of markings, cracks), not vehicles
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((min_rows, 1), np.uint8))
    return np.asarray(m, dtype=np.uint8)


def shadow_fringes(mask: U8, shadow: B, max_frac: float, ends_only: bool = False) -> B:
    """Algorithm 2 applied to strands: the shadow pixels to drop.

    A strand made *mostly* of shadow-like pixels (dark and textureless) is a dark vehicle,
    not a cast shadow, and is kept whole; in the other strands the shadow pixels go.

    Parameters
    ----------
    mask : ndarray of uint8, shape (L, T)
        Fused strands, 0/255 (used to group pixels into strands).
    shadow : ndarray of bool, shape (L, T)
        Shadow pixels from :func:`pipeline.preprocess.remove_shadows`.
    max_frac : float
        Strands with a larger shadow fraction are kept unchanged.
    ends_only : bool
        Drop only the shadow pixels that reach an end of their column run
        (:func:`run_end_fringes`): a cast shadow lies ahead of or behind its vehicle.

    Returns
    -------
    ndarray of bool, shape (L, T)
        Pixels to treat as background.
    """
    inside = mask > 0
    sh = shadow & inside
    if not sh.any():
        return sh
    n, lab, stats = label_components(mask)
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    lab_sh = lab[sh]
    shc = np.bincount(lab_sh, minlength=n).astype(np.float64)
    frac = shc / np.maximum(area, 1.0)
    drop = shadow & ~inside  # shadow pixels outside strands do not matter
    drop[sh] = frac[lab_sh] <= max_frac
    if ends_only:
        drop &= ~inside | run_end_fringes(inside, shadow)
    return drop


def run_end_fringes(inside: B, shadow: B) -> B:
    """Shadow pixels joined to one end of their column run by shadow pixels only.

    A cast shadow lies ahead of or behind a vehicle along the lane, never inside it: a
    shadow-like stretch with body pixels on both sides along the scanline (a dark
    windscreen, a roof band) is part of the vehicle.

    Parameters
    ----------
    inside : ndarray of bool, shape (L, T)
        Strand pixels.
    shadow : ndarray of bool, shape (L, T)
        Shadow-like pixels (only those inside strands matter).

    Returns
    -------
    ndarray of bool, shape (L, T)
        The shadow pixels inside strands that reach a run's first or last row.
    """
    L = inside.shape[0]
    sh = inside & shadow
    col, a, b = column_runs(sh)
    out = sh.copy()
    if col.size == 0:
        return out
    # a shadow run is maximal: the pixel after (before) it is either body or outside the strand
    lead = (b == L - 1) | ~inside[np.minimum(b + 1, L - 1), col]
    trail = (a == 0) | ~inside[np.maximum(a - 1, 0), col]
    inner = ~(lead | trail)
    if inner.any():
        ca, aa, bb = col[inner], a[inner], b[inner]
        n = bb - aa + 1
        first = np.repeat(np.cumsum(n) - n, n)
        rows = np.repeat(aa, n) + np.arange(int(n.sum())) - first
        out[rows, np.repeat(ca, n)] = False
    return out


def fine_strands(colour: B, motion: B, mask: U8) -> U8:
    """A less merged version of the strand mask: colour/motion evidence, barely closed.

    Touching strands of queued vehicles merge in :func:`fuse`; here the thin gaps between
    them survive, so the ends of these runs are candidate fronts of hidden followers.

    Parameters
    ----------
    colour, motion : ndarray of bool, shape (L, T)
    mask : ndarray of uint8, shape (L, T)
        The fused strands (the result is restricted to them).

    Returns
    -------
    ndarray of uint8, shape (L, T)
    """
    seed: Any = ((colour | motion).astype(np.uint8)) * 255
    seed = cv2.medianBlur(seed, 3)
    seed = cv2.morphologyEx(seed, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    seed = cv2.morphologyEx(seed, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    seed = cv2.morphologyEx(seed, cv2.MORPH_OPEN, np.ones((5, 1), np.uint8))
    return np.asarray(seed & mask, dtype=np.uint8)


@dataclass(frozen=True)
class BlobReport:
    """What :func:`clean_blobs` removed (for diagnostics and tests)."""

    small: int
    crossing: int


def clean_blobs(
    mask: U8,
    min_area: int,
    crossing_max_frames: int,
    crossing_max_progress: float,
    crossing_max_rows: int,
    protect_left: bool,
    protect_right: bool,
    entry_rows: int = 3,
    deep_rows: int | None = None,
) -> tuple[U8, BlobReport]:
    """Remove specks and crossing vehicles.

    A blob is a *crossing vehicle* when it lasts at most ``crossing_max_frames`` columns,
    spans at most ``crossing_max_rows`` rows, does not touch the entry rows, and its front
    (lowest foreground row per column) progresses by at most ``crossing_max_progress`` rows:
    traffic crossing the scanline occupies a fixed stretch of it for a short time, while a
    vehicle travelling along it draws a slanted strand. Blobs touching the window's left or
    right border are kept unless that border is the start or end of the video
    (``protect_left``/``protect_right`` False), because their duration is unknown.

    A blob that touches the entry rows is a crossing vehicle too (whatever the rows it
    spans) when, besides being short and not progressing, its front is already ``deep_rows``
    or more inside the scanline in its first columns: a vehicle coming in through the first
    point starts there, while traffic crossing near the first point (a tall vehicle, seen
    in perspective, covers many rows of it at once) appears at its full extent. Its front must
    not recede by ``deep_rows`` or more either: that is a vehicle driving out through the first
    point (a scanline drawn against the traffic, which the direction score is there to tell).

    Parameters
    ----------
    mask : ndarray of uint8, shape (L, T)
        0/255.

    Returns
    -------
    mask : ndarray of uint8, shape (L, T)
    report : BlobReport
    """
    n, lab, stats = label_components(mask)
    if n <= 1:
        return mask, BlobReport(0, 0)
    x = stats[:, cv2.CC_STAT_LEFT]
    y = stats[:, cv2.CC_STAT_TOP]
    w = stats[:, cv2.CC_STAT_WIDTH]
    h = stats[:, cv2.CC_STAT_HEIGHT]
    area = stats[:, cv2.CC_STAT_AREA]
    ncols = mask.shape[1]
    remove = np.zeros(n, dtype=bool)
    small = (area < min_area) | (h < max(2, entry_rows))
    small[0] = False
    remove |= small
    touches_l = (x == 0) & protect_left
    touches_r = (x + w >= ncols) & protect_right
    short = ~remove & (w <= crossing_max_frames) & ~touches_l & ~touches_r
    inner = (h <= crossing_max_rows) & (y >= entry_rows)
    at_entry = (y < entry_rows) if deep_rows is not None else np.zeros(n, dtype=bool)
    cand = short & (inner | at_entry)
    cand[0] = False
    n_cross = 0
    for k in np.flatnonzero(cand):
        sub = lab[y[k] : y[k] + h[k], x[k] : x[k] + w[k]] == k
        rows = np.arange(h[k])[:, None]
        front = np.where(sub, rows, -1).max(axis=0)
        front = front[front >= 0]
        if front.size == 0:
            continue
        first = float(np.percentile(front[:3], 50))
        prog = float(np.percentile(front[-3:], 50)) - first
        if prog > crossing_max_progress:
            continue
        if not inner[k] and not (
            deep_rows is not None
            and y[k] + first >= deep_rows
            and prog > -deep_rows  # not a vehicle driving out through the first point
        ):
            continue
        remove[k] = True
        n_cross += 1
    if not remove.any():
        return mask, BlobReport(0, 0)
    keep = ~remove
    keep[0] = False
    out = np.where(keep[lab], np.uint8(255), np.uint8(0)).astype(np.uint8)
    return out, BlobReport(int(small.sum()), n_cross)


def column_runs(mask: U8 | B, min_len: int = 1) -> tuple[I64, I64, I64]:
    """Foreground runs of every column.

    Parameters
    ----------
    mask : ndarray, shape (L, T)
        Non-zero = foreground.
    min_len : int
        Runs shorter than this are dropped.

    Returns
    -------
    col, start, end : ndarray of int64, shape (R,)
        Column index, first and last row (inclusive) of each run, sorted by column then row.
    """
    m = np.asarray(mask).astype(bool).T  # (T, L) view
    t, n = m.shape
    pad = np.zeros((t, n + 2), dtype=bool)
    pad[:, 1:-1] = m
    on = pad[:, 1:]  # pixel r (r = 0..L; L is the padding)
    before = pad[:, :-1]  # pixel r - 1
    # per column, starts and ends alternate in row order: a start at r, an end after r - 1
    s_idx = np.flatnonzero(on & ~before)
    e_idx = np.flatnonzero(before & ~on)
    col, start = np.divmod(s_idx, n + 1)
    end = e_idx % (n + 1) - 1
    if min_len > 1:
        ok = end - start + 1 >= min_len
        col, start, end = col[ok], start[ok], end[ok]
    return col, start, end


#: :func:`subpixel_fronts`: the Gaussian that smooths a grey profile before its gradient is
#: taken (rows), and how far beyond the searched rows the profile is read for it
_SUBPX_SIGMA = 1.0
_SUBPX_PAD = 3


def _gauss_kernel(sigma: float) -> npt.NDArray[np.float64]:
    radius = int(4.0 * sigma + 0.5)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    return np.asarray(k / k.sum(), dtype=np.float64)


def subpixel_fronts(
    grey: U8,
    cols: I64,
    s_px: npt.NDArray[np.float64],
    arclen: npt.NDArray[np.float64],
    lead_px: float = FRONT_LEAD_PX,
    halfwidth: int = 2,
    min_grad: float = 4.0,
) -> npt.NDArray[np.float64]:
    """Fronts moved onto the strongest grey-level edge next to them, to a fraction of a pixel.

    A front read off the fused mask is the end of a run: a whole row, and where in the blur
    of the vehicle's boundary the mask ends depends on the threshold, the paint and the size
    of the vehicle, which change along the scanline. In the far field, where a row covers
    half a metre of road or more, a run end that slides by two rows as a vehicle approaches
    is a speed error of several per cent. The boundary itself is where the grey level changes
    fastest: for each front, the grey profile of its column is smoothed (a Gaussian of one
    row), its gradient taken, and the largest gradient within ``halfwidth`` rows of the
    leading edge the front implies (``lead_px`` behind it, as
    :class:`pipeline.silhouette.FrontModel` reads it) is located by a parabola through it and
    its neighbours. The front is put ``lead_px`` ahead of that edge again, so that what reads
    the fronts is unchanged.

    Parameters
    ----------
    grey : ndarray of uint8, shape (L, F)
        The STmap as sampled (rows along the scanline, columns frames).
    cols : ndarray of int64, shape (K,)
        Column of each front in ``grey``.
    s_px : ndarray of float64, shape (K,)
        Fronts (arclength, pixels).
    arclen : ndarray of float64, shape (L,)
        Arclength of each row.
    lead_px : float
    halfwidth : int
        Rows searched on either side of the implied edge.
    min_grad : float
        Grey levels per row the smoothed edge must reach; weaker ones leave the front as it
        was.

    Returns
    -------
    ndarray of float64, shape (K,)
        The refined fronts; NaN where the front stays as it was (no edge strong enough, too
        close to either end of the scanline).
    """
    n_rows = grey.shape[0]
    out = np.full(s_px.shape, np.nan)
    if s_px.size == 0 or n_rows < 2:
        return out
    idx = np.arange(n_rows, dtype=np.float64)
    edge = np.interp(s_px - lead_px, arclen, idx)
    finite = np.isfinite(edge)
    r0 = np.where(finite, np.rint(np.where(finite, edge, 0.0)), -1).astype(np.int64)
    w = halfwidth + _SUBPX_PAD
    ok = finite & (r0 - w >= 1) & (r0 + w + 1 < n_rows - 1)
    ok &= (cols >= 0) & (cols < grey.shape[1])
    if not ok.any():
        return out
    k = np.flatnonzero(ok)
    offs = np.arange(-w, w + 1)
    seg = grey[r0[k, None] + offs[None, :], cols[k, None]].astype(np.float64)
    kern = _gauss_kernel(_SUBPX_SIGMA)
    rad = kern.size // 2
    padded = np.pad(seg, ((0, 0), (rad, rad)), mode="symmetric")
    sm = np.zeros_like(seg)
    for j, c in enumerate(kern):
        sm += c * padded[:, j : j + seg.shape[1]]
    g = np.abs(np.gradient(sm, axis=1))
    inner = np.arange(_SUBPX_PAD, _SUBPX_PAD + 2 * halfwidth + 1)
    j = inner[np.argmax(g[:, inner], axis=1)]
    rows_k = np.arange(k.size)
    gj = g[rows_k, j]
    gm, gp = g[rows_k, j - 1], g[rows_k, j + 1]
    den = gm - 2.0 * gj + gp
    safe = np.where(den < 0, den, -1.0)
    off = np.where(den < 0, np.clip(0.5 * (gm - gp) / safe, -0.5, 0.5), 0.0)
    row = (r0[k] - w + j).astype(np.float64) + off
    strong = gj >= min_grad
    out[k[strong]] = np.interp(row[strong], idx, arclen) + lead_px
    return out
