"""Calibration without LiDAR: vanishing points of road lines and one known length.

Model (Dubská et al. / Sochor et al., BrnoCompSpeed): square pixels, principal point
``pp`` at the image centre, no roll constraint. Two orthogonal road directions give two
vanishing points — VP1 along the traffic (lane lines), VP2 across it (stop lines,
measurement lines) — and

* ``f = sqrt(−(vp1 − pp)·(vp2 − pp))``;
* the rotation from the directions ``K⁻¹ vp1``, ``K⁻¹ vp2`` and their cross product (the
  road normal, VP3);
* the scale (camera height above the road) from one known length on the road plane.

The result is a :class:`Calibration` in a local metric frame: ``y`` along the traffic
(towards VP1), ``x`` across, ``z`` up, camera above the origin, road plane ``z = 0``.
It can be anchored to a CRS with two pixels of known world position
(:func:`anchor_to_crs`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.calibration.errors import (
    CalibrationError,
    DegenerateGeometryError,
    InsufficientPointsError,
)
from pipeline.calibration.model import Calibration, rvec_from_rotation

FloatArray = NDArray[np.float64]

#: Vanishing points farther than this many image half-diagonals from the centre are treated
#: as points at infinity (parallel image lines).
INFINITY_RADIUS = 1.0e4


def as_lines(lines: Sequence[Any]) -> FloatArray:
    """Normalise lines to homogeneous ``(a, b, c)`` with ``a² + b² = 1``.

    Parameters
    ----------
    lines : sequence
        Each either a segment ``[[u1, v1], [u2, v2]]`` (or a polyline, fitted by total least
        squares) or a homogeneous line ``[a, b, c]`` (``a·u + b·v + c = 0``).

    Returns
    -------
    ndarray, shape (M, 3)
    """
    out = []
    for i, ln in enumerate(lines):
        arr = np.asarray(ln, dtype=float)
        if arr.shape == (3,):
            h = arr
        elif arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] >= 2:
            c = arr.mean(axis=0)
            _, _, Vt = np.linalg.svd(arr - c)
            d = Vt[0]
            if np.linalg.norm(arr[-1] - arr[0]) < 1e-9:
                raise DegenerateGeometryError(f"line {i} has zero length")
            n = np.array([-d[1], d[0]])
            h = np.array([n[0], n[1], -n @ c])
        else:
            raise CalibrationError(f"line {i} must be [[u1,v1],[u2,v2],...] or [a,b,c], got {arr.shape}")
        nn = math.hypot(h[0], h[1])
        if nn < 1e-12 or not np.all(np.isfinite(h)):
            raise DegenerateGeometryError(f"line {i} is degenerate")
        out.append(h / nn)
    return np.asarray(out, dtype=float).reshape(-1, 3)


def vanishing_point(
    lines: Sequence[Any], image_size: tuple[int, int] | None = None
) -> FloatArray:
    """Least-squares intersection of two or more image lines (homogeneous, may be at infinity).

    The point minimising the sum of squared distances to the lines is found in conditioned
    coordinates (centred, scaled by the image diagonal) by SVD, so nearly parallel lines
    (a far vanishing point) stay well defined.

    Parameters
    ----------
    lines : sequence
        See :func:`as_lines`; at least 2.
    image_size : tuple of int, optional
        Used for conditioning (default: from the lines' offsets).

    Returns
    -------
    ndarray, shape (3,)
        Homogeneous point; divide by the last coordinate for pixels (≈ 0 means at infinity).

    Raises
    ------
    InsufficientPointsError
        Fewer than two lines.
    DegenerateGeometryError
        All lines identical.
    """
    L = as_lines(lines)
    if len(L) < 2:
        raise InsufficientPointsError(f"a vanishing point needs at least 2 lines, got {len(L)}")
    if image_size is not None:
        cx, cy = image_size[0] / 2.0, image_size[1] / 2.0
        s = math.hypot(*image_size) / 2.0
    else:
        cx = cy = 0.0
        s = max(1.0, float(np.max(np.abs(L[:, 2]))))
    T = np.array([[s, 0, cx], [0, s, cy], [0, 0, 1.0]])  # normalised → pixel
    Ln = L @ T  # lines in normalised coordinates: lᵀ T x_n
    Ln /= np.linalg.norm(Ln[:, :2], axis=1, keepdims=True)
    _, sv, Vt = np.linalg.svd(Ln)
    if len(L) >= 2 and sv[1] < 1e-12:
        raise DegenerateGeometryError("the lines are identical; draw distinct lines")
    vn = Vt[-1]
    if np.linalg.norm(vn[:2]) > INFINITY_RADIUS * abs(vn[2]):
        # farther than INFINITY_RADIUS half-diagonals: a direction (point at infinity)
        d = vn[:2] / np.linalg.norm(vn[:2])
        return np.array([d[0], d[1], 0.0])
    v = T @ vn
    return np.asarray(v / v[2], dtype=float)


def focal_from_vanishing_points(vp1: ArrayLike, vp2: ArrayLike, pp: ArrayLike) -> float:
    """Focal length from two orthogonal finite vanishing points.

    Parameters
    ----------
    vp1, vp2 : array_like, shape (2,)
    pp : array_like, shape (2,)
        Principal point.

    Returns
    -------
    float

    Raises
    ------
    DegenerateGeometryError
        ``(vp1 − pp)·(vp2 − pp) ≥ 0``: the vanishing points cannot be of orthogonal directions.
    """
    a = np.asarray(vp1, dtype=float)[:2] - np.asarray(pp, dtype=float)[:2]
    b = np.asarray(vp2, dtype=float)[:2] - np.asarray(pp, dtype=float)[:2]
    d = -float(a @ b)
    if not d > 0:
        raise DegenerateGeometryError(
            "the two vanishing points are not of orthogonal road directions as seen from the "
            "principal point ((vp1-pp)·(vp2-pp) >= 0); check the lane and cross lines"
        )
    return math.sqrt(d)


def rotation_from_vanishing_points(vp1: ArrayLike, vp2: ArrayLike, K: ArrayLike) -> FloatArray:
    """World→camera rotation with world ``y`` towards VP1, ``z`` up (road normal).

    Parameters
    ----------
    vp1, vp2 : array_like
        Vanishing points (pixels, or homogeneous with last coordinate 0 for points at infinity).
    K : array_like, shape (3, 3)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    Kinv = np.linalg.inv(np.asarray(K, dtype=float))

    def direction(vp: ArrayLike) -> FloatArray:
        v = np.asarray(vp, dtype=float).ravel()
        h = np.array([v[0], v[1], 1.0]) if v.size == 2 else v
        d = Kinv @ h
        return np.asarray(d / np.linalg.norm(d), dtype=float)

    d1 = direction(vp1)
    if d1[2] < 0:
        d1 = -d1  # traffic direction towards VP1 in front of the camera
    d2 = direction(vp2)
    d2 = d2 - (d2 @ d1) * d1  # enforce orthogonality (noise)
    if np.linalg.norm(d2) < 1e-9:
        raise DegenerateGeometryError("VP1 and VP2 coincide")
    d2 /= np.linalg.norm(d2)
    n = np.cross(d1, d2)
    if n[1] > 0:  # camera y points down in the image: world up has a negative y component
        n = -n
    x_w = np.cross(d1, n)
    R = np.column_stack([x_w, d1, n])  # columns: world axes in camera coordinates
    if np.linalg.det(R) < 0:
        raise CalibrationError("internal error: left-handed frame")
    return R


@dataclass
class VPResult:
    """Vanishing-point calibration.

    Attributes
    ----------
    calibration : Calibration
        Local metric frame (y along traffic, z up, road z = 0).
    vp1, vp2 : ndarray, shape (2,)
        Vanishing points used (pixels); VP2 is homogeneous, shape (3,) with last coordinate
        0, when it lies at infinity.
    focal_px : float
    camera_height_m : float
    tilt_deg : float
        Angle between the optical axis and the road plane.
    length_check : list of dict
        For every known length given (the one used for the scale and any others):
        ``{"expected_m", "measured_m", "error_pct", "used_for_scale"}``.
    focal_assumed : bool
        The two vanishing points could not fix the focal length (the cross lines are nearly
        parallel in the image) and none was given: ``focal_px`` is the image diagonal, an
        assumption. Lengths and speeds along the traffic do not depend on it; lengths across
        the traffic (lateral positions) do.
    """

    calibration: Calibration
    vp1: FloatArray
    vp2: FloatArray
    focal_px: float
    camera_height_m: float
    tilt_deg: float
    length_check: list[dict[str, Any]]
    focal_assumed: bool = False


def _principal_point(image_size: tuple[int, int], pp: ArrayLike | None) -> FloatArray:
    """``pp``, or the image centre ``(w/2, h/2)`` when None."""
    w, h = image_size
    return np.array([w / 2.0, h / 2.0]) if pp is None else np.asarray(pp, dtype=float)[:2]


def camera_from_vanishing_points(
    vp1: ArrayLike, vp2: ArrayLike, image_size: tuple[int, int], *,
    pp: ArrayLike | None = None, height: float = 1.0, focal_px: float | None = None,
) -> Calibration:
    """Camera (up to scale given by ``height``) from two vanishing points.

    Parameters
    ----------
    vp1, vp2 : array_like, shape (2,) or (3,)
        Vanishing points along and across the traffic (VP2 may be homogeneous with last
        coordinate 0, a point at infinity, when ``focal_px`` is given).
    image_size : tuple of int
    pp : array_like, optional
        Principal point, default the image centre ``(w/2, h/2)``.
    height : float, default 1.0
        Camera height above the road in metres.
    focal_px : float, optional
        Focal length to use instead of the one the two vanishing points imply (VP2 must then
        be consistent with it, see :func:`vp2_on_horizon`).

    Returns
    -------
    Calibration
    """
    w, h = image_size
    ppa = _principal_point(image_size, pp)
    f = float(focal_px) if focal_px is not None else focal_from_vanishing_points(vp1, vp2, ppa)
    K = np.array([[f, 0.0, ppa[0]], [0.0, f, ppa[1]], [0.0, 0.0, 1.0]])
    R = rotation_from_vanishing_points(vp1, vp2, K)
    C = np.array([0.0, 0.0, float(height)])
    return Calibration(K=K, dist=np.zeros(5), rvec=rvec_from_rotation(R), tvec=-R @ C,
                       origin=np.zeros(3), crs=None, image_size=(int(w), int(h)),
                       ground={"type": "plane", "z": 0.0})


def vp2_on_horizon(
    vp1: ArrayLike, direction: ArrayLike, pp: ArrayLike, focal_px: float
) -> FloatArray:
    """The vanishing point across the traffic that a focal length implies on a horizon.

    The road's horizon is the line through VP1 with the given direction (towards the measured
    VP2). The point on it whose direction is orthogonal to VP1's, for focal length ``f``,
    satisfies ``(vp1 - pp)·(vp2 - pp) = -f²``.

    Returns
    -------
    ndarray, shape (2,) or (3,)
        The point in pixels, or homogeneous ``(dx, dy, 0)`` when it lies at infinity (the
        horizon is perpendicular to ``vp1 - pp``).
    """
    v1 = np.asarray(vp1, dtype=float)[:2]
    u = np.asarray(direction, dtype=float)[:2]
    u = u / np.linalg.norm(u)
    a = v1 - np.asarray(pp, dtype=float)[:2]
    au = float(a @ u)
    if abs(au) <= 1e-9 * max(1.0, float(np.linalg.norm(a))):
        return np.array([u[0], u[1], 0.0])
    lam = -(focal_px**2 + float(a @ a)) / au
    return np.asarray(v1 + lam * u, dtype=float)


def ground_distance(cal: Calibration, p1: ArrayLike, p2: ArrayLike) -> float:
    """Distance on the road plane between two pixels."""
    X = cal.pixel_to_ground(np.vstack([np.asarray(p1, float)[:2], np.asarray(p2, float)[:2]]))
    return float(np.linalg.norm(X[0] - X[1]))


def rescale(cal: Calibration, height: float) -> Calibration:
    """Same orientation and intrinsics, camera at ``height`` above the road plane ``z = 0``."""
    C = np.array([0.0, 0.0, float(height)])
    return Calibration(K=cal.K, dist=cal.dist, rvec=cal.rvec, tvec=-cal.R @ C,
                       origin=cal.origin, crs=cal.crs, image_size=cal.image_size,
                       ground=cal.ground, extra=dict(cal.extra))


def calibrate_from_vanishing_points(
    lane_lines: Sequence[Any],
    cross_lines: Sequence[Any],
    image_size: tuple[int, int],
    known_lengths: Sequence[Mapping[str, Any]],
    *,
    pp: ArrayLike | None = None,
    scale_index: int = 0,
    focal_px: float | None = None,
) -> VPResult:
    """Calibrate from lane lines, cross lines and one known length.

    The focal length follows from the two vanishing points when they are of orthogonal
    directions as seen from the principal point. When they cannot be (the cross lines are
    nearly parallel in the image: VP2 at infinity, or so far away that noise puts it on the
    wrong side), only the horizon, the line through VP1 towards VP2, is known. The focal
    length is then ``focal_px`` if given, else assumed to be the image diagonal, and VP2 is
    placed on the measured horizon where that focal length puts it (:func:`vp2_on_horizon`).
    Every camera with this horizon rectifies the road plane up to the same affinity, so
    lengths along the traffic (and the speeds along the lanes) come out the same whatever the
    focal length; lengths across the traffic do not. The result says so
    (``focal_assumed``).

    Parameters
    ----------
    lane_lines : sequence
        ≥ 2 lines parallel to the traffic on the road (lane markings, kerbs) → VP1.
    cross_lines : sequence
        ≥ 2 lines on the road perpendicular to the traffic (stop lines, crossings) → VP2.
    image_size : tuple of int
    known_lengths : sequence of mapping
        ``{"p1": [u, v], "p2": [u, v], "length_m": L}`` pairs on the road plane (a dash, a
        lane width...). ``known_lengths[scale_index]`` sets the scale; the others are only
        checked and reported.
    pp : array_like, optional
        Principal point (default image centre).
    scale_index : int, default 0
    focal_px : float, optional
        A known focal length (pixels): VP2 is then only used for the horizon's direction.

    Returns
    -------
    VPResult

    Raises
    ------
    InsufficientPointsError, DegenerateGeometryError, CalibrationError
    """
    if not known_lengths:
        raise InsufficientPointsError("one known length on the road is needed for the scale")
    vp1h = vanishing_point(lane_lines, image_size)
    vp2h = vanishing_point(cross_lines, image_size)
    if vp1h[2] == 0.0:
        raise DegenerateGeometryError(
            "VP1 (lane lines) is at infinity (the lane lines are parallel in the image): the "
            "road direction's vanishing point is needed"
        )
    if focal_px is not None and not (np.isfinite(focal_px) and focal_px > 0):
        raise CalibrationError(f"focal_px must be a positive number of pixels, got {focal_px}")
    ppa = _principal_point(image_size, pp)
    vp1 = vp1h[:2]
    measured: float | None = None
    if focal_px is None and vp2h[2] != 0.0:
        try:
            measured = focal_from_vanishing_points(vp1, vp2h[:2], ppa)
        except DegenerateGeometryError:
            pass  # VP2 so far away that noise put it on the wrong side: only the horizon holds
    focal_assumed = focal_px is None and measured is None
    if measured is not None:
        f, vp2 = measured, vp2h[:2]
    else:
        toward = vp2h[:2] if vp2h[2] == 0.0 else vp2h[:2] - vp1
        if float(np.linalg.norm(toward)) == 0.0:
            raise DegenerateGeometryError("VP1 and VP2 coincide")
        f = float(focal_px) if focal_px is not None else float(math.hypot(*image_size))
        vp2 = vp2_on_horizon(vp1, toward, ppa, f)
    unit = camera_from_vanishing_points(vp1, vp2, image_size, pp=ppa, height=1.0, focal_px=f)
    checks: list[dict[str, Any]] = []
    lengths = []
    for i, kl in enumerate(known_lengths):
        try:
            p1, p2 = kl["p1"], kl["p2"]
            L = float(kl.get("length_m", kl.get("distance", kl.get("length"))))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"known length {i} needs p1, p2 and length_m") from exc
        if not L > 0:
            raise CalibrationError(f"known length {i} must be positive")
        d = ground_distance(unit, p1, p2)
        if not np.isfinite(d) or d <= 0:
            raise DegenerateGeometryError(f"known length {i} does not lie on the visible road plane")
        lengths.append((L, d))
    if not 0 <= scale_index < len(lengths):
        raise CalibrationError(f"scale_index {scale_index} out of range")
    height = lengths[scale_index][0] / lengths[scale_index][1]
    for i, (L, d) in enumerate(lengths):
        m = d * height
        checks.append({"expected_m": L, "measured_m": m, "error_pct": 100.0 * (m - L) / L,
                       "used_for_scale": i == scale_index})
    cal = rescale(unit, height)
    opt_axis = cal.R.T @ np.array([0.0, 0.0, 1.0])
    tilt = math.degrees(math.asin(min(1.0, max(-1.0, -opt_axis[2]))))
    cal.extra.update({
        "method": "vanishing_points", "vp1": vp1.tolist(), "vp2": vp2.tolist(),
        "camera_height_m": height, "length_check": checks, "focal_assumed": focal_assumed,
    })
    return VPResult(calibration=cal, vp1=vp1, vp2=vp2, focal_px=float(cal.K[0, 0]),
                    camera_height_m=height, tilt_deg=tilt, length_check=checks,
                    focal_assumed=focal_assumed)


def anchor_to_crs(
    cal: Calibration, pixels: ArrayLike, world_xy: ArrayLike, crs: str, *,
    ground_z: float = 0.0,
) -> Calibration:
    """Place a local (road-plane) calibration in a CRS from ≥ 2 pixels of known position.

    A 2-D rigid transform (rotation + translation, fitted by Kabsch; the metric scale comes
    from the known length, CRS feet are handled by the unit factor) maps the local road frame
    onto the CRS easting/northing.

    Parameters
    ----------
    cal : Calibration
        Local calibration (road plane z = 0), e.g. from :func:`calibrate_from_vanishing_points`.
    pixels : array_like, shape (M, 2)
        Pixels on the road.
    world_xy : array_like, shape (M, 2)
        Their CRS coordinates.
    crs : str
    ground_z : float
        Height of the road in the CRS.

    Returns
    -------
    Calibration
        Same camera with ``origin`` and pose in the CRS.
    """
    from pipeline.georef import metres_per_unit

    uv = np.asarray(pixels, dtype=float).reshape(-1, 2)
    W = np.asarray(world_xy, dtype=float).reshape(-1, 2)
    if len(uv) < 2 or len(uv) != len(W):
        raise InsufficientPointsError("anchoring needs at least 2 pixels with world x, y")
    unit = metres_per_unit(crs)
    loc = cal.pixel_to_ground(uv)[:, :2] / unit  # local metres → CRS units
    if not np.all(np.isfinite(loc)):
        raise DegenerateGeometryError("an anchor pixel is not on the road plane")
    origin_xy = W.mean(axis=0)
    a = loc - loc.mean(axis=0)
    b = W - origin_xy
    H = a.T @ b
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, float(np.sign(np.linalg.det(Vt.T @ U.T))) or 1.0])
    Rz2 = Vt.T @ D @ U.T  # proper rotation (Kabsch), also for two points
    resid = b - a @ Rz2.T
    spread = float(np.sqrt(np.mean(np.sum(b ** 2, axis=1)))) or 1.0
    if len(uv) >= 3 and float(np.sqrt(np.mean(np.sum(resid ** 2, axis=1)))) > 0.05 * spread:
        raise DegenerateGeometryError(
            "anchor points do not fit a rigid placement of the road frame (>5 % residual); "
            "check the pixel/world pairing and the known length"
        )
    t2 = -Rz2 @ loc.mean(axis=0)
    # CRS-local point X_c = A·X_l/unit + t3  ⇒  x_cam ∝ R·Aᵀ·(X_c − t3) + t/unit
    A = np.eye(3)
    A[:2, :2] = Rz2
    t3 = np.array([t2[0], t2[1], 0.0])
    R_rot = cal.R @ A.T
    t_new = cal.tvec / unit - R_rot @ t3
    origin = np.array([origin_xy[0], origin_xy[1], ground_z])
    out = Calibration(K=cal.K, dist=cal.dist, rvec=rvec_from_rotation(R_rot), tvec=t_new,
                      origin=origin, crs=crs, image_size=cal.image_size,
                      ground={"type": "plane", "z": float(ground_z)}, extra=dict(cal.extra))
    out.extra["anchored"] = {"pixels": uv.tolist(), "world_xy": W.tolist()}
    return out


def calibrate_from_lines_json(spec: Mapping[str, Any]) -> VPResult:
    """Run :func:`calibrate_from_vanishing_points` on a LINES.json document.

    Format::

        {"image_size": [w, h],
         "lane_lines": [[[u1, v1], [u2, v2]], ...],        # >= 2, along the traffic
         "cross_lines": [[[u1, v1], [u2, v2]], ...],       # >= 2, across the traffic
         "known_lengths": [{"p1": [u, v], "p2": [u, v], "length_m": 3.5}],
         "principal_point": [cx, cy],                      # optional
         "focal_px": 2200.0,                               # optional, a known focal length
         "anchor": {"crs": "EPSG:32618", "pixels": [[u, v], ...],
                    "world_xy": [[x, y], ...], "ground_z": 20.0}}   # optional

    Parameters
    ----------
    spec : mapping

    Returns
    -------
    VPResult
    """
    try:
        size = spec["image_size"]
        image_size = (int(size[0]), int(size[1]))
        lane = spec["lane_lines"]
        cross = spec["cross_lines"]
    except (KeyError, TypeError, IndexError) as exc:
        raise CalibrationError(
            "LINES.json needs image_size, lane_lines (>=2), cross_lines (>=2) and known_lengths"
        ) from exc
    kl = spec.get("known_lengths") or ([spec["known_length"]] if "known_length" in spec else [])
    focal = spec.get("focal_px")
    res = calibrate_from_vanishing_points(lane, cross, image_size, kl,
                                          pp=spec.get("principal_point"),
                                          scale_index=int(spec.get("scale_index", 0)),
                                          focal_px=None if focal is None else float(focal))
    anchor = spec.get("anchor")
    if anchor:
        res.calibration = anchor_to_crs(res.calibration, anchor["pixels"], anchor["world_xy"],
                                        str(anchor["crs"]), ground_z=float(anchor.get("ground_z", 0.0)))
    return res


__all__ = [
    "VPResult",
    "anchor_to_crs",
    "as_lines",
    "calibrate_from_lines_json",
    "calibrate_from_vanishing_points",
    "camera_from_vanishing_points",
    "focal_from_vanishing_points",
    "ground_distance",
    "rescale",
    "rotation_from_vanishing_points",
    "vanishing_point",
    "vp2_on_horizon",
]
