"""Followers' entries from their leader's trajectory (Newell's car-following shift)."""

from __future__ import annotations

import numpy as np

from pipeline.engine import EngineTrack, ScanlineEngine, follow_leaders
from pipeline.following import first_passage, fit_newell
from pipeline.scanline import make_scanline

FPS = 30.0


def _leader(n: int = 900) -> np.ndarray:
    """Rows of a stop-and-go leader: creeps in, waits 8 s, leaves accelerating."""
    t = np.arange(n, dtype=np.float64)
    v = np.where(t < 150, 0.3, np.where(t < 390, 0.0, np.minimum(3.0, 0.02 * (t - 390))))
    return np.cumsum(v) - v[0]


def _shifted(lead: np.ndarray, tau: int, d: float) -> tuple[np.ndarray, np.ndarray]:
    """Frames and rows of an exact Newell follower: x_F(t) = x_L(t - tau) - d, from its entry."""
    f = np.arange(tau, lead.size, dtype=np.int64)
    x = lead[f - tau] - d
    keep = x >= 0
    return f[keep], x[keep]


def _track(frames: np.ndarray, rows: np.ndarray, det: np.ndarray) -> EngineTrack:
    return EngineTrack(
        scanline_id="a",
        frames=frames.astype(np.int64),
        s_px=rows.astype(np.float64),
        u=np.zeros(rows.size),
        v=rows.astype(np.float64),
        rear_s_px=np.full(rows.size, np.nan),
        strength=float(rows.size),
        exited=False,
        rows=rows.astype(np.float64),
        det=det,
    )


def test_first_passage_inverts_a_monotone_trajectory_with_a_wait() -> None:
    f = np.arange(6, dtype=np.int64)
    x = np.array([0.0, 1.0, 2.0, 2.0, 2.0, 4.0])
    got = first_passage(f, x, np.array([0.5, 2.0, 3.0, 5.0]))
    assert np.allclose(got[:3], [0.5, 2.0, 4.5])  # the wait counts from its arrival
    assert np.isnan(got[3])  # never reached


def test_newell_shift_and_entry_are_recovered_from_the_follower_alone() -> None:
    lead = _leader()
    ff, fx = _shifted(lead, 50, 20.0)
    true_entry = float(ff[0])
    # the follower is only seen from row 40 on, once it leaves the wait
    seen = (fx >= 40.0) & (np.gradient(fx) > 0.1)
    fit = fit_newell(
        np.arange(lead.size, dtype=np.int64), lead, ff[seen][:120], fx[seen][:120], FPS,
        d_max=60.0, d_step=0.5,
    )  # fmt: skip
    assert fit is not None
    assert abs(fit.tau - 50) <= 1.0 and abs(fit.d - 20.0) <= 0.5
    # it entered during the leader's creep, 8 s before the wait ended
    assert abs(fit.entry - true_entry) <= 2.0


def test_a_vehicle_a_signal_cycle_behind_is_not_a_follower() -> None:
    lead = _leader()
    ff, fx = _shifted(lead, 50, 20.0)
    f_late = ff + 40 * 30  # the same shape 40 s later: not car-following
    fit = fit_newell(
        np.arange(lead.size, dtype=np.int64), lead, f_late[:200], fx[:200], FPS,
        d_max=60.0, d_step=0.5,
    )  # fmt: skip
    assert fit is None


def test_an_inconsistent_follower_gets_no_fit() -> None:
    lead = _leader()
    f = np.arange(450, 600, dtype=np.int64)
    x = 10.0 + 0.9 * (f - 450)  # constant speed while its "leader" accelerates from rest
    fit = fit_newell(np.arange(lead.size, dtype=np.int64), lead, f, x, FPS, d_max=80.0, d_step=0.5)
    assert fit is None


def test_follower_without_an_entry_gets_its_leaders_shifted_head() -> None:
    eng = ScanlineEngine([make_scanline("a", [[10, 0], [10, 399]])], FPS)
    lanes = {ln.sl.id: ln for ln in eng._lanes}
    lead = _leader()
    lf = np.arange(lead.size, dtype=np.int64)
    leader = _track(lf, lead, np.ones(lead.size, dtype=bool))
    ff, fx = _shifted(lead, 50, 20.0)
    first = int(np.flatnonzero(fx >= 40.0)[0])
    # the tracker only saw the follower from row 40 on (its strand merged with the queue)
    follower = _track(ff[first:], fx[first:], np.ones(ff.size - first, dtype=bool))
    # a second follower whose entry was already extrapolated through the first point
    extrap = _track(ff[first:] + 3, np.concatenate([[0.0], fx[first + 1 :]]), follower.det)
    out = follow_leaders([leader, follower, extrap], lanes, FPS, 4.0)
    got = out[1]
    assert got.rows[0] == 0.0 and not got.det[: first - 1].any()
    assert abs(int(got.frames[0]) - int(ff[0])) <= 2
    # the head is the leader's trajectory shifted back, monotone and joined to the measurements
    assert np.all(np.diff(got.rows) >= 0)
    k = int(np.searchsorted(got.frames, ff[first]))
    assert np.array_equal(got.rows[k:], follower.rows)
    truth = np.interp(got.frames[:k], ff, fx, left=0.0)
    assert np.abs(got.rows[:k] - truth).max() <= 1.0
    # the leader and the track that had an entry are unchanged
    assert out[0] is leader and out[2] is extrap
