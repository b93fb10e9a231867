"""LiDAR base map: LAS/LAZ/PLY/PCD parsing, ground filtering, DEM/TIN, nearest point to a ray."""

from __future__ import annotations

import numpy as np
import pytest

from jobs.pointcloud_io import ground_surface_from_file, read_point_cloud
from pipeline.calibration.errors import PointCloudError
from pipeline.calibration.lidar import (
    PointCloud,
    build_dem,
    build_tin,
    crop,
    ground_points,
    nearest_point_to_ray,
    parse_pcd_bytes,
    parse_ply_bytes,
    remove_outliers,
    reproject_cloud,
)


def _lidar(shared_data, name):
    p = shared_data / "lidar" / name
    if not p.is_file():
        pytest.skip(f"{p} not available")
    return p


def test_las_laz_pcd_agree_and_crs_from_file(shared_data):
    las = read_point_cloud(_lidar(shared_data, "pdal_autzen-utm.las"))
    pcd = read_point_cloud(_lidar(shared_data, "pdal_autzen-utm.pcd"), crs="EPSG:26910")
    assert las.crs == "EPSG:26910" and pcd.crs == "EPSG:26910" and len(las) == len(pcd) == 1065
    np.testing.assert_allclose(np.sort(las.xyz, axis=0), np.sort(pcd.xyz, axis=0), atol=1e-6)
    a = read_point_cloud(_lidar(shared_data, "pdal_autzen_trim.las"))
    b = read_point_cloud(_lidar(shared_data, "pdal_autzen_trim.laz"))
    assert len(a) == len(b) == 110_000
    np.testing.assert_array_equal(a.xyz, b.xyz)
    assert a.crs is not None and "Lambert" in a.crs  # WKT kept when no EPSG code
    assert set(np.unique(a.classification)) == {1, 2}


def test_missing_or_empty_crs_and_reprojection(shared_data):
    w = read_point_cloud(_lidar(shared_data, "pdal_warsaw_small.las"))
    assert w.crs is None  # empty WKT VLR
    u = read_point_cloud(_lidar(shared_data, "pdal_autzen-utm.las"))
    ll = reproject_cloud(u, "EPSG:4326")
    assert np.all((ll.xyz[:, 0] > -124) & (ll.xyz[:, 0] < -122) & (ll.xyz[:, 1] > 43.9))
    with pytest.raises(PointCloudError, match="CRS"):
        reproject_cloud(w, "EPSG:4326")
    with pytest.raises(PointCloudError, match="not found"):
        read_point_cloud(shared_data / "lidar" / "nope.las")


def test_ground_classes_and_noise(shared_data):
    mvk = read_point_cloud(_lidar(shared_data, "pdal_mvk-thin.las"))
    g = ground_points(mvk)
    assert set(np.unique(g.classification)) == {2}
    # unclassified cloud: ground extracted geometrically, roofs dropped
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 50, (4000, 2))
    z = 0.02 * xy[:, 0] + rng.normal(0, 0.02, 4000)
    roof = (xy[:, 0] > 20) & (xy[:, 0] < 30) & (xy[:, 1] > 20) & (xy[:, 1] < 30)
    z[roof] += 6.0
    cloud = PointCloud(np.column_stack([xy, z]), classification=np.zeros(4000, np.uint8))
    g2 = ground_points(cloud)
    assert len(g2) >= 0.95 * (~roof).sum() and np.all(g2.xyz[:, 2] < 2.0)
    noisy = PointCloud(np.vstack([cloud.xyz, [[25, 25, 80.0]]]))
    assert len(remove_outliers(noisy)) < len(noisy)
    c = crop(cloud, (0, 0, 10, 10))
    assert np.all(c.xyz[:, :2] <= 10)
    c2 = crop(cloud, polygon=[(0, 0), (10, 0), (0, 10)])
    assert np.all(c2.xyz[:, 0] + c2.xyz[:, 1] <= 10 + 1e-9)


def test_dem_from_real_cloud_matches_points(shared_data):
    s = ground_surface_from_file(_lidar(shared_data, "pdal_autzen_trim.laz"))
    g = ground_points(read_point_cloud(_lidar(shared_data, "pdal_autzen_trim.laz"))).xyz
    h = s.height(g[:, 0], g[:, 1])
    ok = np.isfinite(h)
    assert ok.mean() > 0.95
    assert np.median(np.abs(h[ok] - g[ok, 2])) < 1.0  # feet, park terrain


def test_ply_ascii_and_binary_round_trip():
    pts = np.array([[1.0, 2.0, 3.0], [4.5, 5.5, 6.5], [-1.0, 0.0, 2.0]])
    cls = np.array([2, 1, 2])
    head = "ply\nformat {}\nelement vertex 3\nproperty double x\nproperty double y\n" \
           "property double z\nproperty uchar classification\nend_header\n"
    ascii_body = "".join(f"{a} {b} {c} {k}\n" for (a, b, c), k in zip(pts, cls, strict=True))
    p1 = parse_ply_bytes((head.format("ascii 1.0") + ascii_body).encode())
    dt = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("classification", "u1")])
    rec = np.array([(*p, k) for p, k in zip(pts, cls, strict=True)], dtype=dt)
    p2 = parse_ply_bytes(head.format("binary_little_endian 1.0").encode() + rec.tobytes())
    for p in (p1, p2):
        np.testing.assert_allclose(p.xyz, pts)
        np.testing.assert_array_equal(p.classification, cls)
    pcd = parse_pcd_bytes(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                          b"WIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA ascii\n1 2 3\n4.5 5.5 6.5\n-1 0 2\n")
    np.testing.assert_allclose(pcd.xyz, pts)
    with pytest.raises(PointCloudError):
        parse_ply_bytes(b"not a ply")


def test_dem_tin_and_pixel_ray_picking(camera_factory, rng):
    cam = camera_factory(height=10.0, tilt=60.0, yaw=0.0, centre_xy=(0.0, -10.0))
    xy = rng.uniform([-20, 0], [20, 60], (6000, 2))
    z = cam.origin[2] + 0.03 * xy[:, 1]
    pts = np.column_stack([cam.origin[0] + xy[:, 0], cam.origin[1] + xy[:, 1], z])
    dem = build_dem(pts, 1.0)
    tin = build_tin(pts)
    target = pts[123]
    uv = cam.project(target[None])
    for surf, tol in ((dem, 0.1), (tin, 0.02)):
        hit = cam.pixel_to_ground(uv, surface=surf)[0]
        assert np.linalg.norm(hit - target) < tol
    C, d = cam.pixel_to_ray(uv)
    idx, perp, depth = nearest_point_to_ray(pts, C, d[0])
    assert idx == 123 and perp < 1e-6 and depth == pytest.approx(np.linalg.norm(target - C))
    assert nearest_point_to_ray(pts, C, -d[0])[0] == -1
