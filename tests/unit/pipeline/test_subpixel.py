"""Sub-pixel fronts: measured fronts moved onto the grey-level edge next to them."""

from __future__ import annotations

import math

import numpy as np

from pipeline.config import EngineParams
from pipeline.engine import ScanlineEngine
from pipeline.scanline import make_scanline
from pipeline.strands import FRONT_LEAD_PX, subpixel_fronts

FPS = 30.0


def _edge_profile(length: int, edge: float, car: float, road: float, blur: float) -> np.ndarray:
    """Grey levels of rows ``0..length-1``: a vehicle up to ``edge`` (its leading edge, a
    fraction of a row), the road beyond, the boundary blurred by a Gaussian of ``blur`` rows."""
    r = np.arange(length, dtype=np.float64)
    phi = 0.5 * (1.0 + np.vectorize(math.erf)((edge - r) / (blur * math.sqrt(2.0))))
    return np.asarray(road + (car - road) * phi, dtype=np.float64)


def test_a_blurred_edge_is_found_to_a_tenth_of_a_row() -> None:
    length = 80
    arclen = np.arange(length, dtype=np.float64)
    edges = np.array([30.0, 30.25, 30.5, 30.8, 41.1, 52.65])
    cols = np.arange(edges.size, dtype=np.int64)
    grey = np.stack(
        [_edge_profile(length, e, 40.0, 120.0, 1.1) for e in edges], axis=1
    ).astype(np.uint8)
    for start in (-1.8, -1.0, 0.0, 0.7, 1.9):  # where the mask's run ended, around the edge
        s = edges + FRONT_LEAD_PX + start
        out = subpixel_fronts(grey, cols, s, arclen)
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(out - FRONT_LEAD_PX, edges, atol=0.12)


def test_light_vehicles_and_diagonal_scanlines() -> None:
    # a light car on a dark road; the scanline's rows 1.4 px of arclength apart (a diagonal)
    length = 60
    arclen = np.arange(length, dtype=np.float64) * math.sqrt(2.0)
    edge_row = 23.4
    grey = _edge_profile(length, edge_row, 220.0, 70.0, 1.0)[:, None].astype(np.uint8)
    s_true = edge_row * math.sqrt(2.0) + FRONT_LEAD_PX
    out = subpixel_fronts(grey, np.array([0]), np.array([s_true + 1.5]), arclen)
    assert abs(out[0] - s_true) < 0.2


def test_weak_edges_and_fronts_at_the_ends_are_left_alone() -> None:
    length = 50
    arclen = np.arange(length, dtype=np.float64)
    flat = _edge_profile(length, 25.0, 118.0, 120.0, 1.0)[:, None].astype(np.uint8)
    out = subpixel_fronts(flat, np.array([0]), np.array([25.0 + FRONT_LEAD_PX]), arclen)
    assert np.isnan(out[0])  # a step of 2 grey levels: no edge to trust
    strong = _edge_profile(length, 25.0, 40.0, 120.0, 1.0)[:, None].astype(np.uint8)
    near_ends = np.array([1.0, 48.0]) + FRONT_LEAD_PX
    assert np.isnan(subpixel_fronts(strong, np.array([0, 0]), near_ends, arclen)).all()
    empty = subpixel_fronts(strong, np.zeros(0, dtype=np.int64), np.zeros(0), arclen)
    assert empty.shape == (0,)
    unknown = subpixel_fronts(strong, np.array([0, 5]), np.array([np.nan, 26.0]), arclen)
    assert np.isnan(unknown).all()  # no front, and a column outside the map


def _moving_car(length: int, n_frames: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """An STmap of one dark car whose blurred leading edge creeps along at 0.37 rows per
    frame (the far field: a row is half a metre), on a textured road with sensor noise."""
    rng = np.random.default_rng(seed)
    road = 125.0 + 6.0 * np.sin(np.arange(length) / 5.0)
    edge = 20.0 + 0.37 * np.arange(n_frames)
    img = np.empty((length, n_frames))
    r = np.arange(length, dtype=np.float64)
    erf = np.vectorize(math.erf)
    for t in range(n_frames):
        body = 0.5 * (1.0 + erf((edge[t] - r) / (1.2 * math.sqrt(2.0))))
        rear = 0.5 * (1.0 + erf((r - (edge[t] - 16.0)) / (1.2 * math.sqrt(2.0))))
        w = body * rear
        img[:, t] = road * (1.0 - w) + 45.0 * w
    img += rng.normal(0.0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), edge


def _fronts(stmap: np.ndarray, params: EngineParams) -> tuple[np.ndarray, np.ndarray]:
    length = stmap.shape[0]
    eng = ScanlineEngine([make_scanline("a", [[0, 0], [length - 1, 0]])], FPS, None, params)
    for t in range(stmap.shape[1]):
        eng.push(np.ascontiguousarray(stmap[:, t]))
    tracks = eng.finish()
    assert len(tracks) == 1
    t = tracks[0]
    return t.frames[t.det], t.s_px[t.det]


def test_the_engine_reports_measured_fronts_on_the_sub_pixel_edge() -> None:
    stmap, edge = _moving_car(160, 340, seed=3)
    err = {}
    for on in (True, False):
        frames, s = _fronts(stmap, EngineParams(subpixel_fronts=on))
        sel = (s > 30) & (s < 140)  # inside the scanline, away from the entry's head
        assert sel.sum() > 100
        d = s[sel] - FRONT_LEAD_PX - edge[frames[sel]]
        err[on] = d - np.median(d)  # a constant offset does not change a speed
    spread_on = float(np.percentile(np.abs(err[True]), 90))
    spread_off = float(np.percentile(np.abs(err[False]), 90))
    assert spread_on < 0.35
    assert spread_on < 0.6 * spread_off
