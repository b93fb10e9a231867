"""georeference_track: pixel track → CRS → WGS84 with smoothed kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from pyproj import Transformer

from pipeline.calibration.errors import CalibrationError
from pipeline.georef import WORLD_KEYS, georeference_track, metres_per_unit, pixels_to_world
from pipeline.kinematics import KinematicsParams, smooth_kinematics


def _track(cam, t, x_of_t, y_of_t):
    X = np.column_stack([cam.origin[0] + x_of_t(t), cam.origin[1] + y_of_t(t),
                         np.full_like(t, cam.origin[2])])
    return X, cam.project(X)


def test_constant_speed_track_in_utm18(camera_factory, rng):
    cam = camera_factory(dist=[-0.1, 0.01, 0, 0, 0])
    t = np.arange(0, 4, 1 / 30)
    X, uv = _track(cam, t, lambda t: 2.0 + 0 * t, lambda t: 10.0 + 15.0 * t)
    out = georeference_track(cam.to_json(), t, uv[:, 0], uv[:, 1])
    assert set(out) == set(WORLD_KEYS)
    np.testing.assert_allclose(out["x"], X[:, 0], atol=1e-4)
    np.testing.assert_allclose(out["y"], X[:, 1], atol=1e-4)
    lon, lat = Transformer.from_crs(32618, 4326, always_xy=True).transform(X[:, 0], X[:, 1])
    np.testing.assert_allclose(out["lon"], lon, atol=1e-9)
    np.testing.assert_allclose(out["lat"], lat, atol=1e-9)
    assert 40.49 < lat[0] < 40.51 and -74.46 < lon[0] < -74.43
    np.testing.assert_allclose(out["speed_mps"], 15.0, atol=1e-6)
    np.testing.assert_allclose(out["accel_mps2"], 0.0, atol=1e-6)
    # 0.5 px pixel noise: median speed still within 1 %
    noisy = uv + rng.normal(0, 0.5, uv.shape)
    out = georeference_track(cam.to_json(), t, noisy[:, 0], noisy[:, 1])
    assert abs(np.median(out["speed_mps"]) - 15.0) < 0.15


def test_accelerating_track_and_dropped_frames(camera_factory):
    cam = camera_factory()
    t = np.arange(0, 5, 1 / 25)
    keep = np.ones(t.size, bool)
    keep[[10, 11, 40, 77]] = False  # irregular sampling
    t = t[keep]
    _, uv = _track(cam, t, lambda t: 1.0 + 0 * t, lambda t: 5.0 + 4.0 * t + 0.5 * 2.0 * t ** 2)
    out = georeference_track(cam.to_json(), t, uv[:, 0], uv[:, 1])
    np.testing.assert_allclose(out["speed_mps"], 4.0 + 2.0 * t, atol=1e-3)
    np.testing.assert_allclose(out["accel_mps2"], 2.0, atol=1e-3)


def test_unreachable_pixels_are_nan_and_caps_apply(camera_factory):
    cam = camera_factory(tilt=80.0)
    v_h = cam.horizon_v(1352.0)
    t = np.arange(0, 1, 0.1)
    u = np.full(t.size, 1352.0)
    v = np.linspace(v_h + 200, v_h + 100, t.size)
    v[3] = v_h - 20  # above the horizon
    out = georeference_track(cam.to_json(), t, u, v)
    assert np.isnan(out["x"][3]) and np.isnan(out["lon"][3]) and np.isnan(out["speed_mps"][3])
    assert np.all(np.isfinite(np.delete(out["x"], 3)))
    # positions far apart in 0.1 s → absurd speed, capped
    fast = smooth_kinematics([0, 0.1, 0.2, 0.3, 0.4], np.column_stack([[0, 50, 100, 150, 200],
                                                                        np.zeros(5)]),
                             KinematicsParams(max_speed_mps=70.0))
    assert np.all(fast["speed_mps"] <= 70.0)


def test_us_survey_feet_crs_speeds_in_metres(camera_factory):
    # NJ State Plane (ftUS): same scene expressed in feet → speeds still in m/s
    ft = 1200.0 / 3937.0
    assert metres_per_unit("EPSG:3424") == pytest.approx(ft)
    cam_m = camera_factory(crs=None)
    import cv2

    from pipeline.calibration.model import Calibration

    origin_ft = np.array([1_550_000.0, 630_000.0, 60.0])
    # camera in feet: scale translation
    cam_ft = Calibration(K=cam_m.K, dist=cam_m.dist, rvec=cam_m.rvec, tvec=cam_m.tvec / ft,
                         origin=origin_ft, crs="EPSG:3424", image_size=cam_m.image_size)
    t = np.arange(0, 3, 1 / 30)
    Xl = np.column_stack([np.full(t.size, 2.0), 10.0 + 12.0 * t, np.zeros(t.size)])
    uv, _ = cv2.projectPoints(Xl, cam_m.rvec, cam_m.tvec, cam_m.K, cam_m.dist)
    uv = uv.reshape(-1, 2)
    out = georeference_track(cam_ft.to_json(), t, uv[:, 0], uv[:, 1])
    np.testing.assert_allclose(out["y"] - origin_ft[1], Xl[:, 1] / ft, atol=1e-3)
    np.testing.assert_allclose(out["speed_mps"], 12.0, atol=1e-4)
    assert 40.0 < np.nanmean(out["lat"]) < 41.5  # NJ


def test_local_calibration_without_crs_gives_nan_lonlat(camera_factory):
    cam = camera_factory(crs=None, origin=np.zeros(3))
    w = pixels_to_world(cam.to_json(), [1352.0], [1200.0])
    assert np.isfinite(w["x"][0]) and np.isnan(w["lon"][0])
    with pytest.raises(CalibrationError, match="crs"):
        pixels_to_world(cam, [1.0], [2.0], require_crs=True)
    with pytest.raises(CalibrationError, match="time_s"):
        georeference_track(cam, [0.0, 1.0], [1.0], [2.0])


def test_synth_camera_json_is_understood():
    """The scenario generator's camera.json (CALIB.json form, UTM 18N + local origin)."""
    synth = pytest.importorskip("pipeline.synth.camera")
    from pipeline.calibration.model import Calibration

    cam = synth.look_camera(np.array([0.0, -20.0, 9.0]), np.radians(90.0), np.radians(25.0),
                            0.0, np.radians(60.0), 1280, 720)
    origin = np.array([546937.0, 4482991.0, 20.0])
    doc = synth.calibration_dict(cam, origin)
    cal = Calibration.from_json(doc)
    np.testing.assert_allclose(cal.camera_position, doc["camera_position"], atol=1e-6)
    u = np.array([640.0, 300.0, 1000.0])
    v = np.array([600.0, 500.0, 650.0])
    xy, _ = cam.ground_points(u, v, 0.0)
    ours = cal.pixel_to_ground(np.column_stack([u, v]))
    np.testing.assert_allclose(ours[:, :2] - origin[:2], xy, atol=1e-6)
    out = georeference_track(doc, np.array([0.0, 0.1, 0.2]), u, v)
    assert np.all(np.isfinite(out["lat"])) and 40.49 < out["lat"][0] < 40.51


def test_parsed_calibration_is_reused_but_changes_are_seen(camera_factory):
    cam = camera_factory()
    doc = cam.to_json()
    a = pixels_to_world(doc, [1352.0], [1200.0])
    doc["ground"] = {"type": "plane", "z": float(cam.origin[2] + 2.0)}
    b = pixels_to_world(doc, [1352.0], [1200.0])
    assert b["z"][0] == pytest.approx(a["z"][0] + 2.0)
