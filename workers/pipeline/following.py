"""Entries of followers from their leader's trajectory (Newell's car-following model).

A vehicle first seen inside the scanline (its strand merged with the queue or platoon it came
in with) has no measured entry. When it follows a vehicle of its own lane, Newell's simplified
car-following model (Newell 2002, "A simplified car-following theory: a lower order model")
gives the missing part: the follower's trajectory is the leader's, shifted by a wave travel
time ``tau`` and a jam spacing ``d``,

    x_F(t) = x_L(t - tau) - d,

so the follower passed every position ``x`` ``tau`` after the leader passed ``x + d``; it
entered (``x = 0``) at ``t_L(d) + tau``. ``tau`` and ``d`` are fitted on the follower's own
measured moving samples, and the head is accepted only when the fit is tight and the shift is
one of car-following (not of a signal cycle between two vehicles that never met).

Positions are along the road (metres on the ground when calibrated, else scanline pixels), so
the spacing does not shrink with perspective.

Pure functions on arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


@dataclass(frozen=True)
class NewellFit:
    """A follower's shift against its leader.

    Attributes
    ----------
    tau : float
        Wave travel time (frames).
    d : float
        Spacing (position units).
    spread : float
        Median absolute deviation of the per-sample shift (frames).
    entry : float
        Fractional frame at which the follower reached position 0.
    """

    tau: float
    d: float
    spread: float
    entry: float


def first_passage(frames: I64, pos: F64, x: F64) -> F64:
    """Fractional frame at which a non-decreasing trajectory first reaches each ``x``.

    NaN where ``x`` lies outside the positions the trajectory covers.
    """
    pos = np.maximum.accumulate(np.asarray(pos, dtype=np.float64))
    f = np.asarray(frames, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    out = np.full(x.shape, np.nan)
    if pos.size < 2:
        return out
    ok = (x >= pos[0]) & (x <= pos[-1])
    xs = x[ok]
    # the first sample at or beyond x, and the one before it (the end of a wait, not its start)
    i = np.searchsorted(pos, xs, side="left")
    i0 = np.maximum(i - 1, 0)
    dx = pos[i] - pos[i0]
    w = np.where(dx > 0, (xs - pos[i0]) / np.where(dx > 0, dx, 1.0), 1.0)
    out[ok] = f[i0] + w * (f[i] - f[i0])
    return out


def fit_newell(
    lead_frames: I64,
    lead_pos: F64,
    fol_frames: I64,
    fol_pos: F64,
    fps: float,
    *,
    d_max: float,
    d_step: float,
    tau_range_s: tuple[float, float] = (0.3, 4.0),
    max_spread_s: float = 0.2,
    min_samples: int = 8,
) -> NewellFit | None:
    """Fit Newell's shift of a follower's measured moving samples against its leader.

    Parameters
    ----------
    lead_frames, lead_pos : ndarray, shape (N,)
        Leader trajectory (non-decreasing positions).
    fol_frames, fol_pos : ndarray, shape (M,)
        Follower samples to fit on (measured, moving).
    fps : float
    d_max, d_step : float
        Spacings tried: ``d_step, 2 d_step, …, d_max`` (position units).
    tau_range_s : (float, float)
        Accepted wave travel times (seconds).
    max_spread_s : float
        Largest accepted median absolute deviation of the per-sample shift (seconds).
    min_samples : int
        Fewest follower samples with a defined leader passage.

    Returns
    -------
    NewellFit or None
        None when no spacing gives a tight fit with a car-following shift, or when the leader
        was never observed at the follower's entry spacing.
    """
    if fol_frames.size < min_samples or d_max < d_step:
        return None
    ds = np.arange(d_step, d_max + 1e-9, d_step)
    x = fol_pos[None, :] + ds[:, None]
    t_lead = first_passage(lead_frames, lead_pos, x)
    res = fol_frames[None, :].astype(np.float64) - t_lead
    valid = np.isfinite(res)
    n_ok = valid.sum(axis=1)
    enough = n_ok >= max(min_samples, 0.6 * fol_frames.size)
    if not enough.any():
        return None
    res, ds, n_ok = res[enough], ds[enough], n_ok[enough]
    tau = _row_medians(res, n_ok)
    spread = _row_medians(np.abs(res - tau[:, None]), n_ok)
    ok = (tau >= tau_range_s[0] * fps) & (tau <= tau_range_s[1] * fps)
    ok &= spread <= max_spread_s * fps
    t_d = first_passage(lead_frames, lead_pos, ds)
    ok &= np.isfinite(t_d)
    if not ok.any():
        return None
    i = int(np.flatnonzero(ok)[np.argmin(spread[ok])])
    return NewellFit(
        tau=float(tau[i]), d=float(ds[i]), spread=float(spread[i]), entry=float(t_d[i] + tau[i])
    )


def _row_medians(a: F64, n: npt.NDArray[np.intp]) -> F64:
    """Median of each row's ``n`` finite values (NaNs sort last; faster than nanmedian)."""
    srt = np.sort(a, axis=1)
    lo = ((n - 1) // 2)[:, None]
    hi = (n // 2)[:, None]
    return 0.5 * (np.take_along_axis(srt, lo, 1)[:, 0] + np.take_along_axis(srt, hi, 1)[:, 0])


def newell_head(
    lead_frames: I64, lead_pos: F64, fit: NewellFit, until: int, cap: float
) -> tuple[I64, F64]:
    """The follower's positions from its entry up to (not including) frame ``until``.

    Positions are ``x_L(t - tau) - d``, clipped to ``[0, cap]`` and made non-decreasing; the
    first frame is the last whole frame at or before the entry (position 0).
    """
    f0 = int(np.floor(fit.entry))
    if f0 >= until:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    fr = np.arange(f0, until, dtype=np.int64)
    pos = np.interp(fr - fit.tau, lead_frames.astype(np.float64), lead_pos) - fit.d
    pos[0] = 0.0
    pos = np.clip(np.maximum.accumulate(pos), 0.0, cap)
    return fr, pos
