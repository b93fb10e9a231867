"""Strand features, fusion, crossing removal and column runs."""

from __future__ import annotations

import numpy as np

from pipeline.strands import background_mask, clean_blobs, column_runs, fuse, time_difference


def test_time_difference_equation_2() -> None:
    g = np.full((3, 12), 100, np.uint8)
    g[0, 6] = 120  # differs from t-2 and t+2 by 20
    g[1, 5:9] = 130  # a 4-frame plateau: never differs from both t-2 and t+2
    g[2, 6] = 109  # below thrld
    d = time_difference(g, dt=2, thrld=10)
    assert d[0].tolist() == [i == 6 for i in range(12)]
    assert not d[1].any() and not d[2].any()
    assert not time_difference(g[:, :4], 2, 10).any()


def test_background_mask_uses_row_band() -> None:
    g = np.array([[100, 150, 50], [200, 210, 90]], np.uint8)
    m = background_mask(g, np.array([90, 195]), np.array([120, 215]))
    assert m.tolist() == [[True, False, False], [True, True, False]]


def _strand_mask(rows: int = 200, cols: int = 300) -> np.ndarray:
    m = np.zeros((rows, cols), np.uint8)
    for t in range(20, 120):  # vehicle moving 2 px/frame, 25 px long
        f = 2 * (t - 20)
        m[max(0, f - 25) : min(rows, f + 1), t] = 255
    m[120:150, 200:240] = 255  # crossing vehicle: 30 rows for 40 frames, no progress
    return m


def test_clean_blobs_removes_crossing_keeps_strand() -> None:
    m = _strand_mask()
    m[50:52, 250:290] = 255  # thin static line
    m[10:13, 280:283] = 255  # speck
    out, rep = clean_blobs(m, 30, 120, 10.0, 100, protect_left=False, protect_right=False)
    assert rep.crossing == 1
    assert not out[120:150, 200:240].any()
    assert not out[50:52, 250:290].any() and not out[10:13, 280:283].any()
    np.testing.assert_array_equal(out[:, :150], m[:, :150])


def test_crossing_at_the_first_point_is_removed_a_vehicle_coming_in_is_not() -> None:
    rows, cols = 200, 300
    m = np.zeros((rows, cols), np.uint8)
    # traffic crossing near the first point: rows 0-110 at once for 30 frames, a pointed
    # front that rises and falls (a tall vehicle seen in perspective)
    for k, t in enumerate(range(40, 70)):
        m[0 : 100 + min(k, 29 - k), t] = 255
    # a vehicle coming in through the first point, then waiting (short, little progress)
    for k, t in enumerate(range(150, 180)):
        m[0 : min(4 + k, 12), t] = 255
    # a vehicle driving in along the scanline
    for t in range(200, 300):
        m[0 : min(rows, 2 * (t - 200) + 1), t] = 255
    # a vehicle driving out through the first point (a scanline drawn against the traffic)
    for k, t in enumerate(range(100, 130)):
        m[0 : max(1, 110 - 4 * k), t] = 255
    out, rep = clean_blobs(m, 10, 120, 12.0, 100, protect_left=False, protect_right=False,
                           deep_rows=30)  # fmt: skip
    assert rep.crossing == 1
    assert not out[:, 40:70].any()
    np.testing.assert_array_equal(out[:, 100:], m[:, 100:])
    # without deep_rows (the old rule) a blob at the first point is never a crossing
    _, rep0 = clean_blobs(m, 10, 120, 12.0, 100, protect_left=False, protect_right=False)
    assert rep0.crossing == 0


def test_crossing_at_window_border_is_kept_when_duration_unknown() -> None:
    m = np.zeros((100, 50), np.uint8)
    m[40:70, 30:50] = 255
    out, rep = clean_blobs(m, 10, 60, 10.0, 80, protect_left=True, protect_right=True)
    assert rep.crossing == 0 and out[40:70, 30:50].all()


def test_fuse_fills_cracks_and_drops_isolated_edges() -> None:
    colour = np.zeros((100, 60), bool)
    colour[10:20, 10:50] = True
    colour[24:34, 10:50] = True  # same vehicle, 4-row crack (dark windscreen)
    motion = np.zeros_like(colour)
    edges = np.zeros((100, 60), np.uint8)
    edges[80, :] = 255  # a static edge far from any strand
    m = fuse(colour, motion, edges, close_rows=9)
    assert m[10:34, 12:48].all()
    assert not m[78:83].any()


def test_column_runs() -> None:
    m = np.zeros((10, 3), np.uint8)
    m[2:5, 0] = 1
    m[7:10, 0] = 1
    m[0, 2] = 1
    col, st, en = column_runs(m)
    assert col.tolist() == [0, 0, 2]
    assert st.tolist() == [2, 7, 0] and en.tolist() == [4, 9, 0]
    col, st, en = column_runs(m, min_len=2)
    assert col.tolist() == [0, 0]


def test_masks_match_the_definitions_on_random_stmaps() -> None:
    """The uint8 fast paths equal the plain int16 formulas, bands off the 0..255 range included."""
    rng = np.random.default_rng(0)
    g = rng.integers(0, 256, (120, 400)).astype(np.uint8)
    gi = g.astype(np.int16)
    for _ in range(20):
        t1 = rng.integers(-20, 270, 120)
        t2 = t1 + rng.integers(-30, 80, 120)
        ref = (gi >= t1[:, None]) & (gi <= t2[:, None])
        assert np.array_equal(background_mask(g, t1, t2), ref)
    for dt in (1, 2, 3):
        for thr in (1, 10, 40):
            n = g.shape[1]
            c = gi[:, dt : n - dt]
            ref = np.zeros(g.shape, dtype=bool)
            ref[:, dt : n - dt] = (np.abs(c - gi[:, : n - 2 * dt]) >= thr) & (
                np.abs(c - gi[:, 2 * dt :]) >= thr
            )
            assert np.array_equal(time_difference(g, dt, thr), ref)


def test_column_runs_match_a_per_column_scan_on_random_masks() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        m = rng.random((int(rng.integers(1, 40)), int(rng.integers(1, 30)))) < rng.random()
        want: list[tuple[int, int, int]] = []
        for c in range(m.shape[1]):
            r = 0
            while r < m.shape[0]:
                if m[r, c]:
                    r1 = r
                    while r1 + 1 < m.shape[0] and m[r1 + 1, c]:
                        r1 += 1
                    want.append((c, r, r1))
                    r = r1 + 1
                else:
                    r += 1
        col, st, en = column_runs(m.astype(np.uint8) * 255)
        assert list(zip(col.tolist(), st.tolist(), en.tolist(), strict=True)) == want
        assert col.dtype == st.dtype == en.dtype == np.int64
