"""Camera intrinsics: checkerboard calibration, presets, and point undistortion.

Everything here works on arrays (images already decoded by the caller). Point
undistortion is done for sparse points only (never whole frames), which is what
georeferencing needs and is orders of magnitude cheaper than remapping images.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.calibration.errors import CalibrationError, InsufficientPointsError

FloatArray = NDArray[np.float64]

#: Distortion vector lengths accepted by OpenCV.
VALID_DIST_LENGTHS = (0, 4, 5, 8, 12, 14)

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 40, 1e-9)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics with OpenCV distortion.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        Camera matrix.
    dist : ndarray, shape (n,)
        OpenCV distortion coefficients ``k1, k2, p1, p2[, k3, ...]`` (n in 0, 4, 5, 8, 12, 14).
    image_size : tuple of int or None
        ``(width, height)`` in pixels when known.
    rms_px : float or None
        RMS reprojection error of the calibration that produced these values.
    source : str
        Where the values come from (``"checkerboard"``, ``"preset:<name>"``, ``"json"``...).
    """

    K: FloatArray
    dist: FloatArray
    image_size: tuple[int, int] | None = None
    rms_px: float | None = None
    source: str = "given"
    per_view_rms_px: tuple[float, ...] = field(default_factory=tuple)

    def to_json(self) -> dict[str, Any]:
        """Return a JSON-serialisable dict (``K``, ``dist``, ``image_size``, ...)."""
        out: dict[str, Any] = {
            "K": np.asarray(self.K, dtype=float).tolist(),
            "dist": np.asarray(self.dist, dtype=float).ravel().tolist(),
            "source": self.source,
        }
        if self.image_size is not None:
            out["image_size"] = [int(self.image_size[0]), int(self.image_size[1])]
        if self.rms_px is not None:
            out["rms_px"] = float(self.rms_px)
        if self.per_view_rms_px:
            out["per_view_rms_px"] = [float(e) for e in self.per_view_rms_px]
        return out


def as_camera_matrix(K: ArrayLike) -> FloatArray:
    """Validate and return a 3×3 float camera matrix.

    Parameters
    ----------
    K : array_like
        3×3 (or 3×4 with a zero last column, as some datasets store it) matrix.

    Returns
    -------
    ndarray, shape (3, 3)

    Raises
    ------
    CalibrationError
        When the shape is wrong, values are not finite, or focal lengths are not positive.
    """
    arr = np.asarray(K, dtype=float)
    if arr.shape == (3, 4):
        arr = arr[:, :3]
    if arr.shape != (3, 3):
        raise CalibrationError(f"K must be 3x3, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise CalibrationError("K contains non-finite values")
    if abs(arr[2, 2]) < 1e-12:
        raise CalibrationError("K[2,2] must be non-zero")
    arr = arr / arr[2, 2]
    if arr[0, 0] <= 0 or arr[1, 1] <= 0:
        raise CalibrationError(f"focal lengths must be positive, got fx={arr[0, 0]}, fy={arr[1, 1]}")
    return arr


def as_dist(dist: ArrayLike | None) -> FloatArray:
    """Validate and return an OpenCV distortion vector (possibly empty → 5 zeros).

    Parameters
    ----------
    dist : array_like or None
        Distortion coefficients.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    CalibrationError
        When the length is not one OpenCV accepts or values are not finite.
    """
    if dist is None:
        return np.zeros(5)
    arr = np.asarray(dist, dtype=float).ravel()
    if arr.size == 0:
        return np.zeros(5)
    if arr.size not in VALID_DIST_LENGTHS:
        raise CalibrationError(
            f"dist must have one of {VALID_DIST_LENGTHS[1:]} coefficients, got {arr.size}"
        )
    if not np.all(np.isfinite(arr)):
        raise CalibrationError("dist contains non-finite values")
    return arr


def undistort_normalized(uv: ArrayLike, K: ArrayLike, dist: ArrayLike | None) -> FloatArray:
    """Map distorted pixels to ideal normalized image coordinates.

    Iterates to convergence (40 iterations max, 1e-9 tolerance) instead of OpenCV's
    default fixed 5 iterations, which leaves visible errors near the corners of
    strongly distorted lenses.

    Parameters
    ----------
    uv : array_like, shape (N, 2)
        Observed pixel coordinates.
    K : array_like, shape (3, 3)
        Camera matrix.
    dist : array_like or None
        Distortion coefficients.

    Returns
    -------
    ndarray, shape (N, 2)
        ``(x, y)`` with ``x = X/Z``, ``y = Y/Z`` in the camera frame.
    """
    pts = np.asarray(uv, dtype=float).reshape(-1, 2)
    Km = as_camera_matrix(K)
    d = as_dist(dist)
    if pts.shape[0] == 0:
        return np.zeros((0, 2))
    finite = np.all(np.isfinite(pts), axis=1)
    out = np.full(pts.shape, np.nan)
    if not np.any(finite):
        return out
    if not np.any(d):
        p = pts[finite]
        x = (p[:, 0] - Km[0, 2] - Km[0, 1] * (p[:, 1] - Km[1, 2]) / Km[1, 1]) / Km[0, 0]
        y = (p[:, 1] - Km[1, 2]) / Km[1, 1]
        out[finite] = np.column_stack([x, y])
        return out
    res = cv2.undistortPoints(
        pts[finite].reshape(-1, 1, 2), Km, d, criteria=_UNDISTORT_CRITERIA
    ).reshape(-1, 2)
    out[finite] = res
    return out


def undistort_pixels(uv: ArrayLike, K: ArrayLike, dist: ArrayLike | None) -> FloatArray:
    """Undistort pixel coordinates, returning ideal pixels in the same camera matrix.

    Parameters
    ----------
    uv : array_like, shape (N, 2)
        Observed (distorted) pixel coordinates.
    K : array_like, shape (3, 3)
        Camera matrix.
    dist : array_like or None
        Distortion coefficients.

    Returns
    -------
    ndarray, shape (N, 2)
        Pixel coordinates a distortion-free camera with the same ``K`` would observe.
    """
    Km = as_camera_matrix(K)
    xy = undistort_normalized(uv, Km, dist)
    hom = np.column_stack([xy, np.ones(len(xy))]) @ Km.T
    return hom[:, :2] / hom[:, 2:3]


def distort_pixels(uv_ideal: ArrayLike, K: ArrayLike, dist: ArrayLike | None) -> FloatArray:
    """Inverse of :func:`undistort_pixels`: apply lens distortion to ideal pixels.

    Parameters
    ----------
    uv_ideal : array_like, shape (N, 2)
        Distortion-free pixel coordinates.
    K : array_like, shape (3, 3)
        Camera matrix.
    dist : array_like or None
        Distortion coefficients.

    Returns
    -------
    ndarray, shape (N, 2)
    """
    Km = as_camera_matrix(K)
    pts = np.asarray(uv_ideal, dtype=float).reshape(-1, 2)
    xy1 = np.column_stack([pts, np.ones(len(pts))]) @ np.linalg.inv(Km).T
    proj, _ = cv2.projectPoints(xy1.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), Km, as_dist(dist))
    return np.asarray(proj, dtype=float).reshape(-1, 2)


def intrinsics_from_fov(
    width: int, height: int, hfov_deg: float, *, dist: ArrayLike | None = None
) -> Intrinsics:
    """Square-pixel intrinsics with the principal point at the image centre.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    hfov_deg : float
        Horizontal field of view in degrees (0 < hfov < 180).
    dist : array_like, optional
        Distortion coefficients.

    Returns
    -------
    Intrinsics
    """
    if not 0.0 < hfov_deg < 180.0:
        raise CalibrationError(f"horizontal FOV must be in (0, 180) degrees, got {hfov_deg}")
    f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return Intrinsics(
        K=default_camera_matrix(width, height, f),
        dist=as_dist(dist),
        image_size=(int(width), int(height)),
        source=f"fov:{hfov_deg:g}",
    )


def default_camera_matrix(width: int, height: int, focal_px: float) -> FloatArray:
    """Camera matrix with square pixels, no skew, principal point at the centre.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    focal_px : float
        Focal length in pixels.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    if width <= 0 or height <= 0:
        raise CalibrationError(f"image size must be positive, got {width}x{height}")
    if not focal_px > 0:
        raise CalibrationError(f"focal length must be positive, got {focal_px}")
    return np.array(
        [[focal_px, 0.0, (width - 1) / 2.0], [0.0, focal_px, (height - 1) / 2.0], [0.0, 0.0, 1.0]]
    )


# Known cameras, values from the public calibration files of the datasets named in the
# description (intrinsics only, no distortion beyond what the source states).
CAMERA_PRESETS: dict[str, dict[str, Any]] = {
    "tumtraf_basler_8mm_1920x1200": {
        "description": "TUM Traffic s110 Basler ace, 8 mm lens (south2 calibration)",
        "K": [[1400.3096617691212, 0.0, 967.7899705163408],
              [0.0, 1403.041082755918, 581.7195041357244],
              [0.0, 0.0, 1.0]],
        "dist": [-0.17018194636847647, 0.12138270789030073, -0.00011663550730431874,
                 -0.0023506235533554587, -0.030445936493878178],
        "image_size": [1920, 1200],
    },
    "tumtraf_basler_16mm_1920x1200": {
        "description": "TUM Traffic A9 s040 Basler ace, 16 mm lens",
        "K": [[2788.86072, 0.0, 907.839058], [0.0, 2783.31261, 589.071478], [0.0, 0.0, 1.0]],
        "dist": [0.0, 0.0, 0.0, 0.0, 0.0],
        "image_size": [1920, 1200],
    },
    "kitti_cam2_1242x375": {
        "description": "KITTI object benchmark left colour camera (rectified, P2)",
        "K": [[721.5377, 0.0, 609.5593], [0.0, 721.5377, 172.854], [0.0, 0.0, 1.0]],
        "dist": [0.0, 0.0, 0.0, 0.0, 0.0],
        "image_size": [1242, 375],
    },
    "nuscenes_cam_front_1600x900": {
        "description": "nuScenes CAM_FRONT (v1.0-mini, n015 scene)",
        "K": [[1266.417203046554, 0.0, 816.2670197447984],
              [0.0, 1266.417203046554, 491.50706579294757],
              [0.0, 0.0, 1.0]],
        "dist": [0.0, 0.0, 0.0, 0.0, 0.0],
        "image_size": [1600, 900],
    },
}


def intrinsics_preset(name: str, image_size: tuple[int, int] | None = None) -> Intrinsics:
    """Return a known camera's intrinsics, rescaled to ``image_size`` if given.

    Parameters
    ----------
    name : str
        A key of :data:`CAMERA_PRESETS`.
    image_size : tuple of int, optional
        ``(width, height)`` of the frames actually used. The preset is scaled
        uniformly when the aspect ratio matches.

    Returns
    -------
    Intrinsics

    Raises
    ------
    CalibrationError
        Unknown preset or incompatible aspect ratio.
    """
    if name not in CAMERA_PRESETS:
        raise CalibrationError(f"unknown camera preset {name!r}; known: {sorted(CAMERA_PRESETS)}")
    p = CAMERA_PRESETS[name]
    K = np.asarray(p["K"], dtype=float)
    w0, h0 = p["image_size"]
    size = (int(w0), int(h0))
    if image_size is not None and tuple(image_size) != size:
        sx, sy = image_size[0] / w0, image_size[1] / h0
        if abs(sx - sy) > 1e-3 * max(sx, sy):
            raise CalibrationError(
                f"preset {name} is {w0}x{h0}; cannot rescale to {image_size[0]}x{image_size[1]} "
                "(different aspect ratio, the frames are cropped)"
            )
        S = np.diag([sx, sy, 1.0])
        K = S @ K
        size = (int(image_size[0]), int(image_size[1]))
    return Intrinsics(K=K, dist=as_dist(p["dist"]), image_size=size, source=f"preset:{name}")


def intrinsics_from_json(obj: Mapping[str, Any]) -> Intrinsics:
    """Parse an intrinsics description (``K.json``).

    Accepted forms: ``{"K": [[...]], "dist": [...]}``, ``{"fx", "fy", "cx", "cy", "dist"}``,
    ``{"preset": name}``, or ``{"hfov_deg": a, "image_size": [w, h]}``. A full
    CALIB.json is accepted too (its ``K`` and ``dist`` are used).

    Parameters
    ----------
    obj : mapping
        Decoded JSON.

    Returns
    -------
    Intrinsics
    """
    size_raw = obj.get("image_size")
    size = (int(size_raw[0]), int(size_raw[1])) if size_raw is not None else None
    if "preset" in obj:
        return intrinsics_preset(str(obj["preset"]), size)
    if "K" in obj:
        return Intrinsics(
            K=as_camera_matrix(obj["K"]), dist=as_dist(obj.get("dist")), image_size=size,
            source=str(obj.get("source", "json")),
        )
    if all(k in obj for k in ("fx", "fy", "cx", "cy")):
        K = np.array([[obj["fx"], obj.get("skew", 0.0), obj["cx"]], [0, obj["fy"], obj["cy"]],
                      [0, 0, 1]], dtype=float)
        return Intrinsics(K=as_camera_matrix(K), dist=as_dist(obj.get("dist")), image_size=size,
                          source="json")
    if "hfov_deg" in obj:
        if size is None:
            raise CalibrationError("hfov_deg intrinsics need image_size")
        return intrinsics_from_fov(size[0], size[1], float(obj["hfov_deg"]), dist=obj.get("dist"))
    raise CalibrationError(
        "intrinsics JSON needs 'K' (3x3), or fx/fy/cx/cy, or 'preset', or 'hfov_deg'+'image_size'"
    )


def checkerboard_object_points(pattern_size: tuple[int, int], square_size: float) -> FloatArray:
    """3D corner coordinates of a planar checkerboard (z = 0).

    Parameters
    ----------
    pattern_size : tuple of int
        Inner corners per row and per column ``(cols, rows)``.
    square_size : float
        Square edge in the caller's units.

    Returns
    -------
    ndarray, shape (cols*rows, 3)
    """
    cols, rows = pattern_size
    grid = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2)
    return np.column_stack([grid * float(square_size), np.zeros(len(grid))])


def find_checkerboard(image: NDArray[Any], pattern_size: tuple[int, int]) -> FloatArray | None:
    """Detect checkerboard inner corners with sub-pixel refinement.

    Parameters
    ----------
    image : ndarray
        Grey or BGR image.
    pattern_size : tuple of int
        Inner corners ``(cols, rows)``.

    Returns
    -------
    ndarray, shape (cols*rows, 2), or None when the board is not found.
    """
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    gray = np.ascontiguousarray(gray.astype(np.uint8))
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH + cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, pattern_size, flags=flags)
    if not found:
        found, corners = cv2.findChessboardCornersSB(gray, pattern_size)
        if not found:
            return None
        return np.asarray(corners, dtype=float).reshape(-1, 2)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    corners = cv2.cornerSubPix(gray, corners.astype(np.float32), (5, 5), (-1, -1), crit)
    return np.asarray(corners, dtype=float).reshape(-1, 2)


def calibrate_checkerboard(
    images: Sequence[NDArray[Any]],
    pattern_size: tuple[int, int],
    square_size: float = 1.0,
    *,
    model: str = "k1k2p",
    min_views: int = 3,
) -> Intrinsics:
    """Calibrate intrinsics and distortion from checkerboard views (Zhang's method).

    Parameters
    ----------
    images : sequence of ndarray
        Decoded frames (grey or BGR), all the same size.
    pattern_size : tuple of int
        Inner corners ``(cols, rows)``.
    square_size : float, default 1.0
        Square edge length (any unit; intrinsics do not depend on it).
    model : {"k1", "k1k2", "k1k2p", "k1k2k3p"}, default "k1k2p"
        Which distortion terms to estimate (others fixed at 0).
    min_views : int, default 3
        Minimum number of views in which the board must be found.

    Returns
    -------
    Intrinsics
        With ``rms_px`` and per-view RMS errors.

    Raises
    ------
    InsufficientPointsError
        Fewer than ``min_views`` boards found.
    """
    if not images:
        raise InsufficientPointsError("no images given for checkerboard calibration")
    h, w = images[0].shape[:2]
    obj = checkerboard_object_points(pattern_size, square_size).astype(np.float32)
    obj_pts: list[NDArray[np.float32]] = []
    img_pts: list[NDArray[np.float32]] = []
    for img in images:
        if img.shape[:2] != (h, w):
            raise CalibrationError("all checkerboard images must have the same size")
        c = find_checkerboard(img, pattern_size)
        if c is not None:
            obj_pts.append(obj)
            img_pts.append(c.astype(np.float32).reshape(-1, 1, 2))
    if len(obj_pts) < min_views:
        raise InsufficientPointsError(
            f"checkerboard {pattern_size[0]}x{pattern_size[1]} found in {len(obj_pts)} of "
            f"{len(images)} images; need at least {min_views}"
        )
    flags_by_model = {
        "k1": cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
        "k1k2": cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
        "k1k2p": cv2.CALIB_FIX_K3,
        "k1k2k3p": 0,
    }
    if model not in flags_by_model:
        raise CalibrationError(f"unknown distortion model {model!r}; use one of {list(flags_by_model)}")
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj_pts, img_pts, (w, h), np.eye(3), np.zeros(5), flags=flags_by_model[model]
    )
    per_view: list[float] = []
    for o, ip, r, t in zip(obj_pts, img_pts, rvecs, tvecs, strict=True):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        per_view.append(float(np.sqrt(np.mean(np.sum((proj - ip) ** 2, axis=2)))))
    return Intrinsics(
        K=np.asarray(K, dtype=float), dist=np.asarray(dist, dtype=float).ravel(),
        image_size=(int(w), int(h)), rms_px=float(rms), source="checkerboard",
        per_view_rms_px=tuple(per_view),
    )


__all__ = [
    "CAMERA_PRESETS",
    "Intrinsics",
    "as_camera_matrix",
    "as_dist",
    "calibrate_checkerboard",
    "checkerboard_object_points",
    "default_camera_matrix",
    "distort_pixels",
    "find_checkerboard",
    "intrinsics_from_fov",
    "intrinsics_from_json",
    "intrinsics_preset",
    "undistort_normalized",
    "undistort_pixels",
]
