"""``simt calibrate`` / ``simt locate`` end to end through argparse."""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np
import pytest

from simt.commands import calibrate as calibrate_cmd


def _run(argv):
    ap = argparse.ArgumentParser(prog="simt")
    sub = ap.add_subparsers(dest="command", required=True)
    calibrate_cmd.register(sub)
    args = ap.parse_args(argv)
    return args.handler(args)


def _write_csv(path, header, rows):
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def test_calibrate_then_locate(tmp_path, camera_factory, points_factory, rng, capsys):
    cam = camera_factory(tilt=78.0)
    X, uv = points_factory(cam, 12, rng)
    uv_n = uv + rng.normal(0, 0.5, uv.shape)
    gcps = tmp_path / "gcps.csv"
    _write_csv(gcps, ["id", "u", "v", "x", "y", "z"],
               [[f"g{i}", *a, *b] for i, (a, b) in enumerate(zip(uv_n, X, strict=True))])
    out = tmp_path / "calib.json"
    assert _run(["calibrate", "--gcps", str(gcps), "--image-size", "2704x1520",
                 "--crs", "EPSG:32618", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    for key in ("K", "dist", "rvec", "tvec", "origin", "P", "camera_position", "crs",
                "image_size", "reprojection"):
        assert key in doc
    assert doc["reprojection"]["mean_px"] <= 1.0
    assert {"per_point", "mean_px", "rms_px", "mse_px2"} <= set(doc["reprojection"])
    assert "mean" in capsys.readouterr().out

    pix = tmp_path / "pixels.csv"
    _write_csv(pix, ["id", "u", "v"], [["a", *uv[0]], ["b", *uv[1]], ["sky", 1352, 2]])
    world = tmp_path / "world.csv"
    assert _run(["locate", "--calibration", str(out), "--pixels", str(pix),
                 "--out", str(world)]) == 0
    rows = list(csv.DictReader(world.open()))
    assert [r["id"] for r in rows] == ["a", "b", "sky"]
    assert set(rows[0]) >= {"x", "y", "z", "lon", "lat"}
    for r, x in zip(rows[:2], X[:2], strict=True):
        assert abs(float(r["x"]) - x[0]) < 0.3 and abs(float(r["y"]) - x[1]) < 0.3
        assert 40.4 < float(r["lat"]) < 40.6
    assert rows[2]["x"] == ""  # above the horizon: no ground point


@pytest.mark.parametrize(
    "rows, extra, msg",
    [
        ([[1, 2, 3, 4, 5]] * 3, ["--crs", "EPSG:32618"], "at least"),
        ([[i, 2 * i, i, 0, 0] for i in range(8)], [], "CRS"),
    ],
)
def test_calibrate_errors_exit_2(tmp_path, capsys, rows, extra, msg):
    gcps = tmp_path / "g.csv"
    _write_csv(gcps, ["u", "v", "x", "y", "z"], rows)
    code = _run(["calibrate", "--gcps", str(gcps), "--image-size", "640x480", *extra,
                 "--out", str(tmp_path / "c.json")])
    assert code == 2
    assert msg in capsys.readouterr().err


def test_missing_column_is_reported(tmp_path, capsys):
    gcps = tmp_path / "g.csv"
    _write_csv(gcps, ["u", "v", "x", "y"], [[1, 2, 3, 4]])
    assert _run(["calibrate", "--gcps", str(gcps), "--image-size", "640x480", "--crs",
                 "EPSG:32618", "--out", str(tmp_path / "c.json")]) == 2
    assert "lacks column(s) z" in capsys.readouterr().err


def test_locate_on_lidar_surface(tmp_path, camera_factory, shared_data):
    las = shared_data / "lidar" / "pdal_autzen-utm.las"
    if not las.is_file():
        pytest.skip(f"{las} missing")
    from jobs.pointcloud_io import read_point_cloud
    from pipeline.calibration.lidar import ground_points

    g = ground_points(read_point_cloud(las))
    centre = np.median(g.xyz, axis=0)
    cam = camera_factory(origin=np.round(centre), crs="EPSG:26910", height=40.0, tilt=45.0,
                         centre_xy=(0.0, -60.0), yaw=0.0)
    calib = tmp_path / "c.json"
    calib.write_text(json.dumps(cam.to_json()))
    # pixels of ground points near the centre
    near = g.xyz[np.linalg.norm(g.xyz[:, :2] - centre[:2], axis=1) < 40][:20]
    uv = cam.project(near)
    ok = np.all(np.isfinite(uv), axis=1)
    pix = tmp_path / "p.csv"
    _write_csv(pix, ["u", "v"], uv[ok].tolist())
    out = tmp_path / "w.csv"
    assert _run(["locate", "--calibration", str(calib), "--pixels", str(pix), "--surface",
                 str(las), "--surface-kind", "tin", "--nearest-point", "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    got = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in rows])
    # TIN through the same ground points: the true points lie on it
    assert np.nanmax(np.abs(got - near[ok])) < 0.05
    picked = np.array([[float(r["cloud_x"]), float(r["cloud_y"]), float(r["cloud_z"])]
                       for r in rows])
    # the picked cloud points are the ground points themselves (or a point in front of them)
    assert np.median(np.linalg.norm(picked - near[ok], axis=1)) < 0.05


def _brno_lines(shared_data, session, lane_widths):
    """(gt, LINES.json spec) of a BrnoCompSpeed session: VP2 from its measurement lines (and
    the lane-width segments' directions), the scale from the longest along-traffic pair."""
    gt_path = shared_data / "calibration" / "brnocompspeed" / session / "gt_data.json"
    if not gt_path.is_file():
        pytest.skip("BrnoCompSpeed not available")
    from pipeline.calibration.datasets import (
        brno_cross_segments,
        brno_distance_pairs,
        brno_scale_pair,
    )

    gt = json.loads(gt_path.read_text())
    pairs = brno_distance_pairs(gt)
    cross = list(gt["measurementLines"]) + (brno_cross_segments(pairs) if lane_widths else [])
    return gt, {"image_size": [1920, 1080], "lane_lines": gt["laneDivLines"],
                "cross_lines": cross, "known_lengths": [pairs[brno_scale_pair(pairs)]]}


def _calibrate_vp(tmp_path, spec):
    """CALIB.json written by `simt calibrate-vp` for a LINES.json spec (which must succeed)."""
    lines, out = tmp_path / "lines.json", tmp_path / "calib.json"
    lines.write_text(json.dumps(spec))
    assert _run(["calibrate-vp", "--lines", str(lines), "--out", str(out)]) == 0
    return json.loads(out.read_text())


def test_calibrate_vp_cli_on_brnocompspeed(tmp_path, shared_data, capsys):
    from pipeline.calibration.datasets import brno_car_speeds
    from pipeline.calibration.model import Calibration

    gt, spec = _brno_lines(shared_data, "session0_center", lane_widths=True)
    doc = _calibrate_vp(tmp_path, spec)
    assert "camera height" in capsys.readouterr().out
    err = brno_car_speeds(Calibration.from_json(doc), gt)["error_pct"]
    assert np.median(np.abs(err)) < 1.0
    lines, out = tmp_path / "lines.json", tmp_path / "calib.json"
    spec["cross_lines"] = spec["cross_lines"][:1]
    lines.write_text(json.dumps(spec))
    assert _run(["calibrate-vp", "--lines", str(lines), "--out", str(out)]) == 2
    assert "at least 2 lines" in capsys.readouterr().err


def test_ptz_cli_frame(tmp_path, capsys):
    import cv2

    from pipeline.calibration.synthetic import ground_texture, make_camera, render_ground_view

    tex = ground_texture(np.random.default_rng(2), pixels=1024)
    refs = []
    for pan in (-25, 25):
        cam = make_camera(f=600, size=(640, 360), height=15, yaw=pan, tilt=55, centre_xy=(0, 0))
        cv2.imwrite(str(tmp_path / f"ref{pan}.png"), render_ground_view(cam, tex))
        (tmp_path / f"ref{pan}.json").write_text(json.dumps(cam.to_json()))
        refs.append({"name": f"pan{pan}", "image": f"ref{pan}.png", "calibration": f"ref{pan}.json"})
    (tmp_path / "bank.json").write_text(json.dumps({"references": refs, "min_inliers": 25}))
    true = make_camera(f=800, size=(640, 360), height=15, yaw=21, tilt=57, centre_xy=(0, 0))
    cv2.imwrite(str(tmp_path / "frame.png"), render_ground_view(true, tex))
    out = tmp_path / "new.json"
    assert _run(["ptz", "--bank", str(tmp_path / "bank.json"), "--frame",
                 str(tmp_path / "frame.png"), "--out", str(out)]) == 0
    assert "pan25" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["reference"] == "pan25" and abs(doc["K"][0][0] - 800) < 8
    cv2.imwrite(str(tmp_path / "black.png"), np.zeros((360, 640), np.uint8))
    assert _run(["ptz", "--bank", str(tmp_path / "bank.json"), "--frame",
                 str(tmp_path / "black.png"), "--out", str(out)]) == 2
    assert "SIFT features" in capsys.readouterr().err


def test_ptz_cli_video_detects_camera_move(tmp_path):
    import cv2

    from pipeline.calibration.synthetic import ground_texture, make_camera, render_ground_view

    tex = ground_texture(np.random.default_rng(4), pixels=1024)

    def cam(pan):
        return make_camera(f=600, size=(640, 360), height=15, yaw=pan, tilt=55, centre_xy=(0, 0))

    refs = []
    for pan in (0, 25):
        cv2.imwrite(str(tmp_path / f"r{pan}.png"), render_ground_view(cam(pan), tex))
        refs.append({"name": f"pan{pan}", "image": f"r{pan}.png",
                     "calibration": cam(pan).to_json()})
    (tmp_path / "bank.json").write_text(json.dumps({"references": refs, "min_inliers": 25}))
    video = tmp_path / "v.avi"
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 360))
    assert vw.isOpened()
    for i in range(24):
        g = render_ground_view(cam(2.0 if i < 12 else 22.0), tex)
        vw.write(cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))
    vw.release()
    out = tmp_path / "ptz"
    assert _run(["ptz", "--bank", str(tmp_path / "bank.json"), "--video", str(video),
                 "--every", "3", "--out", str(out)]) == 0
    seg = json.loads((out / "segments.json").read_text())["segments"]
    assert [s["reference"] for s in seg] == ["pan0", "pan25"]
    assert seg[1]["frame"] == 12
    for s in seg:
        assert (out / s["calibration"]).is_file()


def test_calibrate_intrinsics_cli(tmp_path, capsys):
    import cv2

    from pipeline.calibration.synthetic import render_checkerboard_views

    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    for i, img in enumerate(render_checkerboard_views(K, [-0.15, 0.03, 0, 0, 0], (640, 480), n=6)):
        cv2.imwrite(str(tmp_path / f"b{i}.png"), img)
    out = tmp_path / "K.json"
    assert _run(["calibrate-intrinsics", "--images", str(tmp_path), "--pattern", "9x6",
                 "--model", "k1k2", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert abs(doc["K"][0][0] - 600.0) < 10 and doc["rms_px"] < 0.5
    assert "rms" in capsys.readouterr().out
    # the file feeds `simt calibrate --intrinsics`
    from pipeline.calibration.intrinsics import intrinsics_from_json

    assert intrinsics_from_json(doc).dist[0] < -0.1


def test_calibrate_vp_cli_warns_when_the_focal_length_is_assumed(tmp_path, shared_data, capsys):
    from pipeline.calibration.datasets import brno_car_speeds
    from pipeline.calibration.model import Calibration

    # session 4's measurement lines are nearly parallel in the image: f is not measurable
    gt, spec = _brno_lines(shared_data, "session4_center", lane_widths=False)
    doc = _calibrate_vp(tmp_path, spec)
    assert "focal length cannot be measured" in capsys.readouterr().err
    assert doc["focal_assumed"] is True
    assert np.median(np.abs(brno_car_speeds(Calibration.from_json(doc), gt)["error_pct"])) < 1.0
    doc = _calibrate_vp(tmp_path, {**spec, "focal_px": 4000.0})
    assert "cannot be measured" not in capsys.readouterr().err
    assert Calibration.from_json(doc).K[0, 0] == pytest.approx(4000.0)
