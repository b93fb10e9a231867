"""Intrinsics: checkerboard calibration from rendered views, presets, point undistortion."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.calibration.errors import CalibrationError, InsufficientPointsError
from pipeline.calibration.intrinsics import (
    calibrate_checkerboard,
    distort_pixels,
    intrinsics_from_fov,
    intrinsics_from_json,
    intrinsics_preset,
    undistort_normalized,
    undistort_pixels,
)
from pipeline.calibration.synthetic import render_checkerboard_views


def test_checkerboard_recovers_K_and_distortion():
    size = (640, 480)
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    dist = np.array([-0.18, 0.05, 0.0, 0.0, 0.0])
    views = render_checkerboard_views(K, dist, size, n=7)
    res = calibrate_checkerboard(views, (9, 6), 1.0, model="k1k2")
    assert len(res.per_view_rms_px) >= 5  # the board is found in most rendered views
    assert res.rms_px < 0.5
    assert res.K[0, 0] == pytest.approx(600.0, rel=0.01)
    assert res.K[0, 2] == pytest.approx(319.5, abs=5)
    assert res.dist[0] == pytest.approx(-0.18, abs=0.03)
    with pytest.raises(InsufficientPointsError, match="found in"):
        calibrate_checkerboard([np.zeros((100, 100), np.uint8)] * 3, (9, 6))


def test_undistort_points_is_inverse_of_distortion():
    K = np.array([[1400.0, 0, 967.8], [0, 1403.0, 581.7], [0, 0, 1]])
    dist = np.array([-0.17, 0.12, -0.0001, -0.0024, -0.03])  # TUM south2 lens
    g = np.stack(np.meshgrid(np.linspace(0, 1919, 25), np.linspace(0, 1199, 16)), -1).reshape(-1, 2)
    ideal = undistort_pixels(g, K, dist)
    np.testing.assert_allclose(distort_pixels(ideal, K, dist), g, atol=1e-3)
    xy = undistort_normalized(g, K, None)
    np.testing.assert_allclose(xy[:, 0], (g[:, 0] - 967.8) / 1400.0)


def test_presets_fov_and_json():
    p = intrinsics_preset("kitti_cam2_1242x375")
    assert p.K[0, 0] == pytest.approx(721.5377)
    half = intrinsics_preset("tumtraf_basler_8mm_1920x1200", (960, 600))
    assert half.K[0, 0] == pytest.approx(700.15, rel=1e-4)
    with pytest.raises(CalibrationError, match="aspect"):
        intrinsics_preset("tumtraf_basler_8mm_1920x1200", (1920, 1080))
    with pytest.raises(CalibrationError, match="unknown camera preset"):
        intrinsics_preset("nope")
    fov = intrinsics_from_fov(1920, 1080, 90.0)
    assert fov.K[0, 0] == pytest.approx(960.0)
    j = intrinsics_from_json({"fx": 1000, "fy": 1000, "cx": 640, "cy": 360, "dist": [0.1, 0, 0, 0]})
    assert j.dist.size == 4 and j.K[1, 2] == 360
    assert intrinsics_from_json({"preset": "kitti_cam2_1242x375"}).source.startswith("preset")
    with pytest.raises(CalibrationError, match="needs"):
        intrinsics_from_json({"focal": 3})
