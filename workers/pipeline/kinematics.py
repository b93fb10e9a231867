"""Smoothed speed and acceleration from world positions.

Positions are smoothed and differentiated with a Savitzky–Golay filter (a local
least-squares polynomial over a time window). Uniformly sampled tracks use
:func:`scipy.signal.savgol_filter`; irregular time stamps (dropped frames) use the
same local polynomial fit evaluated at each sample's own time. Results are capped to
physically plausible values for road vehicles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import savgol_filter

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class KinematicsParams:
    """Smoothing window and physical caps.

    Attributes
    ----------
    window_s : float
        Savitzky–Golay window length in seconds.
    polyorder : int
        Polynomial order of the local fit (2 keeps acceleration).
    max_speed_mps : float
        Speeds are clipped to ``[0, max_speed_mps]`` (70 m/s = 252 km/h).
    max_accel_mps2 : float
        Tangential accelerations are clipped to ``±max_accel_mps2``.
    resolution_m : float
        Where one pixel covers more ground than this, the window grows in proportion (see
        :func:`resolution_windows`): a fixed pixel error there is a larger error in metres,
        and a longer window keeps its share of the distance driven the same.
    max_window_s : float
        Longest window the resolution may ask for.
    """

    window_s: float = 1.0
    polyorder: int = 2
    max_speed_mps: float = 70.0
    max_accel_mps2: float = 10.0
    resolution_m: float = 0.12
    max_window_s: float = 4.0


#: the windows a sample may get, as multiples of ``window_s``
WINDOW_STEPS = (1.0, 1.5, 2.0, 3.0, 4.0)


def resolution_windows(m_per_px: ArrayLike, params: KinematicsParams | None = None) -> FloatArray:
    """Per-sample smoothing windows (seconds) from the ground length one pixel covers.

    ``window_s × m_per_px / resolution_m``, at least ``window_s`` and at most
    ``max_window_s``, rounded up to the next of :data:`WINDOW_STEPS`. Unknown resolutions
    (NaN) get ``window_s``.

    Parameters
    ----------
    m_per_px : array_like, shape (N,)
        Metres of road per pixel along the track at each sample.
    params : KinematicsParams, optional
    """
    p = params or KinematicsParams()
    r = np.asarray(m_per_px, dtype=float).ravel()
    want = p.window_s * np.where(np.isfinite(r), r, 0.0) / p.resolution_m
    steps = np.array([p.window_s * k for k in WINDOW_STEPS if p.window_s * k <= p.max_window_s])
    if steps.size == 0:
        steps = np.array([p.window_s])
    i = np.searchsorted(steps, want - 1e-9, side="left").clip(0, steps.size - 1)
    return np.asarray(steps[i], dtype=float)


def _odd_window(n_window: int, n: int, polyorder: int) -> tuple[int, int]:
    w = min(n_window, n)
    if w % 2 == 0:
        w -= 1
    w = max(w, 1)
    p = min(polyorder, w - 1)
    return w, p


def _local_poly(
    t: FloatArray, X: FloatArray, half: float, order: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Local polynomial value, 1st and 2nd derivative at each t (irregular sampling)."""
    n, m = X.shape
    val = np.empty((n, m))
    d1 = np.zeros((n, m))
    d2 = np.zeros((n, m))
    lo = np.searchsorted(t, t - half - 1e-12, side="left")
    hi = np.searchsorted(t, t + half + 1e-12, side="right")
    for i in range(n):
        a, b = int(lo[i]), int(hi[i])
        k = b - a
        o = min(order, k - 1)
        if o < 1:
            val[i] = X[i]
            continue
        dt = t[a:b] - t[i]
        A = np.vander(dt, o + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(A, X[a:b], rcond=None)
        val[i] = coef[0]
        d1[i] = coef[1]
        if o >= 2:
            d2[i] = 2.0 * coef[2]
    return val, d1, d2


def smooth_kinematics(
    time_s: ArrayLike,
    positions: ArrayLike,
    params: KinematicsParams | None = None,
    window_s: ArrayLike | None = None,
) -> dict[str, FloatArray]:
    """Smooth positions and derive speed and tangential acceleration.

    Parameters
    ----------
    time_s : array_like, shape (N,)
        Sample times in seconds (strictly increasing after NaN removal).
    positions : array_like, shape (N, D)
        World positions in metres (D = 2 or 3). Rows with NaN are ignored and
        reported as NaN.
    params : KinematicsParams, optional
        Window and caps.
    window_s : array_like, shape (N,), optional
        A window per sample (seconds; e.g. :func:`resolution_windows`) instead of
        ``params.window_s``. Each sample takes the fit of its own window.

    Returns
    -------
    dict
        ``positions`` (N, D) smoothed, ``velocity`` (N, D), ``speed_mps`` (N,),
        ``accel_mps2`` (N,) (signed, along the direction of travel).

    Raises
    ------
    ValueError
        When shapes disagree or valid times are not increasing.
    """
    p = params or KinematicsParams()
    t = np.asarray(time_s, dtype=float).ravel()
    X = np.asarray(positions, dtype=float)
    if X.ndim == 1:
        X = X[:, None]
    if X.shape[0] != t.size:
        raise ValueError(f"time_s has {t.size} samples but positions has {X.shape[0]}")
    n, dim = X.shape
    out_pos = np.full((n, dim), np.nan)
    out_vel = np.full((n, dim), np.nan)
    speed = np.full(n, np.nan)
    accel = np.full(n, np.nan)
    valid = np.isfinite(t) & np.all(np.isfinite(X), axis=1)
    idx = np.flatnonzero(valid)
    result = {"positions": out_pos, "velocity": out_vel, "speed_mps": speed, "accel_mps2": accel}
    if idx.size == 0:
        return result
    tv, Xv = t[idx], X[idx]
    if np.any(np.diff(tv) <= 0):
        raise ValueError("time_s must be strictly increasing")
    if idx.size == 1:
        out_pos[idx] = Xv
        out_vel[idx] = 0.0
        speed[idx] = 0.0
        accel[idx] = 0.0
        return result
    dts = np.diff(tv)
    if window_s is None:
        wins = np.full(idx.size, p.window_s)
    else:
        wa = np.asarray(window_s, dtype=float).ravel()
        if wa.size != t.size:
            raise ValueError(f"window_s has {wa.size} samples but time_s has {t.size}")
        wins = np.where(np.isfinite(wa[idx]) & (wa[idx] > 0), wa[idx], p.window_s)
    pos = np.empty_like(Xv)
    vel = np.empty_like(Xv)
    acc = np.empty_like(Xv)
    for w_s in np.unique(wins):
        sel = wins == w_s
        ps, vs, acs = _fit(tv, Xv, dts, float(w_s), p.polyorder)
        pos[sel], vel[sel], acc[sel] = ps[sel], vs[sel], acs[sel]
    sp = np.linalg.norm(vel, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        at = np.where(sp > 1e-6, np.sum(vel * acc, axis=1) / np.where(sp > 1e-6, sp, 1.0), 0.0)
    out_pos[idx] = pos
    out_vel[idx] = vel
    speed[idx] = np.clip(sp, 0.0, p.max_speed_mps)
    accel[idx] = np.clip(at, -p.max_accel_mps2, p.max_accel_mps2)
    return result


def _fit(
    tv: FloatArray, Xv: FloatArray, dts: FloatArray, window_s: float, polyorder: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Smoothed positions, velocity and acceleration with one window (seconds)."""
    dt = float(np.median(dts))
    uniform = bool(np.all(np.abs(dts - dt) <= 0.01 * dt))
    if not uniform:
        half = max(0.5 * window_s, 1.5 * float(dts.max()))
        lp, lv, la = _local_poly(tv, Xv, half, polyorder)
        return lp, lv, la
    w, order = _odd_window(round(window_s / dt) | 1, tv.size, polyorder)
    if w < 3 or order < 1:
        return Xv.copy(), np.gradient(Xv, tv, axis=0), np.zeros_like(Xv)
    pos = savgol_filter(Xv, w, order, axis=0, mode="interp")
    vel = savgol_filter(Xv, w, order, deriv=1, delta=dt, axis=0, mode="interp")
    acc = (savgol_filter(Xv, w, order, deriv=2, delta=dt, axis=0, mode="interp")
           if order >= 2 else np.zeros_like(Xv))  # fmt: skip
    return pos, vel, acc


__all__ = ["WINDOW_STEPS", "KinematicsParams", "resolution_windows", "smooth_kinematics"]
