"""Calibration model: CALIB.json round trip, projection, pixel → ray → ground."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from pipeline.calibration.errors import CalibrationError
from pipeline.calibration.model import Calibration, decompose_projection_matrix
from pipeline.calibration.surface import DemSurface, PlaneSurface, TinSurface, surface_from_json


def test_json_round_trip_keeps_contract_keys(camera_factory):
    cam = camera_factory(dist=[-0.12, 0.03, 0.001, -0.0005, 0.0])
    doc = cam.to_json()
    for key in ("K", "dist", "rvec", "tvec", "origin", "P", "camera_position", "crs", "image_size"):
        assert key in doc
    text = json.dumps(doc)
    back = Calibration.from_json(text)
    np.testing.assert_allclose(back.K, cam.K)
    np.testing.assert_allclose(back.rvec, cam.rvec)
    np.testing.assert_allclose(back.camera_position, cam.camera_position, atol=1e-9)
    assert back.crs == "EPSG:32618" and back.image_size == (2704, 1520)
    # P acts on origin-shifted points
    X = cam.origin + np.array([[1.0, 30.0, 0.0], [-5.0, 12.0, 1.5]])
    h = np.column_stack([X - cam.origin, np.ones(2)]) @ np.asarray(doc["P"]).T
    cam0 = Calibration.from_json({**doc, "dist": [0, 0, 0, 0, 0]})
    np.testing.assert_allclose(h[:, :2] / h[:, 2:], cam0.project(X), atol=1e-6)


def test_project_is_cv2_projectpoints_of_origin_shifted_points(camera_factory):
    cam = camera_factory(dist=[-0.2, 0.05, 0.0, 0.0, 0.0])
    X = cam.origin + np.array([[2.0, 20.0, 0.0], [10.0, 50.0, 0.3]])
    ref, _ = cv2.projectPoints(X - cam.origin, cam.rvec, cam.tvec, cam.K, cam.dist)
    np.testing.assert_allclose(cam.project(X), ref.reshape(-1, 2), atol=1e-9)


@pytest.mark.parametrize("dist", [None, [-0.25, 0.08, 0.001, -0.001, -0.01]])
def test_pixel_to_ground_inverts_projection(camera_factory, points_factory, rng, dist):
    cam = camera_factory(dist=dist)
    X, uv = points_factory(cam, 40, rng)
    back = cam.pixel_to_ground(uv)
    np.testing.assert_allclose(back, X, atol=2e-4)  # < 0.2 mm at 80 m


def test_pixels_above_horizon_give_nan(camera_factory):
    cam = camera_factory(tilt=80.0)
    v_h = cam.horizon_v(1352.0)
    assert 0 < v_h < 1520
    out = cam.pixel_to_ground([[1352.0, v_h - 50.0], [1352.0, v_h + 50.0], [np.nan, 3.0]])
    assert np.all(np.isnan(out[0])) and np.all(np.isfinite(out[1])) and np.all(np.isnan(out[2]))


def test_from_json_accepts_P_only_and_R_instead_of_rvec(camera_factory):
    cam = camera_factory()
    doc = cam.to_json()
    only_p = {"P": doc["P"], "origin": doc["origin"], "crs": doc["crs"], "image_size": [2704, 1520]}
    c2 = Calibration.from_json(only_p)
    np.testing.assert_allclose(c2.camera_position, cam.camera_position, atol=1e-6)
    np.testing.assert_allclose(c2.K, cam.K, atol=1e-6)
    with_r = {k: v for k, v in doc.items() if k not in ("rvec",)}
    with_r["R"] = cam.R.tolist()
    np.testing.assert_allclose(Calibration.from_json(with_r).rvec, cam.rvec, atol=1e-9)
    from_pos = {k: v for k, v in doc.items() if k not in ("tvec", "P")}
    np.testing.assert_allclose(Calibration.from_json(from_pos).tvec, cam.tvec, atol=1e-9)


@pytest.mark.parametrize(
    "bad, msg",
    [
        ({"dist": [0, 0, 0, 0, 0]}, "missing K"),
        ({"K": [[1, 0], [0, 1]], "rvec": [0, 0, 0], "tvec": [0, 0, 1]}, "3x3"),
        ({"K": np.eye(3).tolist(), "rvec": [0, 0], "tvec": [0, 0, 1]}, "rvec"),
        ({"K": np.eye(3).tolist(), "rvec": [0, 0, 0], "tvec": [0, 0, 1], "dist": [1, 2, 3]},
         "dist"),
    ],
)
def test_from_json_errors_are_clear(bad, msg):
    with pytest.raises(CalibrationError, match=msg):
        Calibration.from_json(bad)
    with pytest.raises(CalibrationError, match="JSON"):
        Calibration.from_json("{not json")


def test_decompose_projection_matrix_recovers_parts(camera_factory):
    cam = camera_factory(f=1234.5)
    K, R, t = decompose_projection_matrix(-3.7 * cam.P)  # any scale and sign
    np.testing.assert_allclose(K, cam.K, atol=1e-6)
    np.testing.assert_allclose(R, cam.R, atol=1e-9)
    np.testing.assert_allclose(t, cam.tvec, atol=1e-6)


def test_ground_plane_height_and_block(camera_factory, points_factory, rng):
    cam = camera_factory()
    X, _ = points_factory(cam, 5, rng)
    X2 = X + np.array([0.0, 0.0, 1.5])
    uv2 = cam.project(X2)
    cam.ground = {"type": "plane", "z": float(cam.origin[2] + 1.5)}
    cam.set_surface(None)
    np.testing.assert_allclose(cam.pixel_to_ground(uv2), X2, atol=1e-6)
    assert surface_from_json(None, 7.0).to_json() == {"type": "plane", "z": 7.0}


def _terrain(x, y):
    return 20.0 + 0.05 * x + 0.5 * np.sin(y / 9.0)


def test_dem_and_tin_ray_intersection_match_terrain(camera_factory, rng):
    cam = camera_factory(centre_xy=(0.0, -10.0), height=15.0, tilt=55.0, yaw=0.0)
    x0, y0 = cam.origin[:2]
    xs = np.arange(-40, 40.01, 0.5)
    ys = np.arange(-20, 100.01, 0.5)
    zz = _terrain(xs[None, :], ys[:, None])
    dem = DemSurface(x0 - 40, y0 - 20, 0.5, 0.5, zz)
    # ground truth: points on the terrain, seen by the camera
    px = rng.uniform(-20, 20, 30)
    py = rng.uniform(5, 60, 30)
    X = np.column_stack([x0 + px, y0 + py, _terrain(px, py)])
    uv = cam.project(X)
    hit = cam.pixel_to_ground(uv, surface=dem)
    np.testing.assert_allclose(hit, X, atol=0.02)  # bilinear vs sine: < 2 cm
    back = surface_from_json(dem.to_json())
    assert isinstance(back, DemSurface)
    np.testing.assert_allclose(cam.pixel_to_ground(uv, surface=back), hit, atol=1e-9)
    g = np.stack(np.meshgrid(xs[::2], ys[::2]), axis=-1).reshape(-1, 2)
    tin = TinSurface(np.column_stack([g[:, 0] + x0, g[:, 1] + y0, _terrain(g[:, 0], g[:, 1])]))
    np.testing.assert_allclose(cam.pixel_to_ground(uv, surface=tin), X, atol=0.05)


def test_plane_surface_general_normal():
    s = PlaneSurface(np.array([0.0, 0.0, 1.0]), 5.0)
    hit = s.intersect([0.0, 0.0, 10.0], [[0.0, 1.0, -1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(hit[0], [0, 5, 5])
    assert np.all(np.isnan(hit[1]))
    tilted = surface_from_json({"type": "plane", "normal": [0, 0.1, 1], "offset": 2.0})
    p = tilted.intersect([0.0, 0.0, 10.0], [[0.0, 0.0, -1.0]])[0]
    assert p[2] == pytest.approx(2.0)  # 0.1·y + z = 2 at y = 0
