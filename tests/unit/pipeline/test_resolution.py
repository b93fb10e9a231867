"""Ground resolution at a scanline's ends (calibrated engine) and its warning."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.calibration.synthetic import make_camera
from pipeline.engine import ScanlineEngine
from pipeline.scanline import parse_scanlines


def test_ground_resolution_is_the_road_length_per_pixel_at_each_end() -> None:
    cam = make_camera(f=1000.0, size=(1280, 720), height=10.0, yaw=0.0, tilt=60.0, crs=None)
    # a lane from 35 m away towards the camera: coarse at the first point, fine at the last
    far, near = cam.origin + np.array([0.0, 35.0, 0.0]), cam.origin + np.array([0.0, 8.0, 0.0])
    uv = cam.project(np.array([far, near]))
    sls = parse_scanlines({"scanlines": [{"id": "a", "points": uv.round().tolist()}]}, (1280, 720))
    eng = ScanlineEngine(sls, 30.0, (1280, 720), camera=cam)
    res = eng.ground_resolution()["a"]
    assert res is not None
    entry, exit_ = res
    g = cam.pixel_to_ground(sls[0].pixels().astype(np.float64))
    step = np.linalg.norm(np.diff(g[:, :2], axis=0), axis=1)
    assert entry == pytest.approx(float(np.median(step[:5])), rel=1e-6)
    assert exit_ == pytest.approx(float(np.median(step[-5:])), rel=1e-6)
    assert entry > 3 * exit_  # 35 m away against 8 m away
    assert ScanlineEngine(sls, 30.0, (1280, 720)).ground_resolution() == {"a": None}
