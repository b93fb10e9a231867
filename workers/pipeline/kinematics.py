"""Smoothed speed and acceleration from world positions.

Two smoothers:

* :func:`smooth_kinematics`, for free positions (a pixel's ray on the ground): a
  Savitzky–Golay filter (a local least-squares polynomial over a time window). Uniformly
  sampled tracks use :func:`scipy.signal.savgol_filter`; irregular time stamps (dropped
  frames) use the same local polynomial fit evaluated at each sample's own time.
* :func:`path_kinematics`, for a vehicle held to a known path (a scanline's ground path): a
  robust smoothing spline of the distance driven. It minimises the weighted squared
  residuals plus ``∫ jerk² dt / q``: the most probable track of a constant-acceleration
  Kalman smoother driven by white jerk of spectral density ``q``. Each sample's noise in
  metres comes from the road one pixel covers there, and Huber weights (iteratively
  reweighted) let a front that stalls for a moment and then catches up, or leaps onto
  clutter, bend the curve less than it would bend a least-squares fit.

Results are capped to physically plausible values for road vehicles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solveh_banded
from scipy.signal import savgol_filter

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class KinematicsParams:
    """Smoothing settings and physical caps.

    Attributes
    ----------
    window_s : float
        Savitzky–Golay window length in seconds (:func:`smooth_kinematics`).
    polyorder : int
        Polynomial order of the local fit (2 keeps acceleration).
    max_speed_mps : float
        Speeds are clipped to ``[0, max_speed_mps]`` (70 m/s = 252 km/h).
    max_accel_mps2 : float
        Tangential accelerations are clipped to ``±max_accel_mps2``.
    noise_px : float
        :func:`path_kinematics`: a measured sample's noise in pixels of the tracked front;
        times the road one pixel covers there, it is the sample's noise in metres.
    min_noise_m : float
        Floor of a sample's noise in metres (the road under a near pixel is a few mm).
    jerk_psd : float
        Spectral density ``q`` (m²/s⁵) of the white jerk the path smoother expects: larger
        follows the samples more closely, smaller is smoother.
    huber_k : float
        Residuals beyond ``huber_k`` noises get the weight ``huber_k / |r|`` (Huber).
    inferred_weight : float
        Weight of a sample whose front was not measured (bridged, extrapolated, in rows the
        engine rebuilt, or replaced by its output cleaning), against a measured one: next
        to none, so the fit bridges such stretches by the motion measured around them.
    head_weight : float
        Weight of the inferred samples *before* a track's first measured one (its head, which
        the engine extrapolates back to the entry at the first measured speed): next to none,
        so the fit carries the measured motion back through the head instead of reporting
        the extrapolation's constant speed. A car first measured while it accelerates away
        from a queue was slower in its head.
    iterations : int
        Rounds of the reweighted fit.
    """

    window_s: float = 1.0
    polyorder: int = 2
    max_speed_mps: float = 70.0
    max_accel_mps2: float = 10.0
    noise_px: float = 0.5
    min_noise_m: float = 0.01
    jerk_psd: float = 0.03
    huber_k: float = 1.0
    inferred_weight: float = 0.001
    head_weight: float = 0.001
    iterations: int = 5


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
        A window per sample (seconds) instead of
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


def _jerk_band(t: FloatArray) -> FloatArray:
    """The jerk penalty ``Σ_j h_j · f‴_j²`` as a banded matrix (upper form, 3 bands).

    ``f‴_j`` is the third divided difference (times 3!) over samples ``j..j+3`` and ``h_j``
    their mean spacing, so dropped frames are handled; with a uniform step ``dt`` the
    penalty is ``Σ (Δ³z)² / dt⁵``.
    """
    n = t.size
    m = n - 3
    j = np.arange(m)
    coef = np.empty((m, 4))
    for k in range(4):
        prod = np.ones(m)
        for i in range(4):
            if i != k:
                prod *= t[j + k] - t[j + i]
        coef[:, k] = 6.0 / prod
    w = coef * np.sqrt((t[3:] - t[:-3]) / 3.0)[:, None]
    band = np.zeros((4, n))
    # (MᵀM)[a, a + d] = Σ_j w[j, a − j] · w[j, a + d − j], stored at band[3 − d, a + d]
    for d in range(4):
        for k in range(4 - d):
            np.add.at(band[3 - d], j + k + d, w[:, k] * w[:, k + d])
    return band


def path_kinematics(
    time_s: ArrayLike,
    distance_m: ArrayLike,
    m_per_px: ArrayLike | None = None,
    measured: ArrayLike | None = None,
    params: KinematicsParams | None = None,
) -> dict[str, FloatArray]:
    """Speed and acceleration of a vehicle along a known path, from its distance driven.

    A robust smoothing spline (see the module's notes): weighted least squares plus the jerk
    penalty, reweighted with Huber weights ``params.iterations`` times. A sample's noise is
    ``noise_px × m_per_px`` metres (at least ``min_noise_m``), so far samples, where a pixel
    covers more road, count less; samples not ``measured`` get ``inferred_weight``, and those
    before the first measured one (the head) ``head_weight``.

    Parameters
    ----------
    time_s : array_like, shape (N,)
        Sample times in seconds (strictly increasing after NaN removal).
    distance_m : array_like, shape (N,)
        Distance along the path in metres (any origin). NaN rows are ignored and reported
        as NaN.
    m_per_px : array_like, shape (N,), optional
        Metres of road one pixel of the tracked front covers at each sample; without it
        every sample's noise is ``min_noise_m``.
    measured : array_like of bool, shape (N,), optional
        False where the front was inferred; all measured when omitted.
    params : KinematicsParams, optional

    Returns
    -------
    dict
        ``distance_m`` (smoothed), ``speed_mps`` (≥ 0) and ``accel_mps2`` (signed), each
        shape (N,).

    Raises
    ------
    ValueError
        When shapes disagree or valid times are not increasing.
    """
    p = params or KinematicsParams()
    t = np.asarray(time_s, dtype=float).ravel()
    D = np.asarray(distance_m, dtype=float).ravel()
    n = t.size
    mpp = np.full(n, np.nan) if m_per_px is None else np.asarray(m_per_px, dtype=float).ravel()
    meas = np.ones(n, bool) if measured is None else np.asarray(measured, dtype=bool).ravel()
    if D.size != n or mpp.size != n or meas.size != n:
        raise ValueError(
            f"time_s has {n} samples but distance_m, m_per_px, measured have "
            f"{D.size}, {mpp.size}, {meas.size}"
        )
    out = {k: np.full(n, np.nan) for k in ("distance_m", "speed_mps", "accel_mps2")}
    idx = np.flatnonzero(np.isfinite(t) & np.isfinite(D))
    if idx.size == 0:
        return out
    tv, Dv = t[idx], D[idx]
    if np.any(np.diff(tv) <= 0):
        raise ValueError("time_s must be strictly increasing")
    if idx.size < 5:  # too short for the spline: plain differences
        z = Dv.copy()
        v = np.gradient(Dv, tv) if idx.size > 1 else np.zeros(1)
        a = np.gradient(v, tv) if idx.size > 2 else np.zeros_like(v)
    else:
        sig = np.maximum(np.where(np.isfinite(mpp[idx]), mpp[idx] * p.noise_px, 0.0),
                         p.min_noise_m)  # fmt: skip
        mv = meas[idx]
        w0 = np.where(mv, 1.0, p.inferred_weight)
        if mv.any():
            w0[: int(np.argmax(mv))] = p.head_weight  # the head, before the first measurement
        w0 = w0 / sig**2
        band = _jerk_band(tv) / p.jerk_psd
        w = w0
        z = Dv
        for _ in range(max(1, p.iterations)):
            ab = band.copy()
            ab[3] += w
            z = solveh_banded(ab, w * Dv, check_finite=False)
            r = np.abs(Dv - z) / sig
            w = w0 * np.minimum(1.0, p.huber_k / np.maximum(r, 1e-12))
        v = np.gradient(z, tv)
        a = np.gradient(v, tv)
    out["distance_m"][idx] = z
    out["speed_mps"][idx] = np.clip(v, 0.0, p.max_speed_mps)
    out["accel_mps2"][idx] = np.clip(a, -p.max_accel_mps2, p.max_accel_mps2)
    return out


__all__ = ["KinematicsParams", "path_kinematics", "smooth_kinematics"]
