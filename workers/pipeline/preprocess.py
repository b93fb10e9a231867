"""STmap preprocessing: illumination, static noise (Algorithm 1), shadows (Algorithm 2) and
the per-row histogram background model (Algorithm 3).

Row statistics (histograms, edge densities) are carried across time windows in
:class:`RowStats` with exponential forgetting, so a row is judged over a long horizon: a
vehicle that waits 30–60 s in a queue is not mistaken for a lane marking.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

U8 = npt.NDArray[np.uint8]
F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
B = npt.NDArray[np.bool_]
I64 = npt.NDArray[np.int64]

_KERNEL3 = np.ones((3, 3), dtype=np.uint8)


@dataclass
class RowStats:
    """Long-horizon statistics of one scanline's rows.

    Attributes
    ----------
    hist : ndarray of float64, shape (L, 256)
        Decayed grey-level histogram per row.
    edge_sum : ndarray of float64, shape (L,)
        Decayed count of (dilated) Canny edge pixels per row.
    edge_frames : float
        Decayed number of frames that went into ``edge_sum``.
    """

    length: int
    hist: F64 = field(init=False)
    edge_sum: F64 = field(init=False)
    edge_frames: float = 0.0

    def __post_init__(self) -> None:
        self.hist = np.zeros((self.length, 256), dtype=np.float64)
        self.edge_sum = np.zeros(self.length, dtype=np.float64)


def row_histograms(g: U8, step: int = 1, weights: F32 | None = None) -> F64:
    """Grey-level histogram of every row.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    step : int
        Use every ``step``-th column only; counts are scaled back by ``step``.
    weights : ndarray of float32, shape (L, T), optional
        Per-pixel weights (see :func:`segment_weights`).

    Returns
    -------
    ndarray of float64, shape (L, 256)
    """
    length = g.shape[0]
    sub = g[:, ::step] if step > 1 else g
    idx = (np.arange(length, dtype=np.int32)[:, None] * 256 + sub).ravel()
    wts = None
    if weights is not None:
        wts = (weights[:, ::step] if step > 1 else weights).ravel()
    h = np.asarray(
        np.bincount(idx, weights=wts, minlength=length * 256).reshape(length, 256),
        dtype=np.float64,
    )
    return h * step if step > 1 else h


def segment_weights(g: U8, jump: int, cap: int) -> F32:
    """Per-pixel weights that let each constant stretch of a row count at most ``cap`` frames.

    A row's time series is cut where the grey level jumps by more than ``jump`` between
    consecutive frames (a vehicle front or rear passing). A vehicle waiting 40 s at a red
    light is then *one* long stretch, worth ``cap`` frames, while the pavement reappears in
    many stretches between vehicles: the histogram mode stays on the pavement even when a
    queue occupies a row most of the time.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    jump : int
    cap : int
        Frames.

    Returns
    -------
    ndarray of float32, shape (L, T)
        ``min(1, cap / stretch length)``.
    """
    length, n = g.shape
    if n == 0:
        return np.ones(g.shape, np.float32)
    g = np.ascontiguousarray(g)
    seg = np.zeros(g.shape, dtype=np.int64)
    np.greater(cv2.absdiff(g[:, 1:], g[:, :-1]), jump, out=seg[:, 1:], casting="unsafe")
    np.cumsum(seg, axis=1, out=seg)  # stretch number within the row
    nseg = int(seg[:, -1].max()) + 1
    seg += (np.arange(length, dtype=np.int64) * nseg)[:, None]  # one key per (row, stretch)
    seg_len = np.bincount(seg.ravel(), minlength=length * nseg).astype(np.float32)
    w_seg = np.minimum(1.0, cap / np.maximum(seg_len, 1.0)).astype(np.float32)
    return w_seg[seg]


def smooth_levels(hist: F64, sigma: float) -> F64:
    """Gaussian smoothing of row histograms along the grey levels (zero outside 0..255).

    Parameters
    ----------
    hist : ndarray, shape (L, 256)
    sigma : float
        In grey levels.

    Returns
    -------
    ndarray of float64, shape (L, 256)
    """
    radius = max(1, int(np.ceil(3 * sigma)))
    h32 = np.ascontiguousarray(hist, dtype=np.float32)
    out = cv2.GaussianBlur(
        h32, (2 * radius + 1, 1), sigmaX=sigma, sigmaY=0, borderType=cv2.BORDER_CONSTANT
    )
    return np.asarray(out, dtype=np.float64)


def histogram_valleys(
    hist: F64,
    valley_frac: float,
    min_halfwidth: int,
    max_halfwidth: int,
    prefer_consistent: bool = False,
    vote_rows: int = 60,
) -> tuple[I64, I64, I64]:
    """Algorithm 3: background peak and the valleys ``T1 < peak < T2`` of each row histogram.

    The histogram is smoothed (σ = 2 grey levels); walking away from the background peak,
    the valley is the first level where the density falls below ``valley_frac`` of the peak,
    or a local minimum below half the peak. The band is clamped to
    ``[min_halfwidth, max_halfwidth]``.

    The background peak is one of the row's own modes. With ``prefer_consistent`` it is the
    mode shared by the most rows within ``vote_rows`` of it, not simply the tallest: where a
    queue waits much of the time, each row's tallest mode is the colour of the vehicle that
    stopped on it, which changes every vehicle length, while the pavement is a mode of nearly
    every row.

    Parameters
    ----------
    hist : ndarray, shape (L, 256)

    Returns
    -------
    peak, t1, t2 : ndarray of int64, shape (L,)
        Pixels ``t1 <= g <= t2`` of row ``r`` are background.
    """
    h = smooth_levels(hist, 2.0)
    n = h.shape[0]
    rows = np.arange(n)
    idx = np.arange(256, dtype=np.int64)[None, :]
    peak = np.argmax(h, axis=1).astype(np.int64)
    if prefer_consistent and n >= 3:
        peak = _spatially_consistent_peak(h, peak, vote_rows)
    pv = h[rows, peak]
    low = h < (valley_frac * pv)[:, None]
    half = h < (0.5 * pv)[:, None]
    left_rise = np.zeros_like(low)
    left_rise[:, 1:] = h[:, :-1] > h[:, 1:]
    right_rise = np.zeros_like(low)
    right_rise[:, :-1] = h[:, 1:] > h[:, :-1]
    cond_l = (low | (half & left_rise)) & (idx < peak[:, None])
    cond_r = (low | (half & right_rise)) & (idx > peak[:, None])
    # last level left of the peak / first level right of it where the condition holds
    t1 = np.where(cond_l.any(axis=1), 255 - np.argmax(cond_l[:, ::-1], axis=1), -1)
    t2 = np.where(cond_r.any(axis=1), np.argmax(cond_r, axis=1), 256)
    t1 = np.clip(t1, peak - max_halfwidth, peak - min_halfwidth)
    t2 = np.clip(t2, peak + min_halfwidth, peak + max_halfwidth)
    empty = pv <= 0
    t1[empty] = -1
    t2[empty] = 256
    return peak, t1, t2


def _gauss_kernel(sigma: float, truncate: float = 4.0) -> F64:
    radius = int(truncate * sigma + 0.5)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    return np.asarray(k / k.sum(), dtype=np.float64)


_GAUSS8 = _gauss_kernel(8.0)


def _spatially_consistent_peak(h: F64, peak: I64, vote_rows: int) -> I64:
    """Pick, per row, the candidate mode most shared by neighbouring rows (see above)."""
    # OpenCV filters, not scipy.ndimage: its import alone costs ~0.17 s of every `simt process`
    n = h.shape[0]
    hmax = h.max(axis=1, keepdims=True)
    # local maxima over 9 grey levels (h >= 0, so the zero padding never wins)
    pad = np.zeros((n, h.shape[1] + 8), dtype=np.float64)
    pad[:, 4:-4] = h
    local_max = np.lib.stride_tricks.sliding_window_view(pad, 9, axis=1).max(axis=2)
    is_max = (h >= local_max) & (h >= 0.1 * hmax) & (h > 0)
    # each mode spread over the grey levels (sigma 8, zero outside 0..255) ...
    spread = cv2.sepFilter2D(
        is_max.astype(np.float64),
        cv2.CV_64F,
        _GAUSS8,
        np.ones(1, np.float64),
        borderType=cv2.BORDER_CONSTANT,
    )
    # ... and averaged over 2 * vote_rows + 1 rows (edge rows repeated)
    votes = cv2.blur(spread, (1, 2 * vote_rows + 1), borderType=cv2.BORDER_REPLICATE)
    rows = np.arange(n)
    strong = is_max & (h >= 0.25 * hmax)
    alt = np.argmax(np.where(strong, votes, -1.0), axis=1).astype(np.int64)
    v_alt = votes[rows, alt]
    v_top = votes[rows, peak]
    switch = strong[rows, alt] & (v_alt > 1.5 * v_top) & (np.abs(alt - peak) > 8)
    return np.where(switch, alt, peak)


def illumination_offsets(g: U8, level: I64, band: int = 25) -> F32:
    """Global brightness change of each column relative to the row background levels.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    level : ndarray of int, shape (L,)
        Background grey level of each row (histogram peak).
    band : int
        Only pixels within ``band`` grey levels of their row background vote.

    Returns
    -------
    ndarray of float32, shape (T,)
        Mean deviation of the voting pixels per column (0 where too few pixels vote).
    """
    step = 4 if g.shape[0] >= 400 else 1  # every 4th row votes: plenty, and 4x less memory
    d = g[::step].astype(np.float32) - level[::step].astype(np.float32)[:, None]
    near = np.abs(d) <= band
    cnt = near.sum(axis=0)
    tot = np.where(near, d, 0.0).sum(axis=0)
    off = np.where(cnt >= max(5, d.shape[0] // 10), tot / np.maximum(cnt, 1), 0.0)
    return np.asarray(off, dtype=np.float32)


def apply_offsets(g: U8, off: F32) -> U8:
    """Subtract per-column offsets, shape (T,), from an STmap, shape (L, T); saturating."""
    if not np.any(off):
        return g
    return np.clip(g.astype(np.float32) - off[None, :], 0, 255).astype(np.uint8)


def canny_dilated(g: U8, low: int, high: int) -> U8:
    """Canny edges of an STmap followed by a 3x3 dilation; shape (L, T), values 0/255."""
    return np.asarray(cv2.dilate(cv2.Canny(g, low, high), _KERNEL3), dtype=np.uint8)


def canny_both(g: U8, low: int, high: int) -> tuple[U8, U8]:
    """Canny edges of an STmap, raw and 3x3-dilated (Algorithm 1); both shape (L, T)."""
    e = np.asarray(cv2.Canny(g, low, high), dtype=np.uint8)
    return e, np.asarray(cv2.dilate(e, _KERNEL3), dtype=np.uint8)


def static_noise_rows(
    edges: U8,
    stats: RowStats,
    cols: slice,
    decay: float,
    threshold: float,
    min_frames: float,
) -> B:
    """Algorithm 1, detection part: rows whose edge density exceeds ``threshold``.

    The density is accumulated over windows with forgetting factor ``decay`` and divided by
    at least ``min_frames``, so only structures present for longer than
    ``threshold * min_frames`` frames can be static.

    Parameters
    ----------
    edges : ndarray of uint8, shape (L, T)
        Dilated Canny edges (0/255).
    stats : RowStats
        Updated in place with the core columns ``cols``.
    cols : slice
        Core columns of this window (each frame counted once).

    Returns
    -------
    ndarray of bool, shape (L,)
    """
    core = edges[:, cols]
    stats.edge_sum = stats.edge_sum * decay + (core > 0).sum(axis=1)
    stats.edge_frames = stats.edge_frames * decay + core.shape[1]
    dens = stats.edge_sum / max(stats.edge_frames, min_frames, 1.0)
    return np.asarray(dens > threshold)


def replace_rows(g: U8, rows: B, k: int, max_dist: int = 1 << 30) -> U8:
    """Algorithm 1, replacement part: each noise row ← mean of its ``k`` nearest non-noise rows.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    rows : ndarray of bool, shape (L,)
    k : int
    max_dist : int
        Noise rows farther than this from every non-noise row are left unchanged: a thin
        marking is filled from its neighbours, a wide static block is not smeared over.

    Returns
    -------
    ndarray of uint8, shape (L, T)
        A copy with the noise rows replaced (``g`` itself when there are none).
    """
    noisy = np.flatnonzero(rows)
    if noisy.size == 0:
        return g
    good = np.flatnonzero(~rows)
    if good.size == 0:
        return g
    out = g.copy()
    kk = min(k, good.size)
    # nearest good rows of each noisy row
    dist = np.abs(noisy[:, None] - good[None, :])
    nearest = np.argsort(dist, axis=1, kind="stable")[:, :kk]
    near_ok = np.take_along_axis(dist, nearest[:, :1], axis=1)[:, 0] <= max_dist
    noisy, nearest = noisy[near_ok], nearest[near_ok]
    if noisy.size == 0:
        return g
    src = good[nearest]  # (n_noisy, kk)
    out[noisy] = np.rint(g[src].astype(np.float32).mean(axis=1)).astype(np.uint8)
    return out


def remove_shadows(
    g: U8,
    level: I64,
    mean_max: F64 | float,
    variance_max: float,
    floor_ratio: float = 0.3,
) -> tuple[U8, B]:
    """Algorithm 2: pixels whose 3x3 neighbourhood is dark and textureless become background.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    level : ndarray of int, shape (L,)
        Row background grey level (the replacement value, the row's typical pavement).
    mean_max : float or ndarray, shape (L,)
        ``shadow_mean``: window mean must be below this (per row when an array).
    variance_max : float
        ``shadow_variance``: window variance must be below this.
    floor_ratio : float
        Window mean must stay above ``floor_ratio * level`` (very dark, uniform areas are
        vehicles, not shadows).

    Returns
    -------
    cleaned : ndarray of uint8, shape (L, T)
    shadow : ndarray of bool, shape (L, T)
    """
    mm = np.asarray(mean_max, dtype=np.float32)
    lvl = level.astype(np.float32)
    cap = np.minimum(np.broadcast_to(mm, lvl.shape) if mm.ndim else mm, lvl)
    cap_u8 = np.clip(np.ceil(cap), 0, 255).astype(np.uint8)[:, None]
    cand = g < cap_u8  # a shadow pixel is itself darker than the cap
    shadow = np.zeros(g.shape, dtype=bool)
    if not cand.any():
        return g, shadow
    m = cv2.boxFilter(g, cv2.CV_32F, (3, 3), borderType=cv2.BORDER_REPLICATE)
    m2 = cv2.sqrBoxFilter(g, cv2.CV_32F, (3, 3), borderType=cv2.BORDER_REPLICATE)
    r_idx = np.nonzero(cand)[0]
    mc = m[cand]
    var = m2[cand] - mc * mc
    capc = np.broadcast_to(cap[:, None], g.shape)[cand] if np.ndim(cap) else cap
    shadow[cand] = (mc < capc) & (var < variance_max) & (mc > floor_ratio * lvl[r_idx])
    if not shadow.any():
        return g, shadow
    out = g.copy()
    rep = np.broadcast_to(np.clip(level, 0, 255).astype(np.uint8)[:, None], g.shape)
    out[shadow] = rep[shadow]
    return out, shadow


def occluded_rows(
    g: U8,
    cols: slice,
    dt: int,
    thrld: int,
    max_rows: int,
    ratio: float = 0.25,
    min_activity: float = 0.004,
    wide_rows: int = 0,
    chunk_cols: int = 60,
) -> B:
    """Rows hidden by a static occluder: blocks of motionless rows inside moving traffic.

    A pole, a mast arm or a sign in front of the road hides the vehicles from a few
    scanline pixels: those rows stay constant while the strands above and below them move,
    so every strand is cut in two. A block of at most ``max_rows`` consecutive rows whose
    motion (equation (2) with ``dt``/``thrld``) is below ``ratio`` times the scanline's median
    row motion, and at most ``ratio`` times the motion of the rows on both sides of it (each
    side at least ``min_activity``), is such a blind spot. The occluder's own edges and people
    passing in front of it leave it a little motion, so "motionless" is relative. Queued
    vehicles are not blind spots: vehicles arrive at and leave their rows, and a queue is
    longer than ``max_rows``.

    A block wider than ``max_rows`` but at most ``wide_rows`` (a pole close to the camera) is
    a blind spot only if it also stays motionless *whenever* the traffic around it moves: in
    at most one ``chunk_cols`` stretch of columns in which both sides are active does it show
    more than ``ratio`` times their motion. A waiting car of a queue is as motionless on
    average, but its rows move with the traffic when the queue leaves.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    cols : slice
        Columns to measure on (the window's core).
    dt, thrld : int
    max_rows : int
    ratio, min_activity : float
    wide_rows : int
        Widest block accepted with the per-stretch test (0: none wider than ``max_rows``).
    chunk_cols : int
        Columns per stretch of that test (about 2 s).

    Returns
    -------
    ndarray of bool, shape (L,)
    """
    sub = g[:, cols]
    n = sub.shape[1]
    out = np.zeros(g.shape[0], dtype=bool)
    if n <= 2 * dt + 10 or g.shape[0] < 3:
        return out
    moved, chunk = _moved(sub, dt, thrld, chunk_cols)
    act = moved.mean(axis=1)
    L = act.shape[0]
    widest = max(max_rows, wide_rows)
    side = 2 * max_rows
    low = act < max(min_activity, ratio * float(np.median(act)))
    per: F64 | None = None  # motion per row and stretch, for the wide blocks only
    r = 0
    while r < L:
        if not low[r]:
            r += 1
            continue
        r1 = r
        while r1 < L and low[r1]:
            r1 += 1
        # block [r, r1)
        if 0 < r and r1 < L and r1 - r <= widest:
            sd = side if r1 - r <= max_rows else 2 * (r1 - r)
            above = act[max(0, r - sd) : r]
            below = act[r1 : min(L, r1 + sd)]
            a, b = float(np.median(above)), float(np.median(below))
            blk = float(np.median(act[r:r1]))
            ok = min(a, b) >= min_activity and blk <= ratio * min(a, b)
            if ok and r1 - r > max_rows:
                per = _per_stretch(moved, chunk) if per is None else per
                ok = per.shape[1] > 0 and _still_while_around_moves(
                    per, r, r1, sd, ratio, min_activity
                )
            if ok:
                # the occluder's blurred border rows are half hidden too
                out[max(1, r - 2) : min(L - 1, r1 + 2)] = True
        r = r1
    return out


def _moved(sub: U8, dt: int, thrld: int, chunk_cols: int) -> tuple[B, int]:
    """Equation (2) on the columns ``sub``, every other column of a long window.

    Returns the motion mask and the stretch of ``chunk_cols`` columns in its own columns.
    """
    n = sub.shape[1]
    half = n > 400
    si = sub[:, ::2].astype(np.int16) if half else sub.astype(np.int16)
    d = max(1, dt // 2) if half else dt
    return np.abs(si[:, d:] - si[:, :-d]) >= thrld, max(1, chunk_cols // 2 if half else chunk_cols)


def _per_stretch(moved: B, chunk: int) -> F64:
    """Share of moving pixels per row in each whole stretch of ``chunk`` columns."""
    L, n = moved.shape
    nch = n // chunk
    return np.asarray(moved[:, : nch * chunk].reshape(L, nch, chunk).mean(axis=2), dtype=np.float64)


def _still_while_around_moves(
    per: F64, r: int, r1: int, side: int, ratio: float, min_activity: float
) -> bool:
    """The rows ``[r, r1)`` stay still in every stretch but one where both sides move."""
    L = per.shape[0]
    a = np.median(per[max(0, r - side) : r], axis=0)
    b = np.median(per[r1 : min(L, r1 + side)], axis=0)
    k = np.median(per[r:r1], axis=0)
    around = np.minimum(a, b)
    active = around >= max(min_activity, 0.5 * float(np.median(around)))
    return bool(active.any()) and int(np.count_nonzero(active & (k > ratio * around))) <= 1


def still_rows(
    g: U8, cols: slice, dt: int, thrld: int, chunk_cols: int, ratio: float = 0.25,
    min_activity: float = 0.004,
) -> tuple[npt.NDArray[np.int64], int]:
    """Per row: in how many stretches of moving traffic it stayed still.

    The columns are cut into stretches of ``chunk_cols`` (about 2 s); a stretch is *moving*
    when the scanline's median row moves (equation (2) with ``dt``/``thrld``) in at least
    ``min_activity`` of its pixels, and a row is *still* in it when it moves less than
    ``ratio`` times that median. Summed over a video, a row still in (nearly) every moving
    stretch is hidden behind something static (a pole, a sign); a waiting car is not: its
    rows move when its queue leaves.

    Returns
    -------
    still : ndarray of int64, shape (L,)
        Moving stretches in which each row was still.
    moving : int
        Moving stretches.
    """
    moved, chunk = _moved(g[:, cols], dt, thrld, chunk_cols)
    L = moved.shape[0]
    per = _per_stretch(moved, chunk)
    if per.shape[1] == 0 or L < 3:
        return np.zeros(L, dtype=np.int64), 0
    level = np.median(per, axis=0)
    active = level >= min_activity
    still = (per <= ratio * level[None, :]) & active[None, :]
    return still.sum(axis=1).astype(np.int64), int(active.sum())


def hidden_ends(
    still: npt.NDArray[np.int64], moving: int, min_rows: int, slack: int, min_moving: int = 5
) -> tuple[int, int]:
    """Rows hidden next to the first and to the last point of a scanline.

    A row is hidden when it stayed still in all moving stretches but at most one in twenty
    (:func:`still_rows`, summed over the video). Returns, for each end, the length of the
    block of consecutive hidden rows that starts within ``slack`` rows of it (a few visible
    rows beyond the occluder are too short to follow a vehicle out); blocks shorter than
    ``min_rows``, or fewer than ``min_moving`` moving stretches in all, count as 0.
    """
    if moving < min_moving or still.size == 0:
        return 0, 0
    hid = still >= moving - max(1, moving // 20)

    def run(h: npt.NDArray[np.bool_]) -> int:
        first = np.flatnonzero(h[: slack + 1])
        if first.size == 0:
            return 0
        k0 = int(first[0])
        rest = h[k0:]
        k = int(np.argmin(rest)) if not rest.all() else int(rest.size)
        return k if k >= min_rows else 0

    return run(hid), run(hid[::-1])


def fill_rows(g: U8, rows: B) -> U8:
    """Fill blocks of ``rows`` by linear interpolation between the rows bounding each block.

    Parameters
    ----------
    g : ndarray of uint8, shape (L, T)
    rows : ndarray of bool, shape (L,)
        Only blocks with a valid row on both sides are filled.

    Returns
    -------
    ndarray of uint8, shape (L, T)
    """
    idx = np.flatnonzero(rows)
    if idx.size == 0:
        return g
    out = g.copy()
    L = g.shape[0]
    starts = idx[np.r_[True, np.diff(idx) > 1]]
    ends = idx[np.r_[np.diff(idx) > 1, True]] + 1
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        if a == 0 or b >= L:
            continue
        top = g[a - 1].astype(np.float32)
        bot = g[b].astype(np.float32)
        w = (np.arange(a, b, dtype=np.float32) - (a - 1)) / float(b - (a - 1))
        out[a:b] = np.rint(top[None, :] * (1 - w[:, None]) + bot[None, :] * w[:, None]).astype(
            np.uint8
        )
    return out
