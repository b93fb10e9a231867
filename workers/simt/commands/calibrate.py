"""``simt calibrate``, ``simt calibrate-intrinsics``, ``simt locate``, ``simt calibrate-vp``, ``simt ptz``.

* ``simt calibrate --gcps GCPS.csv --image-size WxH [--crs EPSG:N] [--intrinsics K.json]
  --out CALIB.json`` — camera from ground control points (columns ``u,v,x,y,z``, optional ``id``).
* ``simt calibrate-intrinsics --images DIR --pattern 9x6 --out K.json`` — checkerboard intrinsics.
* ``simt locate --calibration CALIB.json --pixels PIXELS.csv [--surface CLOUD] --out WORLD.csv``
  — pixels (columns ``u,v``, optional ``id``) to ``x,y,z,lon,lat``.
* ``simt calibrate-vp --lines LINES.json --out CALIB.json`` — calibration without LiDAR from
  lane lines, cross lines and one known length.
* ``simt ptz --bank BANK.json (--frame IMAGE | --video VIDEO) --out CALIB.json`` — PTZ
  recalibration against a bank of calibrated reference views.

See ``docs/calibration.md`` for the file formats.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import SimtError

Handler = Callable[[argparse.Namespace], int]


# --------------------------------------------------------------------------- helpers
def _fail(cmd: str, msg: str) -> int:
    print(f"simt {cmd}: error: {msg}", file=sys.stderr)
    return 2


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().replace("×", "x").split("x")
        size = (int(w), int(h))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"image size must look like 1920x1080, got {text!r}") from exc
    if size[0] <= 0 or size[1] <= 0:
        raise argparse.ArgumentTypeError("image size must be positive")
    return size


def read_table(path: Path, required: Sequence[str]) -> tuple[dict[str, np.ndarray], list[str] | None]:
    """Read a CSV with numeric ``required`` columns and an optional ``id`` column.

    Parameters
    ----------
    path : Path
        CSV file with a header row (column names are case-insensitive, spaces trimmed).
    required : sequence of str
        Numeric columns that must be present.

    Returns
    -------
    columns : dict of ndarray
        One float array per required column.
    ids : list of str or None
        The ``id`` column when present.
    """
    if not path.is_file():
        raise SimtError(f"file not found: {path}")
    with path.open(newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None:
            raise SimtError(f"{path.name} is empty")
        norm = {name: name.strip().lower() for name in reader.fieldnames}
        missing = [c for c in required if c not in norm.values()]
        if missing:
            raise SimtError(
                f"{path.name} lacks column(s) {', '.join(missing)}; has {', '.join(reader.fieldnames)}"
            )
        cols: dict[str, list[float]] = {c: [] for c in required}
        ids: list[str] = []
        has_id = "id" in norm.values()
        for lineno, row in enumerate(reader, start=2):
            r = {norm[k]: (v or "").strip() for k, v in row.items() if k is not None}
            if not any(r.values()):
                continue
            for c in required:
                try:
                    cols[c].append(float(r[c]))
                except ValueError as exc:
                    raise SimtError(f"{path.name} line {lineno}: column {c} is not a number: {r[c]!r}") from exc
            if has_id:
                ids.append(r.get("id", ""))
    return {c: np.asarray(v, dtype=float) for c, v in cols.items()}, (ids if has_id else None)


def _load_json(path: Path) -> Any:
    if not path.is_file():
        raise SimtError(f"file not found: {path}")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise SimtError(f"{path.name} is not valid JSON: {exc}") from exc


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n",
                    encoding="utf-8")


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.9g}"


# --------------------------------------------------------------------------- calibrate
def cmd_calibrate(args: argparse.Namespace) -> int:
    """Handler of ``simt calibrate``."""
    from pipeline.calibration.gcp import calibrate_from_gcps
    from pipeline.calibration.intrinsics import intrinsics_from_json, intrinsics_preset

    try:
        cols, ids = read_table(Path(args.gcps), ("u", "v", "x", "y", "z"))
        intr = None
        if args.intrinsics:
            intr = intrinsics_from_json(_load_json(Path(args.intrinsics)))
        elif args.preset:
            intr = intrinsics_preset(args.preset, args.image_size)
        res = calibrate_from_gcps(
            np.column_stack([cols["u"], cols["v"]]),
            np.column_stack([cols["x"], cols["y"], cols["z"]]),
            args.image_size, crs=args.crs, allow_local=args.local, intrinsics=intr,
            estimate=args.estimate, ids=ids, ransac=False if args.no_ransac else None,
            ransac_threshold_px=args.ransac_threshold, leave_one_out=not args.no_loo,
        )
    except SimtError as exc:
        return _fail("calibrate", str(exc))
    cal = res.calibration
    _write_json(Path(args.out), cal.to_json())
    rep = cal.reprojection or {}
    pos = cal.camera_position
    print(f"calibrated from {rep.get('n_inliers')}/{rep.get('n_points')} GCPs "
          f"(estimate={rep.get('estimate')}, ransac={rep.get('ransac')})")
    print(f"reprojection: mean {rep['mean_px']:.3f} px, rms {rep['rms_px']:.3f} px, "
          f"mse {rep['mse_px2']:.3f} px^2"
          + (f", leave-one-out mean {rep['loo_mean_px']:.3f} px" if rep.get("loo_mean_px") else ""))
    print(f"camera position: {pos[0]:.3f} {pos[1]:.3f} {pos[2]:.3f} ({cal.crs or 'local'}); "
          f"f = {cal.K[0, 0]:.1f} px")
    for p in rep.get("per_point", []):
        if not p["inlier"]:
            print(f"  outlier GCP {p['id']}: {p['error_px']:.1f} px", file=sys.stderr)
    print(f"wrote {args.out}")
    return 0


# --------------------------------------------------------------------------- locate
def _surface_from_args(args: argparse.Namespace, crs: str | None) -> Any:
    if not args.surface:
        return None
    p = Path(args.surface)
    if p.suffix.lower() == ".json":
        from pipeline.calibration.surface import surface_from_json

        return surface_from_json(_load_json(p))
    from jobs.pointcloud_io import ground_surface_from_file

    return ground_surface_from_file(p, crs=crs, file_crs=args.surface_crs, kind=args.surface_kind,
                                    cell=args.dem_cell)


def _nearest_cloud_points(args: argparse.Namespace, cal: Any, u: np.ndarray, v: np.ndarray
                          ) -> dict[str, np.ndarray]:
    """For GCP picking: the (raw, unfiltered) cloud point nearest to each pixel's ray."""
    from jobs.pointcloud_io import read_point_cloud
    from pipeline.calibration.lidar import nearest_point_to_ray, reproject_cloud, same_crs

    if not args.surface or Path(args.surface).suffix.lower() == ".json":
        raise SimtError("--nearest-point needs --surface with a point cloud file")
    cloud = read_point_cloud(Path(args.surface), crs=args.surface_crs)
    if cal.crs is not None:
        if cloud.crs is None:
            cloud = cloud.with_crs(cal.crs)
        elif not same_crs(cloud.crs, cal.crs):
            cloud = reproject_cloud(cloud, cal.crs)
    C, dirs = cal.pixel_to_ray(np.column_stack([u, v]))
    out = {k: np.full(len(u), np.nan) for k in ("cloud_x", "cloud_y", "cloud_z", "cloud_ray_dist")}
    for i, d in enumerate(dirs):
        if not np.all(np.isfinite(d)):
            continue
        j, perp, _ = nearest_point_to_ray(cloud.xyz, C, d, max_angle_deg=args.max_angle)
        if j >= 0:
            out["cloud_x"][i], out["cloud_y"][i], out["cloud_z"][i] = cloud.xyz[j]
            out["cloud_ray_dist"][i] = perp
    return out


def cmd_locate(args: argparse.Namespace) -> int:
    """Handler of ``simt locate``."""
    from pipeline.calibration.model import Calibration
    from pipeline.georef import pixels_to_world

    try:
        cal = Calibration.from_json(_load_json(Path(args.calibration)))
        cols, ids = read_table(Path(args.pixels), ("u", "v"))
        surface = _surface_from_args(args, cal.crs)
        world = pixels_to_world(cal, cols["u"], cols["v"], surface=surface)
        if args.nearest_point:
            world.update(_nearest_cloud_points(args, cal, cols["u"], cols["v"]))
    except SimtError as exc:
        return _fail("locate", str(exc))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    n_miss = int(np.sum(~np.isfinite(world["x"])))
    with out.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        extra = ["cloud_x", "cloud_y", "cloud_z", "cloud_ray_dist"] if args.nearest_point else []
        head = (["id"] if ids is not None else []) + ["u", "v", "x", "y", "z", "lon", "lat"] + extra
        w.writerow(head)
        for i in range(len(cols["u"])):
            row = [ids[i]] if ids is not None else []
            row += [_fmt(cols["u"][i]), _fmt(cols["v"][i])]
            row += [_fmt(world[k][i]) for k in ("x", "y", "z")]
            row += [f"{world[k][i]:.9f}" if math.isfinite(world[k][i]) else "" for k in ("lon", "lat")]
            row += [_fmt(world[k][i]) for k in extra]
            w.writerow(row)
    print(f"located {len(cols['u']) - n_miss}/{len(cols['u'])} pixels on the "
          f"{'surface ' + Path(args.surface).name if args.surface else 'ground plane'}; wrote {out}")
    if n_miss:
        print(f"  {n_miss} pixel(s) have no ground intersection (above the horizon or off the "
              "surface): empty cells", file=sys.stderr)
    return 0


# --------------------------------------------------------------------------- vanishing points
def cmd_calibrate_vp(args: argparse.Namespace) -> int:
    """Handler of ``simt calibrate-vp``."""
    from pipeline.calibration.vanishing import calibrate_from_lines_json

    try:
        spec = _load_json(Path(args.lines))
        if args.image_size:
            spec["image_size"] = list(args.image_size)
        res = calibrate_from_lines_json(spec)
    except SimtError as exc:
        return _fail("calibrate-vp", str(exc))
    cal = res.calibration
    _write_json(Path(args.out), cal.to_json())
    print(f"f = {res.focal_px:.1f} px, camera height = {res.camera_height_m:.3f} m, "
          f"tilt = {res.tilt_deg:.2f} deg, vp1 = ({res.vp1[0]:.1f}, {res.vp1[1]:.1f}), "
          + (f"vp2 = ({res.vp2[0]:.1f}, {res.vp2[1]:.1f})" if res.vp2.size == 2
             else f"vp2 at infinity towards ({res.vp2[0]:.3f}, {res.vp2[1]:.3f})"))
    if res.focal_assumed:
        print(
            "simt calibrate-vp: warning: the cross lines are nearly parallel in the image, so "
            f"the focal length cannot be measured; assumed f = {res.focal_px:.0f} px (the image "
            "diagonal; give a known one as focal_px in LINES.json). Distances and speeds along "
            "the traffic do not depend on it, distances across the traffic do.",
            file=sys.stderr,
        )
    print(f"wrote {args.out}")
    return 0


# --------------------------------------------------------------------------- PTZ
def _read_image(path: Path) -> np.ndarray:
    import cv2

    if not path.is_file():
        raise SimtError(f"image not found: {path}")
    img = cv2.imdecode(np.frombuffer(path.read_bytes(), dtype=np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise SimtError(f"cannot decode image {path}")
    return np.asarray(img)


def _load_bank(path: Path) -> Any:
    from pipeline.calibration.model import Calibration
    from pipeline.calibration.ptz import ReferenceBank, ReferenceView

    spec = _load_json(path)
    refs = spec.get("references") if isinstance(spec, dict) else None
    if not refs:
        raise SimtError(f"{path.name} must hold {{'references': [{{name, image, calibration}}]}}")
    views = []
    for r in refs:
        img = _read_image((path.parent / r["image"]).resolve())
        cal_obj = r["calibration"]
        if isinstance(cal_obj, str):
            cal_obj = _load_json((path.parent / cal_obj).resolve())
        views.append(ReferenceView(name=str(r.get("name", r["image"])), image=img,
                                   calibration=Calibration.from_json(cal_obj)))
    return ReferenceBank(views, min_inliers=spec.get("min_inliers", 30))


def cmd_ptz(args: argparse.Namespace) -> int:
    """Handler of ``simt ptz``."""
    try:
        bank = _load_bank(Path(args.bank))
        if args.min_inliers is not None:
            bank.min_inliers = args.min_inliers
        if args.frame:
            m = bank.recalibrate(_read_image(Path(args.frame)))
            _write_json(Path(args.out), m.calibration.to_json())
            print(f"matched reference {m.reference!r} with {m.inliers} inliers "
                  f"(next best {m.runner_up!r}: {m.runner_up_inliers}); "
                  f"reprojection of the homography {m.homography_rms_px:.2f} px; wrote {args.out}")
            return 0
        return _ptz_video(args, bank)
    except SimtError as exc:
        return _fail("ptz", str(exc))


def _ptz_video(args: argparse.Namespace, bank: Any) -> int:
    import cv2

    from pipeline.calibration.ptz import MotionDetector

    cap = cv2.VideoCapture(str(args.video))
    if not cap.isOpened():
        raise SimtError(f"cannot open video {args.video}")
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    det: MotionDetector | None = None
    segments: list[dict[str, Any]] = []
    frame_idx = -1
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            frame_idx += 1
            if frame_idx % max(1, args.every) != 0:
                continue
            gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            if det is not None and not det.moved(gray):
                continue
            try:
                m = bank.recalibrate(gray)
            except SimtError as exc:
                segments.append({"frame": frame_idx, "time_s": frame_idx / fps, "error": str(exc)})
                det = MotionDetector(gray)
                continue
            name = f"calib_{frame_idx:06d}.json"
            _write_json(out_dir / name, m.calibration.to_json())
            segments.append({"frame": frame_idx, "time_s": frame_idx / fps,
                             "reference": m.reference, "inliers": m.inliers, "calibration": name})
            det = MotionDetector(gray)
    finally:
        cap.release()
    _write_json(out_dir / "segments.json", {"segments": segments})
    print(f"{len(segments)} camera view(s) over {frame_idx + 1} frames; wrote {out_dir / 'segments.json'}")
    return 0


# --------------------------------------------------------------------------- intrinsics
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def cmd_calibrate_intrinsics(args: argparse.Namespace) -> int:
    """Handler of ``simt calibrate-intrinsics`` (checkerboard)."""
    from pipeline.calibration.intrinsics import calibrate_checkerboard

    try:
        paths: list[Path] = []
        for item in args.images:
            p = Path(item)
            if p.is_dir():
                paths += sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES)
            else:
                paths.append(p)
        if not paths:
            raise SimtError("no checkerboard images given")
        images = [_read_image(p) for p in paths]
        try:
            cols, rows = (int(x) for x in args.pattern.lower().split("x"))
        except ValueError as exc:
            raise SimtError(f"--pattern must look like 9x6 (inner corners), got {args.pattern!r}") from exc
        res = calibrate_checkerboard(images, (cols, rows), args.square, model=args.model)
    except SimtError as exc:
        return _fail("calibrate-intrinsics", str(exc))
    _write_json(Path(args.out), res.to_json())
    print(f"checkerboard found in {len(res.per_view_rms_px)}/{len(images)} images; "
          f"rms {res.rms_px:.3f} px; fx {res.K[0, 0]:.1f} fy {res.K[1, 1]:.1f} "
          f"cx {res.K[0, 2]:.1f} cy {res.K[1, 2]:.1f}; dist {np.round(res.dist, 5).tolist()}")
    print(f"wrote {args.out}")
    return 0


# --------------------------------------------------------------------------- register
def register(subparsers: Any) -> None:
    """Add ``calibrate``, ``calibrate-intrinsics``, ``locate``, ``calibrate-vp`` and ``ptz``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers()``.
    """
    p = subparsers.add_parser(
        "calibrate", help="camera calibration from ground control points",
        description="Calibrate a camera from 2D-3D ground control points (GCPS.csv columns "
                    "u,v,x,y,z, optional id) and write CALIB.json.")
    p.add_argument("--gcps", required=True, help="GCPS.csv: u,v,x,y,z[,id]")
    p.add_argument("--image-size", required=True, type=_parse_size, help="WxH, e.g. 2704x1520")
    p.add_argument("--crs", help="CRS of x,y,z, e.g. EPSG:3424 (required unless --local)")
    p.add_argument("--local", action="store_true",
                   help="x,y,z are in a local metric frame without CRS (no lon/lat)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--intrinsics", help="K.json with K and dist (or fx,fy,cx,cy; or preset)")
    g.add_argument("--preset", help="known camera preset (see docs/calibration.md)")
    p.add_argument("--estimate", choices=["none", "f", "f_k1", "full"],
                   help="intrinsics estimated with the pose (default: none with --intrinsics, else f)")
    p.add_argument("--ransac-threshold", type=float, help="RANSAC inlier threshold in px")
    p.add_argument("--no-ransac", action="store_true", help="never reject points as outliers")
    p.add_argument("--no-loo", action="store_true", help="skip leave-one-out errors")
    p.add_argument("--out", required=True, help="output CALIB.json")
    p.set_defaults(handler=cmd_calibrate)

    p = subparsers.add_parser(
        "calibrate-intrinsics", help="lens intrinsics and distortion from checkerboard images",
        description="Zhang checkerboard calibration: writes K.json (K, dist, rms) for "
                    "`simt calibrate --intrinsics`.")
    p.add_argument("--images", nargs="+", required=True, help="image files or folders")
    p.add_argument("--pattern", required=True, help="inner corners COLSxROWS, e.g. 9x6")
    p.add_argument("--square", type=float, default=1.0, help="square size (any unit)")
    p.add_argument("--model", choices=["k1", "k1k2", "k1k2p", "k1k2k3p"], default="k1k2p",
                   help="distortion terms to estimate")
    p.add_argument("--out", required=True, help="output K.json")
    p.set_defaults(handler=cmd_calibrate_intrinsics)

    p = subparsers.add_parser(
        "locate", help="pixels to world coordinates (x,y,z,lon,lat)",
        description="Intersect pixel rays with the ground (plane of the calibration, or a "
                    "LiDAR surface) and write x,y,z (CRS) and lon,lat (WGS84) per pixel.")
    p.add_argument("--calibration", required=True, help="CALIB.json")
    p.add_argument("--pixels", required=True, help="PIXELS.csv: u,v[,id]")
    p.add_argument("--surface", help="ground: LAS/LAZ/PLY/PCD cloud, or a ground JSON block")
    p.add_argument("--surface-crs", help="CRS of the cloud when the file stores none")
    p.add_argument("--surface-kind", choices=["dem", "tin"], default="dem")
    p.add_argument("--dem-cell", type=float, help="DEM cell size in CRS units")
    p.add_argument("--nearest-point", action="store_true",
                   help="also write the cloud point nearest to each pixel's ray (GCP picking)")
    p.add_argument("--max-angle", type=float, default=0.5,
                   help="--nearest-point: max angle between ray and point, degrees")
    p.add_argument("--out", required=True, help="output WORLD.csv")
    p.set_defaults(handler=cmd_locate)

    p = subparsers.add_parser(
        "calibrate-vp", help="calibration without LiDAR from lines and one known length",
        description="Vanishing-point calibration: >=2 lane lines (VP1), >=2 cross lines (VP2) "
                    "and one known length on the road give f, rotation and scale.")
    p.add_argument("--lines", required=True, help="LINES.json (see docs/calibration.md)")
    p.add_argument("--image-size", type=_parse_size, help="WxH (overrides LINES.json)")
    p.add_argument("--out", required=True, help="output CALIB.json")
    p.set_defaults(handler=cmd_calibrate_vp)

    p = subparsers.add_parser(
        "ptz", help="PTZ recalibration against calibrated reference views",
        description="Match a frame (or every camera move in a video) to a bank of calibrated "
                    "reference views with SIFT + RANSAC homography and compose the calibration.")
    p.add_argument("--bank", required=True, help="BANK.json: {references: [{name, image, calibration}]}")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--frame", help="image of the current view")
    src.add_argument("--video", help="video: recalibrate whenever the camera moves")
    p.add_argument("--every", type=int, default=5, help="video: check every N-th frame")
    p.add_argument("--min-inliers", type=int, help="refuse matches with fewer RANSAC inliers")
    p.add_argument("--out", required=True, help="CALIB.json (--frame) or output folder (--video)")
    p.set_defaults(handler=cmd_ptz)


__all__ = [
    "cmd_calibrate",
    "cmd_calibrate_intrinsics",
    "cmd_calibrate_vp",
    "cmd_locate",
    "cmd_ptz",
    "read_table",
    "register",
]
