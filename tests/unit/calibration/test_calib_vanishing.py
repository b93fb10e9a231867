"""Calibration without LiDAR: vanishing points + one known length (synthetic and BrnoCompSpeed)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.calibration.datasets import (
    brno_car_speeds,
    brno_cross_segments,
    brno_distance_pairs,
    brno_published_camera,
    brno_scale_pair,
)
from pipeline.calibration.errors import (
    CalibrationError,
    DegenerateGeometryError,
    InsufficientPointsError,
)
from pipeline.calibration.vanishing import (
    anchor_to_crs,
    calibrate_from_lines_json,
    calibrate_from_vanishing_points,
    vanishing_point,
)


def _ground_segment(cam, a, b):
    return cam.project(np.array([cam.origin + a, cam.origin + b])).tolist()


def test_synthetic_lines_recover_focal_pose_and_scale(camera_factory, rng):
    cam = camera_factory(f=1600.0, size=(1920, 1080), yaw=25.0, tilt=65.0, height=9.0,
                         centre_xy=(-4.0, -10.0), crs=None)
    lanes = [_ground_segment(cam, [x, 5, 0], [x, 60, 0]) for x in (-5.25, -1.75, 1.75, 5.25)]
    cross = [_ground_segment(cam, [-7, y, 0], [7, y, 0]) for y in (8.0, 20.0, 35.0)]
    dash = cam.project(np.array([cam.origin + np.array([1.75, 12, 0]), cam.origin + np.array([1.75, 15, 0])]))
    width = cam.project(np.array([cam.origin + np.array([-1.75, 25, 0]), cam.origin + np.array([1.75, 25, 0])]))
    known = [{"p1": dash[0], "p2": dash[1], "length_m": 3.0},
             {"p1": width[0], "p2": width[1], "length_m": 3.5}]
    res = calibrate_from_vanishing_points(lanes, cross, (1920, 1080), known,
                                          pp=cam.K[:2, 2])
    assert res.focal_px == pytest.approx(1600.0, rel=1e-6)
    assert res.camera_height_m == pytest.approx(9.0, rel=1e-6)
    assert res.tilt_deg == pytest.approx(25.0, abs=1e-4)  # 65° from nadir = 25° below horizon
    assert abs(res.length_check[1]["error_pct"]) < 1e-4
    # distances on the road are metric: a 50 m stretch along a lane
    p = cam.project(np.array([cam.origin + np.array([0, 10, 0]), cam.origin + np.array([0, 60, 0])]))
    g = res.calibration.pixel_to_ground(p)
    assert np.linalg.norm(g[1] - g[0]) == pytest.approx(50.0, rel=1e-6)
    # anchored to UTM with two known pixels → same world points as the true camera
    pix = cam.project(np.array([cam.origin + np.array([0, 10, 0]), cam.origin + np.array([3, 50, 0])]))
    true_xy = np.array([[546937.0, 4483001.0], [546940.0, 4483041.0]])
    anch = anchor_to_crs(res.calibration, pix, true_xy, "EPSG:32618", ground_z=20.0)
    test_uv = cam.project(np.array([cam.origin + np.array([-3, 30, 0])]))
    np.testing.assert_allclose(anch.pixel_to_ground(test_uv)[0], [546934.0, 4483021.0, 20.0],
                               atol=1e-4)


def test_noisy_lines_json_and_errors(camera_factory, rng):
    cam = camera_factory(f=1400.0, size=(1280, 720), yaw=10.0, tilt=60.0, height=7.0, crs=None)
    lanes = [np.array(_ground_segment(cam, [x, 5, 0], [x, 50, 0])) + rng.normal(0, 0.5, (2, 2))
             for x in (-3.5, 0.0, 3.5)]
    cross = [np.array(_ground_segment(cam, [-6, y, 0], [6, y, 0])) + rng.normal(0, 0.5, (2, 2))
             for y in (8.0, 14.0, 22.0)]
    d = cam.project(np.array([cam.origin + np.array([0, 10, 0]), cam.origin + np.array([0, 20, 0])]))
    spec = {"image_size": [1280, 720], "lane_lines": [x.tolist() for x in lanes],
            "cross_lines": [x.tolist() for x in cross],
            "known_lengths": [{"p1": d[0].tolist(), "p2": d[1].tolist(), "length_m": 10.0}],
            "principal_point": cam.K[:2, 2].tolist()}
    res = calibrate_from_lines_json(json.loads(json.dumps(spec)))
    assert res.focal_px == pytest.approx(1400.0, rel=0.05)
    assert res.camera_height_m == pytest.approx(7.0, rel=0.05)
    with pytest.raises(InsufficientPointsError, match="at least 2 lines"):
        vanishing_point(lanes[:1])
    with pytest.raises(InsufficientPointsError, match="known length"):
        calibrate_from_vanishing_points(lanes, cross, (1280, 720), [])
    parallel = [[[0, 0], [100, 0]], [[0, 10], [100, 10]]]
    with pytest.raises(DegenerateGeometryError, match=r"VP1 .* infinity"):
        calibrate_from_vanishing_points(parallel, cross, (1280, 720), spec["known_lengths"])
    with pytest.raises(CalibrationError, match="focal_px"):
        calibrate_from_vanishing_points(lanes, cross, (1280, 720), spec["known_lengths"],
                                        focal_px=-5.0)


def test_parallel_cross_lines_keep_lengths_along_the_traffic(camera_factory):
    # looking straight down the road: the stop lines are parallel in the image (VP2 at
    # infinity) and the focal length cannot be measured; along the traffic the road is still
    # measured right whatever focal length is assumed, across it only with the true one
    cam = camera_factory(f=1400.0, size=(1280, 720), yaw=0.0, tilt=60.0, height=7.0, crs=None)
    lanes = [_ground_segment(cam, [x, 5, 0], [x, 50, 0]) for x in (-3.5, 0.0, 3.5)]
    cross = [_ground_segment(cam, [-6, y, 0], [6, y, 0]) for y in (8.0, 14.0, 22.0)]

    def pair(a, b):
        p = cam.project(np.array([cam.origin + np.array(a), cam.origin + np.array(b)]))
        return {"p1": p[0].tolist(), "p2": p[1].tolist(), "length_m": float(np.linalg.norm(np.subtract(a, b)))}

    known = [pair([0, 10, 0], [0, 20, 0]), pair([3.5, 12, 0], [3.5, 30, 0]),
             pair([-1.75, 25, 0], [1.75, 25, 0])]
    assumed = calibrate_from_vanishing_points(lanes, cross, (1280, 720), known, pp=cam.K[:2, 2])
    assert assumed.focal_assumed and assumed.calibration.extra["focal_assumed"]
    assert assumed.focal_px == pytest.approx(np.hypot(1280, 720))
    along, across = assumed.length_check[1], assumed.length_check[2]
    assert abs(along["error_pct"]) < 0.5
    assert abs(across["error_pct"]) > 2.0  # the assumed focal length is wrong by 5 %
    given = calibrate_from_vanishing_points(lanes, cross, (1280, 720), known, pp=cam.K[:2, 2],
                                            focal_px=1400.0)
    assert not given.focal_assumed
    assert all(abs(c["error_pct"]) < 0.5 for c in given.length_check)
    assert given.camera_height_m == pytest.approx(7.0, rel=0.01)


SESSIONS = ["session0_left", "session0_center", "session0_right", "session1_center",
            "session2_center", "session4_center"]


@pytest.mark.parametrize("session", SESSIONS)
def test_brnocompspeed_speeds_within_one_percent(shared_data, session):
    root = shared_data / "calibration" / "brnocompspeed"
    if not (root / session / "gt_data.json").is_file():
        pytest.skip(f"BrnoCompSpeed {session} not available")
    gt = json.loads((root / session / "gt_data.json").read_text())
    pairs = brno_distance_pairs(gt)
    cross = list(gt["measurementLines"]) + brno_cross_segments(pairs)
    res = calibrate_from_vanishing_points(gt["laneDivLines"], cross, (1920, 1080), pairs,
                                          scale_index=brno_scale_pair(pairs))
    ours = brno_car_speeds(res.calibration, gt)
    assert len(ours["error_pct"]) > 30
    assert np.median(np.abs(ours["error_pct"])) <= 1.0
    # strictly as the issue words it: VP2 from the measurement lines only (in session 4 they
    # are nearly parallel: the focal length is then assumed, speeds along the lanes hold)
    strict = calibrate_from_vanishing_points(gt["laneDivLines"], list(gt["measurementLines"]),
                                             (1920, 1080), pairs, scale_index=brno_scale_pair(pairs))
    assert strict.focal_assumed == (session == "session4_center")
    assert np.median(np.abs(brno_car_speeds(strict.calibration, gt)["error_pct"])) <= 1.0
    # the published reference calibration through the same code is also within 1 %
    pub = json.loads((root / "brno_system_calibrations.json").read_text())[session]
    ref = brno_car_speeds(brno_published_camera(pub["dubska_optimal_calib"]), gt)
    assert np.median(np.abs(ref["error_pct"])) <= 1.0
