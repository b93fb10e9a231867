"""Leading image edge → ground front point (roof parallax of receding vehicles), and leaps."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pipeline.calibration.synthetic import make_camera
from pipeline.georef import georeference_points, georeference_track
from pipeline.silhouette import VEHICLE_PROFILES, FrontModel, VehicleBox, choose_profile
from pipeline.trajectory import reject_leaps


def _camera(k1: float = 0.0):  # type: ignore[no-untyped-def]
    # 9 m pole south of a road running north, f 1100 px at 1280x720
    return make_camera(f=1100.0, size=(1280, 720), yaw=0.0, tilt=60.0, height=9.0,
                       centre_xy=(0.0, -12.0), dist=[k1, 0.0, 0.0, 0.0, 0.0])


def _polyline(cam, y0: float, y1: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    pts = np.array([[0.0, y0, 0.0], [0.0, 0.5 * (y0 + y1), 0.0], [0.0, y1, 0.0]])
    return np.asarray(cam.project(pts + cam.origin), dtype=np.float64)


def _leading_edge(cam, poly: np.ndarray, front_y: float, heading: float,  # type: ignore[no-untyped-def]
                  box: VehicleBox) -> float:
    """Brute force: farthest of dense polyline samples inside any projected box of the car."""
    return _edges(cam, poly, front_y, heading, box)[1]


def _edges(cam, poly: np.ndarray, front_y: float, heading: float,  # type: ignore[no-untyped-def]
           box: VehicleBox) -> tuple[float, float]:
    """Brute force: nearest and farthest dense polyline samples inside the car's image."""
    seg = np.diff(poly, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    s = np.arange(0.0, lens.sum(), 0.05)
    s0 = np.r_[0.0, np.cumsum(lens)]
    uv = np.column_stack([np.interp(s, s0, poly[:, 0]), np.interp(s, s0, poly[:, 1])])
    best = first = np.nan
    for b0, b0_top, b1, hw, z0, z1 in box.boxes():
        c = []
        for bb, bt in ((b0, b0_top), (b1, b1)):
            for side in (-hw, hw):
                for z, back in ((z0, bb), (z1, bt)):
                    c.append([side, front_y - heading * back, z])
        q = cam.project(np.asarray(c) + cam.origin).astype(np.float32)
        hull = cv2.convexHull(q)
        inside = [cv2.pointPolygonTest(hull, (float(a), float(b)), False) >= 0 for a, b in uv]
        if any(inside):
            best = np.nanmax([best, s[np.flatnonzero(inside)[-1]]])
            first = np.nanmin([first, s[np.flatnonzero(inside)[0]]])
    return float(first), float(best)


@pytest.mark.parametrize("k1", [0.0, -0.12, -0.3])
def test_receding_vehicle_front_is_found_under_its_roof_edge(k1: float) -> None:
    # with barrel distortion, box corners far outside the view fold back into the image
    # (the radial polynomial turns over) and must not count
    cam = _camera(k1)
    poly = _polyline(cam, 0.0, 45.0)  # traffic drives away from the camera (north)
    box = VehicleBox()
    fm = FrontModel(cam, poly, box)
    assert fm.valid
    for y in (12.0, 20.0, 30.0):
        lead = _leading_edge(cam, poly, y, 1.0, box)
        X = fm.ground_front([lead])[0] - cam.origin
        assert abs(X[1] - y) < 0.1 and abs(X[0]) < 0.05
        # the plain ray through the edge pixel lands metres beyond the car
        seg = np.diff(poly, axis=0)
        s0 = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
        uv = np.array([[np.interp(lead, s0, poly[:, 0]), np.interp(lead, s0, poly[:, 1])]])
        naive = cam.pixel_to_ground(uv)[0] - cam.origin
        assert naive[1] - y > 1.0


def test_approaching_vehicle_front_is_its_bumper() -> None:
    cam = _camera()
    poly = _polyline(cam, 45.0, 0.0)  # traffic drives towards the camera (south)
    box = VehicleBox()
    fm = FrontModel(cam, poly, box)
    for y in (30.0, 15.0):
        lead = _leading_edge(cam, poly, y, -1.0, box)
        X = fm.ground_front([lead])[0] - cam.origin
        assert abs(X[1] - y) < 0.1


def test_speeds_of_a_receding_car_lose_the_parallax_bias() -> None:
    cam = _camera()
    poly = _polyline(cam, 0.0, 45.0)
    box = VehicleBox()
    fm = FrontModel(cam, poly, box)
    t = np.arange(0.0, 2.0, 1 / 30)
    ys = 10.0 + 12.0 * t  # 12 m/s
    leads = np.array([_leading_edge(cam, poly, y, 1.0, box) for y in ys[::5]])
    tt = t[::5]
    w = georeference_points(cam, tt, fm.ground_front(leads))
    seg = np.diff(poly, axis=0)
    s0 = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
    naive = georeference_track(cam, tt, np.interp(leads, s0, poly[:, 0]),
                               np.interp(leads, s0, poly[:, 1]))
    mid = slice(2, -2)
    assert np.all(np.abs(w["speed_mps"][mid] / 12.0 - 1.0) < 0.02)
    assert np.median(naive["speed_mps"][mid]) / 12.0 > 1.08
    assert np.all(np.isfinite(w["lon"])) and np.all(np.isfinite(w["lat"]))
    # the route simt process takes: the distance along the ground path, robustly smoothed
    path = fm.path_distance(leads)
    np.testing.assert_allclose(path, fm.ground_front(leads)[:, 1] - cam.origin[1], atol=1e-6)
    wp = georeference_points(cam, tt, fm.ground_front(leads), path_m=path,
                             m_per_px=fm.metres_per_px(leads))
    assert np.all(np.abs(wp["speed_mps"][mid] / 12.0 - 1.0) < 0.02)
    assert np.array_equal(wp["x"], w["x"], equal_nan=True)


def test_scanline_above_the_horizon_gives_no_model() -> None:
    cam = _camera()
    h = cam.horizon_v(640.0)
    fm = FrontModel(cam, np.array([[100.0, h - 20.0], [1200.0, h - 15.0]]))
    assert not fm.valid
    assert np.isnan(fm.ground_front([10.0])).all()


def test_leap_onto_static_clutter_is_replaced_by_a_line() -> None:
    fps = 30.0
    frames = np.arange(100, dtype=np.int64)
    truth = 0.6 * frames.astype(np.float64)
    fronts = np.round(truth)
    fronts[40:65] = np.round(truth[40]) + 15.0  # leapt onto a marking, held while catching up
    det = np.ones(100, dtype=bool)
    out, d = reject_leaps(frames, fronts, det, fps)
    assert not d[40:62].any() and d[:40].all() and d[75:].all()
    assert np.max(np.abs(out[:62] - truth[:62])) < 2.0
    assert np.array_equal(out[75:], fronts[75:])


def test_real_stops_and_catch_ups_are_kept() -> None:
    fps = 30.0
    frames = np.arange(120, dtype=np.int64)
    # brakes smoothly to a standstill at frame 60 and waits
    v = np.clip(1.2 * (1 - frames / 60.0), 0.0, None)
    smooth_stop = np.round(np.cumsum(v))
    det = np.ones(120, dtype=bool)
    out, d = reject_leaps(frames, smooth_stop, det, fps)
    assert d.all() and np.array_equal(out, smooth_stop)
    # a front that lagged on an inner edge and jumps back onto the vehicle, which drives on
    lagged = 1.0 * frames.astype(np.float64)
    lagged[30:50] -= 12.0
    out, d = reject_leaps(frames, lagged, det, fps)
    assert d.all()


def test_clean_fronts_bridges_coasted_gaps_and_stays_monotone() -> None:
    from pipeline.trajectory import clean_fronts

    frames = np.arange(60, dtype=np.int64)
    rows = np.minimum(frames * 1.0, 200.0)
    det = np.ones(60, dtype=bool)
    # coasted at the waiting leader's speed (0) while the vehicle rolled on, then measured
    rows[20:30] = 20.0
    det[20:30] = False
    out = clean_fronts(frames, rows, det, 30.0)
    assert np.allclose(out[20:30], frames[20:30])
    assert np.all(np.diff(out) >= 0)
    # without per-frame measurement flags nothing changes
    assert clean_fronts(frames, rows, np.zeros(0, dtype=bool), 30.0) is rows


def test_metres_per_pixel_grow_with_distance() -> None:
    """The road one pixel of leading edge covers: finer near the camera, coarser far away."""
    cam = _camera()
    poly = _polyline(cam, 0.0, 45.0)
    fm = FrontModel(cam, poly)
    s = np.linspace(20.0, fm.s_lead[-1] - 20.0, 8)
    mpp = fm.metres_per_px(s)
    assert np.all(np.isfinite(mpp)) and np.all(mpp > 0)
    assert np.all(np.diff(mpp) > 0)  # receding: every pixel further on covers more road
    # the same as the ground front's own step over ±1 px, in metres
    X = fm.ground_front(np.r_[s - 1.0, s + 1.0])
    step = np.linalg.norm(X[s.size:, :2] - X[: s.size, :2], axis=1) / 2.0
    assert mpp == pytest.approx(step, rel=1e-6)


def test_a_measured_front_ahead_of_the_edge_is_taken_back() -> None:
    # the engine's fronts lie FRONT_LEAD_PX ahead of the leading image edge: a model told so
    # reads them as the edge itself, and a constant offset in pixels no longer grows in metres
    from pipeline.strands import FRONT_LEAD_PX

    cam = _camera()
    poly = _polyline(cam, 0.0, 45.0)
    exact = FrontModel(cam, poly)
    led = FrontModel(cam, poly, lead_px=FRONT_LEAD_PX)
    box = VehicleBox()
    edges = np.array([_leading_edge(cam, poly, y, 1.0, box) for y in (12.0, 20.0, 30.0)])
    measured = edges + FRONT_LEAD_PX
    np.testing.assert_allclose(led.path_distance(measured), exact.path_distance(edges))
    np.testing.assert_allclose(led.ground_front(measured), exact.ground_front(edges))
    np.testing.assert_allclose(led.metres_per_px(measured), exact.metres_per_px(edges))
    # without it, the offset is worth more road the farther the car is (a speed bias)
    over = exact.path_distance(measured) - exact.path_distance(edges)
    assert np.all(over > 0) and over[-1] > over[0]


def _low_camera():  # type: ignore[no-untyped-def]
    # a shallow view (the optical axis 25° below the horizon from 11 m): the parallax of a
    # roof grows with its height, and a van's differs from a sedan's by several per cent
    return make_camera(f=800.0, size=(1280, 720), yaw=0.0, tilt=65.0, height=11.0,
                       centre_xy=(0.0, -20.0))


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_trailing_edge_gives_the_front_of_a_vehicle_of_the_models_size(direction: float) -> None:
    cam = _low_camera()
    poly = _polyline(cam, 0.0, 50.0) if direction > 0 else _polyline(cam, 50.0, 0.0)
    van = VEHICLE_PROFILES["van"]
    fm = FrontModel(cam, poly, van)
    # an approaching van's trailing edge is its roof's rear, beyond the first point at first
    for d in (12.0, 25.0, 38.0) if direction > 0 else (30.0, 38.0, 45.0):
        y = d if direction > 0 else 50.0 - d
        trail, _ = _edges(cam, poly, y, direction, van)
        assert fm.rear_path_distance([trail])[0] == pytest.approx(d, abs=0.1)
    # a rear at the first point is the strand cut there: no reading
    assert np.isnan(fm.rear_path_distance([0.0])[0])


@pytest.mark.parametrize("kind", ["sedan", "suv", "van", "truck"])
def test_the_profile_is_chosen_from_both_edges_and_the_speed_follows(kind: str) -> None:
    cam = _low_camera()
    poly = _polyline(cam, 0.0, 60.0)  # receding
    bank = [FrontModel(cam, poly, box) for box in VEHICLE_PROFILES.values()]
    box = VEHICLE_PROFILES[kind]
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 3.0, 0.1)
    ys = 15.0 + 10.0 * t  # 10 m/s
    trail, lead = np.array([_edges(cam, poly, y, 1.0, box) for y in ys]).T
    lead = lead + rng.normal(0.0, 0.3, lead.size)
    trail = trail + rng.normal(0.0, 0.3, trail.size)
    names = list(VEHICLE_PROFILES)
    k = choose_profile(bank, lead, trail, min_samples=20)
    assert names[k] == kind
    speed = np.gradient(bank[k].path_distance(lead), t)
    assert abs(np.median(speed) / 10.0 - 1.0) < 0.01
    if kind in ("van", "truck"):  # under the sedan's profile the roof's parallax shows
        sedan = np.gradient(bank[0].path_distance(lead), t)
        assert np.median(sedan) / 10.0 - 1.0 > 0.03
    # without a usable rear, or too short a drive, the nominal profile
    assert choose_profile(bank, lead, np.full(lead.size, np.nan)) == 0
    assert choose_profile(bank, lead[:20], trail[:20], min_samples=20, min_range_m=25.0) == 0


def test_a_second_leap_right_after_a_rejected_one_is_found_and_neither_counts_as_measured() -> None:
    # a vehicle at 0.7 px/frame; its front leaps onto clutter and holds, moves once, then
    # leaps again (a strand over a mast arm's filled rows, then over a stop line)
    from pipeline.trajectory import clean_track

    frames = np.arange(0, 120)
    truth = 0.7 * frames
    y = truth.copy()
    y[30:54] = 35.0
    y[54] = 40.0
    y[55:73] = 52.0
    rows, det = clean_track(frames, y, np.ones(frames.size, dtype=bool), 30.0)
    # the speed before the first leap still judges the second (not the rejected samples)
    assert not det[30:54].any() and not det[55:73].any()
    assert det[:30].all() and det[90:].all()
    assert np.abs(rows - truth).max() < 2.5
    assert np.all(np.diff(rows) >= 0)
