"""GCP calibration: accuracy on generated scenes, RANSAC, leave-one-out, clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.calibration.errors import (
    DegenerateGeometryError,
    InsufficientPointsError,
    MissingCRSError,
)
from pipeline.calibration.gcp import calibrate_from_gcps, dlt_projection, focal_from_homography
from pipeline.calibration.intrinsics import Intrinsics
from pipeline.calibration.model import decompose_projection_matrix


def _pos_err(res, cam):
    return float(np.linalg.norm(res.calibration.camera_position - cam.camera_position))


def test_known_intrinsics_half_pixel_noise(camera_factory, points_factory, rng):
    cam = camera_factory(dist=[-0.08, 0.01, 0, 0, 0])
    X, uv = points_factory(cam, 15, rng)
    uv_n = uv + rng.normal(0, 0.5, uv.shape)
    res = calibrate_from_gcps(uv_n, X, cam.image_size, crs="EPSG:32618",
                              intrinsics=Intrinsics(K=cam.K, dist=cam.dist))
    rep = res.calibration.reprojection
    assert rep["mean_px"] <= 1.0 and rep["n_inliers"] == 15
    assert _pos_err(res, cam) < 0.5
    assert rep["mse_px2"] == pytest.approx(rep["rms_px"] ** 2)
    assert rep["loo_mean_px"] is not None and rep["loo_mean_px"] >= 0.5 * rep["mean_px"]
    assert len(rep["per_point"]) == 15 and {"id", "error_px", "loo_px", "inlier"} <= set(
        rep["per_point"][0])
    # large UTM coordinates are shifted to a local origin
    assert np.all(np.abs(res.calibration.tvec) < 1e3)
    assert np.linalg.norm(res.calibration.origin[:2] - X[:, :2].mean(0)) < 1.0


@pytest.mark.parametrize("estimate, dist", [("f", None), ("f_k1", [-0.12, 0, 0, 0, 0])])
def test_estimated_focal_and_k1(camera_factory, points_factory, rng, estimate, dist):
    cam = camera_factory(f=2100.0, dist=dist)
    X, uv = points_factory(cam, 20, rng, elevated_every=4)
    uv_n = uv + rng.normal(0, 0.5, uv.shape)
    res = calibrate_from_gcps(uv_n, X, cam.image_size, crs="EPSG:32618", estimate=estimate)
    assert res.calibration.reprojection["mean_px"] <= 1.0
    assert _pos_err(res, cam) < 0.5
    assert res.calibration.K[0, 0] == pytest.approx(2100.0, rel=0.02)
    if estimate == "f_k1":
        assert res.calibration.dist[0] == pytest.approx(-0.12, abs=0.02)


def test_ground_only_gcps_estimate_focal(camera_factory, points_factory, rng):
    cam = camera_factory(f=1500.0)
    X, uv = points_factory(cam, 12, rng)
    res = calibrate_from_gcps(uv + rng.normal(0, 0.5, uv.shape), X, cam.image_size,
                              crs="EPSG:32618")
    assert res.calibration.reprojection["mean_px"] <= 1.0
    assert _pos_err(res, cam) < 0.5


def test_ransac_rejects_gross_outliers(camera_factory, points_factory, rng):
    cam = camera_factory()
    X, uv = points_factory(cam, 20, rng, elevated_every=5)
    uv_n = uv + rng.normal(0, 0.5, uv.shape)
    uv_n[[2, 9, 15]] += np.array([[60.0, -40.0], [-35.0, 80.0], [120.0, 10.0]])
    res = calibrate_from_gcps(uv_n, X, cam.image_size, crs="EPSG:32618")
    assert list(np.flatnonzero(~res.inliers)) == [2, 9, 15]
    assert res.calibration.reprojection["mean_px"] <= 1.0
    assert _pos_err(res, cam) < 0.5
    assert res.errors_px[9] > 30


def test_full_dlt_start_matches_seed_method(camera_factory, points_factory, rng):
    cam = camera_factory(f=1700.0)
    X, uv = points_factory(cam, 12, rng, elevated_every=2)
    P = dlt_projection(uv, X - cam.origin)
    K, R, _ = decompose_projection_matrix(P)
    np.testing.assert_allclose(K, cam.K, rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(R, cam.R, atol=1e-8)
    res = calibrate_from_gcps(uv + rng.normal(0, 0.5, uv.shape), X, cam.image_size,
                              crs="EPSG:32618", estimate="full")
    assert res.calibration.reprojection["mean_px"] <= 1.0


def test_focal_from_homography_exact(camera_factory, points_factory, rng):
    import cv2

    cam = camera_factory(f=1900.0)
    X, uv = points_factory(cam, 8, rng)
    H, _ = cv2.findHomography(X[:, :2] - cam.origin[:2], uv, 0)
    assert focal_from_homography(H, (cam.K[0, 2], cam.K[1, 2])) == pytest.approx(1900.0, rel=1e-5)


def test_clear_errors(camera_factory, points_factory, rng):
    cam = camera_factory()
    X, uv = points_factory(cam, 8, rng)
    size = cam.image_size
    with pytest.raises(MissingCRSError, match="CRS"):
        calibrate_from_gcps(uv, X, size)
    with pytest.raises(InsufficientPointsError, match="at least 5"):
        calibrate_from_gcps(uv[:4], X[:4], size, crs="EPSG:32618")
    intr = Intrinsics(K=cam.K, dist=cam.dist)
    with pytest.raises(InsufficientPointsError, match="at least 4"):
        calibrate_from_gcps(uv[:3], X[:3], size, crs="EPSG:32618", intrinsics=intr)
    Xd, uvd = X.copy(), uv.copy()
    Xd[5] = Xd[2]
    with pytest.raises(DegenerateGeometryError, match="duplicated world"):
        calibrate_from_gcps(uvd, Xd, size, crs="EPSG:32618", ids=list("abcdefgh"))
    line = cam.origin + np.column_stack([np.linspace(-5, 5, 8), np.linspace(10, 40, 8),
                                         np.zeros(8)])
    with pytest.raises(DegenerateGeometryError, match="collinear"):
        calibrate_from_gcps(cam.project(line), line, size, crs="EPSG:32618")
    with pytest.raises(DegenerateGeometryError, match="coplanar"):
        calibrate_from_gcps(uv, X, size, crs="EPSG:32618", estimate="full")
    with pytest.raises(Exception, match="CRS"):
        calibrate_from_gcps(uv, X, size, crs="EPSG:4326")  # geographic


def test_local_frame_allowed_explicitly(camera_factory, points_factory, rng):
    cam = camera_factory(origin=np.zeros(3), crs=None)
    X, uv = points_factory(cam, 8, rng)
    res = calibrate_from_gcps(uv, X, cam.image_size, allow_local=True)
    assert res.calibration.crs is None and res.calibration.reprojection["mean_px"] < 0.01
