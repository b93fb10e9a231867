"""Adapters from public datasets' calibration records to :class:`Calibration`.

The records are already-decoded JSON (the caller reads the files): TUM Traffic
(Providentia++/A9) camera and LiDAR calibration files, the mmdetection3d ``*_infos``
records of KITTI and nuScenes, and BrnoCompSpeed ground truth / system calibrations.
They let us check our projection and calibration code against known cameras.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.calibration.errors import CalibrationError
from pipeline.calibration.model import Calibration, rvec_from_rotation

FloatArray = NDArray[np.float64]


def project_homogeneous(P: ArrayLike, X: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Reference projection ``x ~ P [X; 1]`` (what the datasets' own tools do).

    Parameters
    ----------
    P : array_like, shape (3, 4) or (4, 4)
    X : array_like, shape (N, 3)

    Returns
    -------
    uv : ndarray, shape (N, 2)
    depth : ndarray, shape (N,)
        Third homogeneous coordinate (positive in front of the camera when ``det(P[:, :3]) > 0``).
    """
    Pm = np.asarray(P, dtype=float)[:3]
    Xa = np.asarray(X, dtype=float).reshape(-1, 3)
    Xh = np.column_stack([Xa, np.ones(len(Xa))])
    h = Xh @ Pm.T
    return h[:, :2] / h[:, 2:3], h[:, 2]


def calibration_from_extrinsic(
    K: ArrayLike, T_world_to_cam: ArrayLike, *, dist: ArrayLike | None = None,
    image_size: tuple[int, int] | None = None, crs: str | None = None,
    origin: ArrayLike = (0.0, 0.0, 0.0),
) -> Calibration:
    """Camera from a 3×3 ``K`` and a 4×4 (or 3×4) world→camera rigid transform.

    Parameters
    ----------
    K : array_like, shape (3, 3) (or 3×4/4×4 with the 3×3 block used)
    T_world_to_cam : array_like, shape (4, 4) or (3, 4)
    dist : array_like, optional
    image_size : tuple of int, optional
    crs : str, optional
    origin : array_like, shape (3,)
        Local origin; the transform must act on origin-shifted points.

    Returns
    -------
    Calibration
    """
    Km = np.asarray(K, dtype=float)[:3, :3]
    T = np.asarray(T_world_to_cam, dtype=float)
    if T.shape not in ((4, 4), (3, 4)):
        raise CalibrationError(f"extrinsic transform must be 4x4 or 3x4, got {T.shape}")
    return Calibration(K=Km, dist=np.zeros(5) if dist is None else np.asarray(dist, float),
                       rvec=rvec_from_rotation(T[:3, :3]), tvec=T[:3, 3].copy(),
                       origin=np.asarray(origin, dtype=float), crs=crs, image_size=image_size)


# --------------------------------------------------------------------------- TUM Traffic
def tumtraf_projections(camera: Mapping[str, Any]) -> dict[str, FloatArray]:
    """All valid 3×4 projection matrices of a TUM Traffic camera file.

    Parameters
    ----------
    camera : mapping
        Decoded ``s110_camera_*.json`` / ``s040_*`` / ``s050_*``.

    Returns
    -------
    dict
        Key (e.g. ``"projection_from_s110_lidar_ouster_south"``) → matrix. Placeholder
        matrices (all −1) are skipped.
    """
    out: dict[str, FloatArray] = {}
    for key, val in camera.items():
        if not key.startswith("projection"):
            continue
        P = np.asarray(val, dtype=float)
        if P.shape != (3, 4) or np.allclose(P, -1.0):
            continue
        out[key] = P
    return out


def tumtraf_image_size(camera: Mapping[str, Any]) -> tuple[int, int]:
    """``(image_width, image_height)`` of a TUM Traffic camera file."""
    return int(camera["image_width"]), int(camera["image_height"])


# --------------------------------------------------------------------------- mmdet3d infos
def kitti_camera(infos: Mapping[str, Any], cam: str = "CAM2") -> tuple[Calibration, FloatArray]:
    """KITTI camera from an mmdetection3d ``*_infos`` record (LiDAR frame as world).

    Parameters
    ----------
    infos : mapping
        Decoded ``000008_infos.json``.
    cam : str, default "CAM2"

    Returns
    -------
    calibration : Calibration
        ``K`` and pose decomposed from the record's ``lidar2img`` (it holds the rectified
        camera's baseline offset, so the pose is not ``lidar2cam`` itself).
    lidar2img : ndarray, shape (3, 4)
        The record's reference projection.
    """
    rec = infos["data_list"][0]["images"][cam]
    P = np.asarray(rec["lidar2img"], dtype=float)[:3]
    cal = Calibration.from_projection_matrix(
        P, image_size=(int(rec.get("width", 1242)), int(rec.get("height", 375))))
    return cal, P


def nuscenes_camera(
    infos: Mapping[str, Any], cam: str = "CAM_FRONT", image_size: tuple[int, int] = (1600, 900)
) -> tuple[Calibration, FloatArray]:
    """nuScenes camera (LiDAR frame as world) from ``cam2img`` and ``lidar2cam``.

    Parameters
    ----------
    infos : mapping
        Decoded ``*_infos.json``.
    cam : str
        Camera channel.
    image_size : tuple of int
        nuScenes images are 1600×900.

    Returns
    -------
    calibration : Calibration
    lidar2img : ndarray, shape (3, 4)
        ``cam2img @ lidar2cam`` (the mmdet3d reference projection).
    """
    rec = infos["data_list"][0]["images"][cam]
    K = np.asarray(rec["cam2img"], dtype=float)[:3, :3]
    T = np.asarray(rec["lidar2cam"], dtype=float)
    cal = calibration_from_extrinsic(K, T, image_size=image_size)
    P = K @ T[:3]
    return cal, P




# --------------------------------------------------------------------------- BrnoCompSpeed
def brno_published_camera(
    calib: Mapping[str, Any], image_size: tuple[int, int] = (1920, 1080)
) -> Calibration:
    """Our camera model for a published BrnoCompSpeed ``camera_calibration`` block.

    The block holds ``vp1``, ``vp2``, ``pp`` and ``scale``. In the dataset's convention,
    road-plane points are intersected in the camera frame (pixel units, image plane at
    ``z = f``) with the plane ``n·X + 10 = 0`` (``n`` the unit VP3 direction) and distances
    are multiplied by ``scale`` to give metres. The camera height in metres is therefore
    ``scale · |n·(pp, 0) + 10|``; with it, our :class:`Calibration` gives the same metric
    road plane.

    Parameters
    ----------
    calib : mapping
        ``{"vp1": [..], "vp2": [..], "pp": [..], "scale": s}``.
    image_size : tuple of int

    Returns
    -------
    Calibration
    """
    from pipeline.calibration.vanishing import camera_from_vanishing_points, rescale

    vp1 = np.asarray(calib["vp1"], dtype=float)[:2]
    vp2 = np.asarray(calib["vp2"], dtype=float)[:2]
    pp = np.asarray(calib["pp"], dtype=float)[:2]
    unit = camera_from_vanishing_points(vp1, vp2, image_size, pp=pp, height=1.0)
    f = float(unit.K[0, 0])
    vp3w = np.cross(np.r_[vp1 - pp, f], np.r_[vp2 - pp, f])
    vp3 = vp3w[:2] / vp3w[2] * f + pp
    n = np.r_[vp3 - pp, f]
    n = n / np.linalg.norm(n)
    height = float(calib["scale"]) * abs(float(n @ np.r_[pp, 0.0]) + 10.0)
    cal = rescale(unit, height)
    cal.extra.update({"method": "brno_published", "vp1": vp1.tolist(), "vp2": vp2.tolist(),
                      "scale": float(calib["scale"])})
    return cal


def _line_cross(a: FloatArray, b: FloatArray) -> FloatArray | None:
    p = np.cross(a, b)
    if abs(p[2]) < 1e-12:
        return None
    return np.asarray(p[:2] / p[2], dtype=float)


def brno_car_speeds(cal: Calibration, gt: Mapping[str, Any]) -> dict[str, FloatArray]:
    """Speeds of BrnoCompSpeed ground-truth cars from their measurement-line crossing times.

    For every valid car, the lane centre's crossing with each measurement line is found on
    the road plane (midpoint, on the ground, of the lane's two divider lines' intersections
    with the measurement line); the speed is the ground distance between the first and last
    crossing divided by the time between them.

    Parameters
    ----------
    cal : Calibration
        Any camera (ours, or :func:`brno_published_camera`) with the road plane as ground.
    gt : mapping
        Decoded ``gt_data.json``.

    Returns
    -------
    dict
        ``car_id``, ``measured_kmh``, ``truth_kmh``, ``error_pct`` (arrays over valid cars with
        at least two crossings on usable lanes).
    """
    div = np.asarray(gt["laneDivLines"], dtype=float)
    mls = np.asarray(gt["measurementLines"], dtype=float)
    invalid = set(gt.get("invalidLanes") or [])
    cache: dict[tuple[int, int, int], FloatArray] = {}

    def crossing(lane_lo: int, lane_hi: int, ml: int) -> FloatArray:
        key = (lane_lo, lane_hi, ml)
        if key not in cache:
            qa = _line_cross(div[lane_lo], mls[ml])
            qb = _line_cross(div[lane_hi], mls[ml])
            if qa is None or qb is None:
                cache[key] = np.full(3, np.nan)
            else:
                g = cal.pixel_to_ground(np.vstack([qa, qb]))
                cache[key] = 0.5 * (g[0] + g[1])
        return cache[key]

    ids: list[int] = []
    meas: list[float] = []
    truth: list[float] = []
    for car in gt["cars"]:
        if not car.get("valid", True):
            continue
        lanes = [int(i) for i in car.get("laneIndex", [])]
        if not lanes or any(i in invalid for i in lanes):
            continue
        lo, hi = min(lanes), max(lanes) + 1
        if hi >= len(div):
            continue
        ints = sorted(car["intersections"], key=lambda it: it["videoTime"])
        if len(ints) < 2:
            continue
        first, last = ints[0], ints[-1]
        dt = float(last["videoTime"]) - float(first["videoTime"])
        if dt <= 0:
            continue
        pa = crossing(lo, hi, int(first["measurementLineId"]))
        pb = crossing(lo, hi, int(last["measurementLineId"]))
        d = float(np.linalg.norm(pa - pb))
        if not np.isfinite(d):
            continue
        ids.append(int(car.get("carId", len(ids))))
        meas.append(d / dt * 3.6)
        truth.append(float(car["speed"]))
    m = np.asarray(meas, dtype=float)
    t = np.asarray(truth, dtype=float)
    return {"car_id": np.asarray(ids), "measured_kmh": m, "truth_kmh": t,
            "error_pct": 100.0 * (m - t) / t}


def brno_distance_pairs(gt: Mapping[str, Any]) -> list[dict[str, Any]]:
    """``distanceMeasurement`` entries as known lengths ``{"p1", "p2", "length_m", "toVP1"}``."""
    out = []
    for d in gt["distanceMeasurement"]:
        p1 = np.asarray(d["p1"], dtype=float)
        p2 = np.asarray(d["p2"], dtype=float)
        out.append({"p1": (p1[:2] / p1[2]).tolist(), "p2": (p2[:2] / p2[2]).tolist(),
                    "length_m": float(d["distance"]), "toVP1": bool(d["toVP1"])})
    return out



def brno_scale_pair(pairs: list[dict[str, Any]]) -> int:
    """Index of the ONE distance pair used for the scale: the longest along the traffic.

    Rule (fixed in advance, no ground truth involved): among pairs running towards VP1, the
    longest in metres (a length's relative error shrinks with its size), ties broken by the
    longest image distance (least relative click error).

    Parameters
    ----------
    pairs : list of dict
        From :func:`brno_distance_pairs`.

    Returns
    -------
    int
    """
    best, key = -1, (-1.0, -1.0)
    for i, p in enumerate(pairs):
        if not p["toVP1"]:
            continue
        k = (round(float(p["length_m"]), 1), float(np.linalg.norm(np.subtract(p["p1"], p["p2"]))))
        if k > key:
            best, key = i, k
    if best < 0:
        raise CalibrationError("no distance pair along the traffic direction (toVP1)")
    return best


def brno_cross_segments(pairs: list[dict[str, Any]]) -> list[list[list[float]]]:
    """Image segments of the distance pairs across the traffic (their directions only)."""
    return [[p["p1"], p["p2"]] for p in pairs if not p["toVP1"]]


__all__ = [
    "brno_car_speeds",
    "brno_cross_segments",
    "brno_distance_pairs",
    "brno_published_camera",
    "brno_scale_pair",
    "calibration_from_extrinsic",
    "kitti_camera",
    "nuscenes_camera",
    "project_homogeneous",
    "tumtraf_image_size",
    "tumtraf_projections",
]
