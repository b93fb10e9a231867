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
    static_noise_rows,
)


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
