"""PTZ recalibration: reference bank, SIFT + RANSAC homography, composed calibration."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.calibration.errors import PTZMatchError
from pipeline.calibration.ptz import MotionDetector, ReferenceBank, ReferenceView
from pipeline.calibration.synthetic import ground_texture, make_camera, render_ground_view

SIZE = (800, 450)


def _cam(pan, tilt, f):
    return make_camera(f=f, size=SIZE, height=15.0, yaw=pan, tilt=tilt, centre_xy=(0.0, 0.0))


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(7)
    tex = ground_texture(rng, pixels=1536)
    refs = [ReferenceView(f"pan{p:+d}", render_ground_view(_cam(p, 55, 750), tex), _cam(p, 55, 750))
            for p in (-30, 0, 30)]
    return tex, ReferenceBank(refs)


@pytest.mark.parametrize("pan, tilt, f, expected",
                         [(4.0, 57.0, 950.0, "pan+0"), (-27.0, 52.0, 650.0, "pan-30"),
                          (33.0, 58.0, 1150.0, "pan+30")])
def test_pan_tilt_zoom_views_pick_reference_and_reproject(scene, pan, tilt, f, expected):
    tex, bank = scene
    true = _cam(pan, tilt, f)
    m = bank.recalibrate(render_ground_view(true, tex))
    assert m.reference == expected
    assert m.inliers >= bank.min_inliers and m.inliers > m.runner_up_inliers
    assert m.calibration.K[0, 0] == pytest.approx(f, rel=0.01)
    rng = np.random.default_rng(1)
    gx = true.origin + np.column_stack([rng.uniform(-30, 30, 400), rng.uniform(0, 60, 400),
                                        np.zeros(400)])
    uv = true.project(gx)
    inside = np.all(np.isfinite(uv), axis=1) & (uv[:, 0] > 0) & (uv[:, 0] < SIZE[0]) & (
        uv[:, 1] > 0) & (uv[:, 1] < SIZE[1])
    assert inside.sum() > 20
    err = np.linalg.norm(m.calibration.project(gx[inside]) - uv[inside], axis=1)
    assert err.max() <= 2.0
    # the seed's route (pixel → reference pixel by H → ground) agrees too
    g = m.pixel_to_ground(uv[inside])
    assert np.max(np.linalg.norm(g - gx[inside], axis=1)) < 0.5


def test_refuses_unmatched_view(scene):
    _, bank = scene
    noise = np.random.default_rng(3).integers(0, 255, (SIZE[1], SIZE[0]), dtype=np.uint8)
    with pytest.raises(PTZMatchError, match="RANSAC inliers"):
        bank.recalibrate(noise)


def test_motion_detector(scene):
    tex, _ = scene
    still = render_ground_view(_cam(0, 55, 750), tex)
    det = MotionDetector(still, threshold_px=2.0)
    assert not det.moved(still.copy())
    assert det.moved(render_ground_view(_cam(1.0, 55, 750), tex))
    assert det.moved(render_ground_view(_cam(0, 55, 800), tex))  # zoom
