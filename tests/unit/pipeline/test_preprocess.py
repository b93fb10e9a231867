"""Algorithms 1–3 on synthetic STmaps."""

from __future__ import annotations

import numpy as np

from pipeline.preprocess import (
    RowStats,
    canny_dilated,
    histogram_valleys,
    illumination_offsets,
    remove_shadows,
    replace_rows,
    row_histograms,
    segment_weights,
    smooth_levels,
    static_noise_rows,
)
from pipeline.preprocess import _spatially_consistent_peak as consistent_peak


def _road(rows: int, cols: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(110 + rng.normal(0, 3, (rows, cols)), 0, 255).astype(np.uint8)


def test_histogram_valleys_bracket_the_pavement_mode() -> None:
    g = _road(3, 2000)
    g[1, :300] = 220  # a bright vehicle in row 1 for 15 % of the time
    g[2, :300] = 30
    peak, t1, t2 = histogram_valleys(row_histograms(g), 0.08, 5, 40)
    assert np.all(np.abs(peak - 110) <= 2)
    assert np.all(t1 < 105) and np.all(t1 > 60)
    assert np.all(t2 > 115) and np.all(t2 < 160)
    inside = (g >= t1[:, None]) & (g <= t2[:, None])
    assert inside[0].mean() > 0.99
    assert not inside[1, :300].any() and not inside[2, :300].any()


def test_static_marking_is_noise_and_replaced_from_neighbours() -> None:
    g = _road(60, 600)
    g[20:23] = 230  # lane marking: a horizontal line for the whole time
    edges = canny_dilated(g, 40, 110)
    stats = RowStats(60)
    noise = static_noise_rows(edges, stats, slice(0, 600), 1.0, 0.6, min_frames=300)
    assert noise[19:24].any() and not noise[:15].any() and not noise[30:].any()
    cleaned = replace_rows(g, noise | (np.arange(60) >= 20) & (np.arange(60) < 23), 2)
    assert abs(float(cleaned[20:23].mean()) - 110) < 5


def test_stopped_vehicle_is_not_static_noise() -> None:
    """A 40 s stop judged over a 75 s horizon must not become a noise row."""
    fps = 30
    t = 40 * fps
    g = _road(60, t + 200)
    rng = np.random.default_rng(1)
    car = (60 + 30 * np.sin(np.arange(25) * 0.9))[:, None] + rng.normal(0, 2, (25, t))
    g[20:45, 100 : 100 + t] = np.clip(car, 0, 255).astype(np.uint8)
    edges = canny_dilated(g, 40, 110)
    stats = RowStats(60)
    noise = static_noise_rows(edges, stats, slice(0, g.shape[1]), 1.0, 0.6, min_frames=75 * fps)
    assert not noise.any()
    # ...while the same judgement without the horizon would flag the stopped car's rows
    stats2 = RowStats(60)
    assert static_noise_rows(edges, stats2, slice(0, g.shape[1]), 1.0, 0.6, min_frames=0).any()


def test_row_stats_accumulate_across_windows() -> None:
    g = _road(10, 100)
    g[4] = 250
    e = canny_dilated(g, 40, 110)
    stats = RowStats(10)
    for _ in range(5):
        static_noise_rows(e, stats, slice(0, 100), 1.0, 0.6, min_frames=400)
    assert stats.edge_frames == 500
    assert static_noise_rows(e, stats, slice(0, 100), 1.0, 0.6, min_frames=400)[3:6].any()


def test_shadow_removal_keeps_textured_and_very_dark_pixels() -> None:
    g = _road(40, 200)
    g[5:15, 20:60] = 70  # uniform shadow (0.64 x pavement)
    rng = np.random.default_rng(3)
    g[20:30, 20:60] = np.clip(70 + rng.normal(0, 25, (10, 40)), 0, 255).astype(np.uint8)  # textured
    g[32:38, 20:60] = 15  # black car roof: too dark for a shadow
    level = np.full(40, 110)
    out, sh = remove_shadows(g, level, 0.75 * level.astype(float), 12.0, 0.3)
    assert sh[7:13, 25:55].all()
    assert abs(float(out[7:13, 25:55].mean()) - 110) < 1
    assert sh[20:30, 20:60].mean() < 0.1
    assert not sh[33:37, 22:58].any()


def test_illumination_offsets_follow_global_drift() -> None:
    g = _road(100, 300).astype(np.float32)
    drift = np.linspace(0, 15, 300)
    g = np.clip(g + drift[None, :], 0, 255).astype(np.uint8)
    g[40:70, 100:130] = 240  # a vehicle must not bias the estimate
    off = illumination_offsets(g.astype(np.uint8), np.full(100, 110))
    assert np.abs(off - drift).max() < 3.0
    assert np.abs(off - drift).mean() < 1.0


def test_segment_weights_cap_each_constant_stretch() -> None:
    """Per row, a stretch between jumps > `jump` weighs min(1, cap / its length) per pixel."""
    rng = np.random.default_rng(5)
    g = np.repeat(rng.integers(0, 256, (7, 12)).astype(np.uint8), rng.integers(1, 9, 12), axis=1)
    w = segment_weights(g, 10, 4)
    for r in range(g.shape[0]):
        cuts = [0, *[t for t in range(1, g.shape[1]) if abs(int(g[r, t]) - int(g[r, t - 1])) > 10]]
        for a, b in zip(cuts, [*cuts[1:], g.shape[1]], strict=True):
            np.testing.assert_allclose(w[r, a:b], min(1.0, 4 / (b - a)), rtol=1e-6)


def test_consistent_peak_filters_match_scipy_ndimage() -> None:
    """The OpenCV filters reproduce scipy.ndimage's (which `simt process` no longer imports)."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d, uniform_filter1d

    def reference(h: np.ndarray, peak: np.ndarray, vote_rows: int) -> np.ndarray:
        n = h.shape[0]
        hmax = h.max(axis=1, keepdims=True)
        is_max = (h >= maximum_filter1d(h, 9, axis=1, mode="constant")) & (h >= 0.1 * hmax)
        is_max &= h > 0
        spread = gaussian_filter1d(is_max.astype(np.float64), 8.0, axis=1, mode="constant")
        votes = uniform_filter1d(spread, 2 * vote_rows + 1, axis=0, mode="nearest")
        rows = np.arange(n)
        strong = is_max & (h >= 0.25 * hmax)
        alt = np.argmax(np.where(strong, votes, -1.0), axis=1)
        switch = strong[rows, alt] & (votes[rows, alt] > 1.5 * votes[rows, peak])
        return np.where(switch & (np.abs(alt - peak) > 8), alt, peak)

    rng = np.random.default_rng(2)
    switched = 0
    for trial in range(12):
        g = _road(150, 300, trial)
        g[:, rng.integers(0, 150) :][: rng.integers(20, 150)] = rng.integers(20, 240)  # a queue
        h = smooth_levels(row_histograms(g, 2), 2.0)
        peak = np.argmax(h, axis=1)
        got = consistent_peak(h, peak, 60)
        np.testing.assert_array_equal(got, reference(h, peak, 60))
        switched += int((got != peak).sum())
    assert switched > 0  # the vote did change some rows' peak
