"""The engine on synthetic STmaps and frames with known ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import EngineParams
from pipeline.engine import EngineTrack, ScanlineEngine
from pipeline.errors import ParamsError, ScanlineError
from pipeline.render import render_stmap
from pipeline.scanline import make_scanline

FPS = 30.0


def simulate(
    length: int, n_frames: int, seed: int, red: tuple[tuple[int, int], ...], stop_row: int
) -> tuple[np.ndarray, list[tuple[int | None, int | None]], np.ndarray]:
    """A signalised lane seen along its scanline.

    Car following with a queue at a red light, lane markings (static rows), cast shadows
    behind the vehicles, crossing traffic during red, sensor noise and illumination drift.

    Returns
    -------
    stmap : ndarray of uint8, shape (length, n_frames)
    truth : list of (entry frame, exit frame) per vehicle
    front : ndarray of float, shape (n_vehicles, n_frames), NaN when absent
    """
    rng = np.random.default_rng(seed)
    arrivals: list[int] = []
    t_arr = 10
    while t_arr < n_frames - 100:
        arrivals.append(t_arr)
        t_arr += int(rng.exponential(2.5 * FPS)) + 25
    n = len(arrivals)
    v0 = rng.uniform(2.0, 5.0, n)
    vlen = rng.integers(18, 40, n)
    colour = np.where(rng.random(n) < 0.5, rng.uniform(20, 70, n), rng.uniform(150, 230, n))
    front = np.full((n, n_frames), np.nan)
    pos = np.full(n, -1.0)
    vel = np.zeros(n)
    for t in range(n_frames):
        is_red = any(a <= t < b for a, b in red)
        for i in range(n):
            if t < arrivals[i] or pos[i] > length + 60:
                continue
            if np.isnan(front[i, t - 1]) if t else True:
                if pos[i] < 0 and vel[i] == 0:
                    pos[i], vel[i] = -2 * v0[i], v0[i]
            limit = stop_row if (is_red and pos[i] <= stop_row) else np.inf
            if i > 0 and pos[i - 1] <= length + 60:
                limit = min(limit, pos[i - 1] - vlen[i - 1] - 6)
            vt = min(v0[i], max(0.0, (limit - pos[i]) / 12.0))
            vel[i] = max(0.0, vel[i] + np.clip(vt - vel[i], -0.3, 0.08))
            pos[i] = min(pos[i] + vel[i], max(limit, pos[i]))
            front[i, t] = pos[i]
    base = 105 + 12 * np.sin(np.arange(length) / 7.0) + rng.normal(0, 4, length)
    img = np.repeat(base[:, None], n_frames, axis=1) + 8 * np.sin(np.arange(n_frames) / 900.0)
    img[60:64] = 215  # lane markings
    img[200:206] = 215
    for i in range(n):
        for tf in np.flatnonzero(np.isfinite(front[i])):
            t = int(tf)
            f = front[i, t]
            a = int(max(0, np.floor(f - vlen[i])))
            b = int(min(length, np.floor(f) + 1))
            if b <= a:
                continue
            k = np.arange(a, b) - (f - vlen[i])
            img[a:b, t] = colour[i] + 15 * np.sin(k * 0.7 + i)
            img[max(0, a - 10) : a, t] *= 0.6  # cast shadow
    for a, b in red:  # crossing traffic over the scanline
        tc = a + 60
        while tc < b - 60:
            w = int(rng.integers(30, 60))
            img[stop_row + 25 : stop_row + 60, tc : tc + w] = rng.uniform(30, 230)
            tc += w + int(rng.integers(40, 120))
    img += rng.normal(0, 3, img.shape)
    truth: list[tuple[int | None, int | None]] = []
    for i in range(n):
        fin = np.isfinite(front[i])
        ent = np.flatnonzero(fin & (front[i] >= 0))
        ex = np.flatnonzero(fin & (front[i] >= length - 1))
        truth.append((int(ent[0]) if ent.size else None, int(ex[0]) if ex.size else None))
    return np.clip(img, 0, 255).astype(np.uint8), truth, front


def run_stmap(
    stmap: np.ndarray, params: EngineParams | None = None
) -> tuple[ScanlineEngine, list[EngineTrack]]:
    length = stmap.shape[0]
    eng = ScanlineEngine([make_scanline("a", [[0, 0], [length - 1, 0]])], FPS, None, params)
    for t in range(stmap.shape[1]):
        eng.push(np.ascontiguousarray(stmap[:, t]))
    return eng, eng.finish()


def matched(truth_times: list[int], det_times: list[int], tol: float) -> int:
    used = [False] * len(det_times)
    m = 0
    for x in sorted(truth_times):
        cands = [
            (abs(y - x), j) for j, y in enumerate(det_times) if not used[j] and abs(y - x) <= tol
        ]
        if cands:
            used[min(cands)[1]] = True
            m += 1
    return m


@pytest.fixture(scope="module")
def queue_scene() -> tuple[
    np.ndarray, list[tuple[int | None, int | None]], np.ndarray, list[EngineTrack]
]:
    st, truth, front = simulate(400, 2700, seed=11, red=((300, 1500),), stop_row=260)
    _, tracks = run_stmap(st)
    return st, truth, front, tracks


def test_counts_and_entry_exit_times_on_a_signalised_queue(queue_scene) -> None:  # type: ignore[no-untyped-def]
    st, truth, _front, tracks = queue_scene
    length = st.shape[0]
    n_truth = sum(1 for e, _ in truth if e is not None)
    assert n_truth >= 20
    assert abs(len(tracks) - n_truth) / n_truth <= 0.1
    entries = [int(t.frames[0]) for t in tracks if t.rows[0] <= 2]
    exits = [int(t.frames[np.argmax(t.rows >= length - 1 - 3)]) for t in tracks if t.exited]
    tol = 0.5 * FPS
    m_in = matched([e for e, _ in truth if e is not None], entries, tol)
    m_out = matched([x for _, x in truth if x is not None], exits, tol)
    n_out = sum(1 for _, x in truth if x is not None)
    assert (m_in + m_out) / (n_truth + n_out) >= 0.8


def test_trajectories_are_monotone_and_follow_the_front(queue_scene) -> None:  # type: ignore[no-untyped-def]
    _st, _truth, front, tracks = queue_scene
    errs = []
    for t in tracks:
        assert np.all(np.diff(t.rows) >= 0) and np.all(np.diff(t.frames) == 1)
        assert np.all(np.diff(t.s_px) >= 0)
        # nearest true vehicle over the track's frames
        f = front[:, t.frames]
        d = np.abs(f - t.rows[None, :])
        ok = np.isfinite(d).any(axis=1)
        errs.append(np.nanmedian(d[ok], axis=1).min())
    assert np.median(errs) <= 4.0


def test_vehicles_waiting_through_a_40s_red_survive(queue_scene) -> None:  # type: ignore[no-untyped-def]
    _st, truth, front, tracks = queue_scene
    # vehicles that waited at least 30 s without moving
    waited = []
    for i in range(front.shape[0]):
        f = front[i]
        stopped = np.isfinite(f) & (np.abs(np.diff(f, prepend=np.nan)) < 0.05) & (f > 0)
        if stopped.sum() >= 30 * FPS and truth[i][1] is not None:
            waited.append(i)
    assert len(waited) >= 3
    for i in waited:
        stop_frames = np.flatnonzero(
            np.isfinite(front[i]) & (np.abs(np.diff(front[i], prepend=np.nan)) < 0.05)
        )
        mid = int(np.median(stop_frames))
        pos = front[i, mid]
        cover = [
            t
            for t in tracks
            if t.frames[0] <= mid <= t.frames[-1] and abs(t.rows[mid - t.frames[0]] - pos) <= 12
        ]
        assert cover, f"vehicle {i} waiting at row {pos:.0f} around frame {mid} was lost"
        tr = cover[0]
        assert tr.exited  # and the same track carries it out after the red


def test_short_windows_give_the_same_result_with_bounded_memory() -> None:
    st, truth, _front = simulate(300, 1500, seed=5, red=((200, 800),), stop_row=200)
    eng_long, long_tracks = run_stmap(st, EngineParams(window_s=120))
    eng_short, short_tracks = run_stmap(st, EngineParams(window_s=10))
    assert eng_short.windows >= 5
    assert eng_short._buf.nbytes < eng_long._buf.nbytes / 3
    assert abs(len(long_tracks) - len(short_tracks)) <= 1
    n_truth = sum(1 for e, _ in truth if e is not None)
    assert abs(len(short_tracks) - n_truth) <= max(2, 0.1 * n_truth)


def test_adjacent_lane_invader_is_counted_once() -> None:
    """A wide vehicle in lane A covers part of lane B's scanline: one vehicle, not two."""
    h, w, n = 40, 220, 160
    la = make_scanline("A", [[5, 12], [214, 12]])
    lb = make_scanline("B", [[5, 22], [214, 22]])
    rng = np.random.default_rng(0)
    eng = ScanlineEngine([la, lb], FPS, (w, h))
    for t in range(n):
        fr = np.clip(110 + rng.normal(0, 2, (h, w)), 0, 255).astype(np.uint8)
        fa = 3.0 * (t - 5) + 5  # lane A: wide truck, its side reaches row 23
        if t >= 5:
            fr[4:24, max(0, int(fa) - 40) : max(0, min(w, int(fa) + 1))] = 220
        fb = 2.5 * (t - 60) + 5  # lane B: a real car later
        if t >= 60:
            fr[17:28, max(0, int(fb) - 20) : max(0, min(w, int(fb) + 1))] = 40
        eng.push_frame(fr)
    tracks = eng.finish()
    per = {"A": 0, "B": 0}
    for tr in tracks:
        per[tr.scanline_id] += 1
    assert per == {"A": 1, "B": 1}
    # without de-duplication lane B reports the invader too
    eng2 = ScanlineEngine([la, lb], FPS, (w, h), EngineParams(dedup_enabled=False))
    rng = np.random.default_rng(0)
    for t in range(n):
        fr = np.clip(110 + rng.normal(0, 2, (h, w)), 0, 255).astype(np.uint8)
        fa = 3.0 * (t - 5) + 5
        if t >= 5:
            fr[4:24, max(0, int(fa) - 40) : max(0, min(w, int(fa) + 1))] = 220
        fb = 2.5 * (t - 60) + 5
        if t >= 60:
            fr[17:28, max(0, int(fb) - 20) : max(0, min(w, int(fb) + 1))] = 40
        eng2.push_frame(fr)
    assert sum(t.scanline_id == "B" for t in eng2.finish()) == 2


def test_render_draws_tracks(queue_scene) -> None:  # type: ignore[no-untyped-def]
    st, _truth, _front, tracks = queue_scene
    img = render_stmap(st[:, ::2], 2, tracks)
    assert img.shape == (st.shape[0], (st.shape[1] + 1) // 2, 3)
    colourful = (img.max(axis=2).astype(int) - img.min(axis=2)) > 60
    assert colourful.sum() > 1000


def test_engine_rejects_bad_setup() -> None:
    sl = make_scanline("a", [[0, 0], [50, 0]])
    with pytest.raises(ScanlineError):
        ScanlineEngine([], FPS)
    with pytest.raises(ScanlineError):
        ScanlineEngine([sl, sl], FPS)
    with pytest.raises(ParamsError):
        ScanlineEngine([sl], 0.0)
    with pytest.raises(ScanlineError):
        ScanlineEngine([sl], FPS, frame_size=(40, 10))
    with pytest.raises(ValueError, match="chroma_min_halfwidth"):
        EngineParams(chroma_min_halfwidth=40, chroma_max_halfwidth=20)


def test_direction_score_flags_a_scanline_drawn_against_traffic() -> None:
    st, _truth, _front = simulate(200, 600, seed=3, red=(), stop_row=150)
    eng, tracks = run_stmap(st)
    fwd = eng.direction_scores()["a"]
    assert fwd is not None and fwd > 0.5 and tracks
    eng_rev, tracks_rev = run_stmap(np.ascontiguousarray(st[::-1]))
    rev = eng_rev.direction_scores()["a"]
    assert rev is not None and rev < -0.5
    assert len(tracks_rev) < len(tracks) / 2


def test_scanline_warnings_name_the_scanline_and_the_cause() -> None:
    from jobs.process import COARSE_ENTRY_M_PER_PX, scanline_warnings

    w = scanline_warnings(
        {"a": 0.9, "b": -0.6, "c": None, "d": 0.2, "e": -0.3},
        {"a": (0.02, 0.01), "c": (COARSE_ENTRY_M_PER_PX, 0.05), "d": (0.75, 0.1)},
    )
    assert [(x["scanline_id"], x["code"]) for x in w] == [
        ("b", "against_traffic"), ("c", "coarse_entry"), ("d", "coarse_entry")]  # fmt: skip
    assert "0.75 m" in w[2]["message"] and "6 px" in w[2]["message"]
    # a slightly negative score is not evidence (crossing traffic sweeps some scanlines)
    assert scanline_warnings({"a": 0.0, "e": -0.3}, {}) == []


def test_isotonic_fit_is_monotone_least_squares() -> None:
    from pipeline.trajectory import isotonic_increasing

    y = np.array([1.0, 3.0, 2.0, 2.0, 5.0, 4.0])
    w = np.array([1.0, 1.0, 1.0, 2.0, 1.0, 3.0])
    fit = isotonic_increasing(y, w)
    assert np.all(np.diff(fit) >= 0)
    np.testing.assert_allclose(fit, [1.0, 2.25, 2.25, 2.25, 4.25, 4.25])


def test_a_car_with_the_pavements_luma_is_found_by_its_chroma() -> None:
    """Blue or red cars can match the asphalt's luma; the chroma cue still sees them."""
    rng = np.random.default_rng(3)
    length, n_frames = 300, 900
    luma = np.clip(100 + rng.normal(0, 3, (length, n_frames)), 0, 255)
    chroma = np.clip(4 + rng.normal(0, 1, (length, n_frames)), 0, 255)
    starts = (40, 260, 480, 700)
    for t0 in starts:
        for t in range(t0, n_frames):
            front = 3.0 * (t - t0)
            a, b = int(max(0, front - 30)), int(min(length, front + 1))
            if b > a:
                chroma[a:b, t] = 70 + rng.normal(0, 2, b - a)  # luma stays the pavement's
    lu, ch = luma.astype(np.uint8), chroma.astype(np.uint8)

    def run(params: EngineParams) -> list[EngineTrack]:
        eng = ScanlineEngine([make_scanline("a", [[0, 0], [length - 1, 0]])], FPS, None, params)
        assert eng.channels == (2 if params.chroma else 1)
        for t in range(n_frames):
            eng.push(np.ascontiguousarray(np.concatenate([lu[:, t], ch[:, t]])[: eng.channels * length]))
        return eng.finish()

    assert run(EngineParams(chroma=False)) == []
    tracks = run(EngineParams())
    assert len(tracks) == len(starts)
    for tr, t0 in zip(sorted(tracks, key=lambda x: int(x.frames[0])), starts, strict=True):
        # entry at frame t0, within a few frames; the front follows 3 px / frame
        entry = float(np.interp(0.5, tr.s_px, tr.frames))
        assert abs(entry - t0) <= 3
        mid = (tr.frames > t0 + 20) & (tr.frames < t0 + 80)
        assert np.median(np.abs(tr.s_px[mid] - 3.0 * (tr.frames[mid] - t0))) <= 3


def test_luma_only_samples_are_accepted_by_a_chroma_engine() -> None:
    eng = ScanlineEngine([make_scanline("a", [[0, 0], [99, 0]])], FPS)
    assert eng.channels == 2
    eng.push(np.zeros(100, np.uint8))  # a grey source: chroma cue zero
    eng.push(np.zeros(200, np.uint8))
    with pytest.raises(ValueError, match="samples per frame"):
        eng.push(np.zeros(150, np.uint8))
