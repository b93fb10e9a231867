"""Known real cameras (TUM Traffic, KITTI, nuScenes): reproduce their LiDAR→image projection
and recover the camera from noisy correspondences made with it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.calibration.datasets import (
    kitti_camera,
    nuscenes_camera,
    project_homogeneous,
    tumtraf_image_size,
    tumtraf_projections,
)
from pipeline.calibration.gcp import calibrate_from_gcps
from pipeline.calibration.intrinsics import Intrinsics
from pipeline.calibration.model import Calibration


def _in_image(cal, P, X):
    ref, depth = project_homogeneous(P, X)
    w, h = cal.image_size
    ok = (depth > 0.5) & (ref[:, 0] >= 0) & (ref[:, 0] < w) & (ref[:, 1] >= 0) & (ref[:, 1] < h)
    return ref, ok


def _reproduce_and_recover(cal, P, X, rng, n=30):
    ref, ok = _in_image(cal, P, X)
    assert ok.sum() > 500
    err = np.linalg.norm(cal.project(X[ok]) - ref[ok], axis=1)
    assert err.max() < 0.5, f"projection reproduction {err.max():.3g} px"
    idx = rng.choice(np.flatnonzero(ok), n, replace=False)
    uv = ref[idx] + rng.normal(0, 0.5, (n, 2))
    for kw in ({"estimate": "full"}, {"intrinsics": Intrinsics(K=cal.K, dist=np.zeros(5))}):
        res = calibrate_from_gcps(uv, X[idx], cal.image_size, allow_local=True, **kw)
        held = np.linalg.norm(res.calibration.project(X[ok]) - ref[ok], axis=1)
        assert np.mean(held) <= 1.0, f"{kw}: held-out mean {np.mean(held):.3f} px"


def _calib_dir(shared_data, name):
    d = shared_data / "calibration" / name
    if not d.is_dir():
        pytest.skip(f"{d} not available")
    return d


def test_kitti_000008(shared_data, rng):
    from jobs.pointcloud_io import read_point_cloud

    d = _calib_dir(shared_data, "kitti_000008")
    cal, P = kitti_camera(json.loads((d / "000008_infos.json").read_text()))
    # the rectified camera's K equals P2's left block
    P2 = np.array((d / "000008.txt").read_text().split(), dtype=float).reshape(4, 4)[:3]
    np.testing.assert_allclose(cal.K, P2[:, :3], atol=1e-3)
    X = read_point_cloud(d / "000008.bin").xyz
    _reproduce_and_recover(cal, P, X, rng)


@pytest.mark.parametrize("cam", ["CAM_FRONT", "CAM_BACK_LEFT"])
def test_nuscenes_mini(shared_data, rng, cam):
    from jobs.pointcloud_io import read_point_cloud

    d = _calib_dir(shared_data, "nuscenes_mini_sample")
    infos = json.loads(next(d.glob("*_infos.json")).read_text())
    cal, P = nuscenes_camera(infos, cam)
    X = read_point_cloud(next(d.glob("*LIDAR_TOP*.pcd.bin")), bin_fields=5).xyz
    _reproduce_and_recover(cal, P, X, rng)


@pytest.mark.parametrize("camera", ["s110_camera_basler_south1_8mm", "s110_camera_basler_south2_8mm"])
def test_tumtraf_s110_lidar_projection(shared_data, rng, camera):
    d = _calib_dir(shared_data, "tumtraf") / "calib"
    cam = json.loads((d / f"{camera}.json").read_text())
    lidar = json.loads((d / "s110_lidar_ouster_south.json").read_text())
    P = tumtraf_projections(cam)["projection_from_s110_lidar_ouster_south"]
    key = camera.replace("s110_camera_basler_", "s110_camera_basler_")
    np.testing.assert_allclose(P, lidar[f"projection_matrix_into_{key}"], atol=1e-6)
    cal = Calibration.from_projection_matrix(P, image_size=tumtraf_image_size(cam))
    # road points (s110 base frame, z = 0, plus vehicle-height points) seen by the LiDAR
    T = np.asarray(lidar["transformation_matrix_s110_lidar_ouster_south_to_s110_base"])
    g = np.stack(np.meshgrid(np.arange(-80, 80, 2.0), np.arange(-80, 80, 2.0)), -1).reshape(-1, 2)
    Xb = np.column_stack([g, rng.choice([0, 0, 0, 0.5, 1.5, 3.0], len(g))])
    Xl = (np.linalg.inv(T) @ np.column_stack([Xb, np.ones(len(Xb))]).T).T[:, :3]
    _reproduce_and_recover(cal, P, Xl, rng)
