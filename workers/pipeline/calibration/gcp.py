"""Camera calibration from ground control points (pixel ↔ world XYZ).

Pipeline (``calibrate_from_gcps``):

1. validation — finite values, enough points, no duplicated or collinear points, a CRS;
2. a local origin is subtracted from the (large) projected coordinates;
3. a start: DLT (normalised, Hartley & Zisserman) for non-coplanar points, the plane
   homography for coplanar ones, and a coarse focal-length scan with SQPnP;
4. RANSAC over minimal samples when there are enough points;
5. Levenberg–Marquardt refinement of the pose (and of ``f``, ``k1`` or the full ``K`` when
   the intrinsics are unknown) on the inliers;
6. statistics: per-point reprojection error, mean, RMS, MSE and leave-one-out errors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from pipeline.calibration.errors import (
    CalibrationError,
    DegenerateGeometryError,
    InsufficientPointsError,
    MissingCRSError,
)
from pipeline.calibration.intrinsics import Intrinsics, as_dist, default_camera_matrix
from pipeline.calibration.model import (
    Calibration,
    decompose_projection_matrix,
    rotation_from_rvec,
    rvec_from_rotation,
)

FloatArray = NDArray[np.float64]
Estimate = Literal["none", "f", "f_k1", "full"]

#: Minimum number of correspondences per estimation mode.
MIN_POINTS: dict[str, int] = {"none": 4, "f": 5, "f_k1": 6, "full": 6}
#: RANSAC is used from this many points on (per mode).
RANSAC_MIN_POINTS: dict[str, int] = {"none": 8, "f": 10, "f_k1": 12, "full": 14}


@dataclass
class GCPResult:
    """Result of a GCP calibration.

    Attributes
    ----------
    calibration : Calibration
        The fitted camera (its ``reprojection`` block holds the statistics below).
    errors_px : ndarray, shape (N,)
        Reprojection error of every point under the final camera.
    inliers : ndarray of bool, shape (N,)
        Points used in the final fit.
    loo_px : ndarray, shape (N,)
        Leave-one-out error (NaN for outliers or when too few points remain).
    """

    calibration: Calibration
    errors_px: FloatArray
    inliers: NDArray[np.bool_]
    loo_px: FloatArray

    @property
    def mean_px(self) -> float:
        """Mean reprojection error over inliers."""
        return float(np.mean(self.errors_px[self.inliers]))

    @property
    def rms_px(self) -> float:
        """RMS reprojection error over inliers."""
        return float(np.sqrt(np.mean(self.errors_px[self.inliers] ** 2)))


# --------------------------------------------------------------------------- validation
def _rank_ratios(X: FloatArray) -> FloatArray:
    c = X - X.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return s / max(float(s[0]), 1e-300)


def check_points(
    uv: FloatArray, X: FloatArray, ids: Sequence[str], min_points: int
) -> None:
    """Raise a clear error for too few, non-finite, duplicated or collinear GCPs.

    Parameters
    ----------
    uv : ndarray, shape (N, 2)
        Pixels.
    X : ndarray, shape (N, 3)
        World points (origin-shifted or not).
    ids : sequence of str
        Point names used in messages.
    min_points : int
        Minimum number of points.
    """
    if uv.ndim != 2 or uv.shape[1] != 2 or X.ndim != 2 or X.shape[1] != 3:
        raise CalibrationError(f"need (N,2) pixels and (N,3) world points, got {uv.shape}, {X.shape}")
    if len(uv) != len(X):
        raise CalibrationError(f"{len(uv)} pixels but {len(X)} world points")
    bad = ~(np.all(np.isfinite(uv), axis=1) & np.all(np.isfinite(X), axis=1))
    if np.any(bad):
        names = ", ".join(str(ids[i]) for i in np.flatnonzero(bad)[:10])
        raise CalibrationError(f"non-finite coordinates in GCP(s) {names}")
    n = len(uv)
    if n < min_points:
        raise InsufficientPointsError(
            f"{n} ground control points given; this calibration needs at least {min_points}"
        )
    extent = float(np.ptp(X, axis=0).max()) or 1.0
    for arr, what, tol in ((X, "world", 1e-6 * extent), (uv, "pixel", 1e-3)):
        d = np.linalg.norm(arr[:, None, :] - arr[None, :, :], axis=2)
        iu = np.triu_indices(n, 1)
        dup = d[iu] <= tol
        if np.any(dup):
            pairs = [f"{ids[i]}={ids[j]}" for i, j in zip(iu[0][dup], iu[1][dup], strict=True)]
            raise DegenerateGeometryError(
                f"duplicated {what} coordinates in GCPs {', '.join(pairs[:10])}; remove duplicates"
            )
    r = _rank_ratios(X)
    if r[1] < 1e-4:
        raise DegenerateGeometryError(
            "the world points are (nearly) collinear; spread GCPs over the scene in two directions"
        )
    ru = _rank_ratios(uv)
    if ru[1] < 1e-4:
        raise DegenerateGeometryError("the pixel points are (nearly) collinear in the image")


def _is_coplanar(X: FloatArray, tol: float = 0.05) -> bool:
    return bool(_rank_ratios(X)[2] < tol)


# --------------------------------------------------------------------------- linear starts
def _normalise(pts: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Hartley normalisation: zero mean, mean distance √d."""
    d = pts.shape[1]
    c = pts.mean(axis=0)
    s = math.sqrt(d) / max(float(np.mean(np.linalg.norm(pts - c, axis=1))), 1e-300)
    T = np.eye(d + 1)
    T[:d, :d] *= s
    T[:d, d] = -s * c
    hom = np.column_stack([pts, np.ones(len(pts))]) @ T.T
    return hom, T


def dlt_projection(uv: ArrayLike, X: ArrayLike) -> FloatArray:
    """Direct linear transform: the 3×4 ``P`` minimising ``‖A p‖`` (normalised DLT).

    Parameters
    ----------
    uv : array_like, shape (N, 2)
        Undistorted pixels (N ≥ 6).
    X : array_like, shape (N, 3)
        World points, not all coplanar.

    Returns
    -------
    ndarray, shape (3, 4)
    """
    u = np.asarray(uv, dtype=float)
    Xw = np.asarray(X, dtype=float)
    if len(u) < 6:
        raise InsufficientPointsError(f"DLT needs at least 6 points, got {len(u)}")
    xh, T2 = _normalise(u)
    Xh, T3 = _normalise(Xw)
    n = len(u)
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4] = Xh
    A[0::2, 8:12] = -xh[:, 0:1] * Xh
    A[1::2, 4:8] = Xh
    A[1::2, 8:12] = -xh[:, 1:2] * Xh
    _, _, Vt = np.linalg.svd(A)
    Pn = Vt[-1].reshape(3, 4)
    P = np.linalg.inv(T2) @ Pn @ T3
    return np.asarray(P / np.linalg.norm(P[2, :3]), dtype=float)


def focal_from_homography(H: ArrayLike, pp: tuple[float, float]) -> float | None:
    """Focal length (square pixels, known principal point) from a plane homography.

    Uses the two orthonormality constraints on ``K⁻¹ H`` in a least-squares sense.

    Parameters
    ----------
    H : array_like, shape (3, 3)
        Homography from plane coordinates ``(x, y, 1)`` to pixels.
    pp : tuple of float
        Principal point.

    Returns
    -------
    float or None
        ``None`` when the constraints give no positive solution (e.g. fronto-parallel view).
    """
    Hm = np.asarray(H, dtype=float)
    T = np.array([[1.0, 0.0, -pp[0]], [0.0, 1.0, -pp[1]], [0.0, 0.0, 1.0]])
    G = T @ Hm
    h1, h2 = G[:, 0], G[:, 1]
    # ω = diag(1/f², 1/f², 1): h1ᵀωh2 = 0 ; h1ᵀωh1 − h2ᵀωh2 = 0 → a·w + b = 0, w = 1/f²
    a = np.array([h1[0] * h2[0] + h1[1] * h2[1], h1[0] ** 2 + h1[1] ** 2 - h2[0] ** 2 - h2[1] ** 2])
    b = np.array([h1[2] * h2[2], h1[2] ** 2 - h2[2] ** 2])
    den = float(a @ a)
    if den <= 0:
        return None
    w = -float(a @ b) / den
    if not w > 0:
        return None
    return 1.0 / math.sqrt(w)


def _plane_frame(X: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Orthonormal frame (rows e1, e2, n) and centroid of (nearly) planar points."""
    c = X.mean(axis=0)
    _, _, Vt = np.linalg.svd(X - c)
    return Vt, c


# --------------------------------------------------------------------------- model fitting
@dataclass
class _Model:
    K: FloatArray
    dist: FloatArray
    rvec: FloatArray
    tvec: FloatArray

    def project(self, X: FloatArray) -> FloatArray:
        uv, _ = cv2.projectPoints(X.reshape(-1, 1, 3), self.rvec, self.tvec, self.K, self.dist)
        return np.asarray(uv, dtype=float).reshape(-1, 2)

    def errors(self, uv: FloatArray, X: FloatArray) -> FloatArray:
        depth = (X @ rotation_from_rvec(self.rvec).T + self.tvec)[:, 2]
        e = np.linalg.norm(self.project(X) - uv, axis=1)
        return np.where(depth > 0, e, np.inf)


def _pnp(uv: FloatArray, X: FloatArray, K: FloatArray, dist: FloatArray) -> _Model | None:
    flags = [cv2.SOLVEPNP_SQPNP, cv2.SOLVEPNP_ITERATIVE, cv2.SOLVEPNP_EPNP]
    best: _Model | None = None
    best_e = np.inf
    for fl in flags:
        if fl == cv2.SOLVEPNP_EPNP and len(uv) < 4:
            continue
        try:
            ok, r, t = cv2.solvePnP(X.reshape(-1, 1, 3), uv.reshape(-1, 1, 2), K, dist, flags=fl)
        except cv2.error:
            continue
        if not ok:
            continue
        m = _Model(K.copy(), dist.copy(), np.asarray(r, float).ravel(), np.asarray(t, float).ravel())
        e = float(np.sqrt(np.mean(m.errors(uv, X) ** 2)))
        if e < best_e:
            best, best_e = m, e
        if e < 1e-3:
            break
    return best


def _refine(
    m: _Model, uv: FloatArray, X: FloatArray, estimate: str, *, loss: str = "linear",
    fix_pp: bool | None = None,
) -> _Model:
    """Levenberg–Marquardt (trust-region) refinement of pose and chosen intrinsics.

    ``estimate="full"`` frees ``fx, fy, cx, cy``; ``"f"`` one focal length; ``"f_k1"`` adds k1.
    """
    if fix_pp is None:
        fix_pp = estimate != "full"
    K0 = m.K.copy()
    d0 = np.zeros(5) if estimate in ("f_k1",) and m.dist.size < 5 else m.dist.copy()

    def unpack(p: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        K = K0.copy()
        dist = d0.copy()
        k = 6
        if estimate in ("f", "f_k1"):
            K[0, 0] = K[1, 1] = math.exp(p[k])
            k += 1
            if estimate == "f_k1":
                dist[0] = p[k]
                k += 1
        elif estimate == "full":
            K[0, 0], K[1, 1] = math.exp(p[k]), math.exp(p[k + 1])
            k += 2
            if not fix_pp:
                K[0, 2], K[1, 2] = p[k], p[k + 1]
                k += 2
        return K, dist, p[0:3], p[3:6]

    p0: list[float] = [*m.rvec, *m.tvec]
    if estimate in ("f", "f_k1"):
        p0.append(math.log(0.5 * (K0[0, 0] + K0[1, 1])))
        if estimate == "f_k1":
            p0.append(float(d0[0]))
    elif estimate == "full":
        p0 += [math.log(K0[0, 0]), math.log(K0[1, 1])]
        if not fix_pp:
            p0 += [float(K0[0, 2]), float(K0[1, 2])]

    Xr = X.reshape(-1, 1, 3)

    def resid(p: FloatArray) -> FloatArray:
        K, dist, r, t = unpack(p)
        proj, _ = cv2.projectPoints(Xr, r, t, K, dist)
        return np.asarray((proj.reshape(-1, 2) - uv).ravel(), dtype=float)

    x0 = np.asarray(p0, dtype=float)
    scale = max(1.0, float(np.median(np.abs(resid(x0)))))
    res = least_squares(resid, x0, method="trf" if loss != "linear" else "lm", loss=loss,
                        f_scale=scale if loss != "linear" else 1.0, x_scale="jac",
                        max_nfev=2000 if loss == "linear" else 4000)
    K, dist, r, t = unpack(res.x)
    return _Model(K, dist, np.asarray(r, float), np.asarray(t, float))


def _initial_models(
    uv: FloatArray, X: FloatArray, K0: FloatArray, dist0: FloatArray, estimate: str,
    image_size: tuple[int, int],
) -> list[_Model]:
    """Candidate starts for the refinement."""
    if estimate == "none":
        m = _pnp(uv, X, K0, dist0)
        return [m] if m is not None else []
    w = image_size[0]
    pp = (float(K0[0, 2]), float(K0[1, 2]))
    cands: list[_Model] = []
    focals: list[float] = []
    coplanar = _is_coplanar(X)
    if not coplanar and len(uv) >= 6:
        try:
            P = dlt_projection(uv, X)
            Kd, Rd, td = decompose_projection_matrix(P)
            if estimate == "full":
                cands.append(_Model(Kd, dist0.copy(), rvec_from_rotation(Rd), td))
            focals.append(0.5 * (Kd[0, 0] + Kd[1, 1]))
        except (CalibrationError, np.linalg.LinAlgError, cv2.error):
            pass
    if len(uv) >= 4:
        E, c = _plane_frame(X)
        q = (X - c) @ E[:2].T
        Hm, _ = cv2.findHomography(q, uv, 0)
        if Hm is not None:
            f = focal_from_homography(Hm, pp)
            if f is not None and 0.05 * w < f < 50 * w:
                focals.append(f)
    # coarse scan over horizontal fields of view 5°..150°
    focals += [(w / 2.0) / math.tan(math.radians(a) / 2.0) for a in np.geomspace(5, 150, 16)]
    scored: list[tuple[float, _Model]] = []
    for f in focals:
        K = K0.copy()
        K[0, 0] = K[1, 1] = f
        m = _pnp(uv, X, K, dist0)
        if m is None:
            continue
        scored.append((float(np.sqrt(np.mean(np.minimum(m.errors(uv, X), 1e6) ** 2))), m))
    scored.sort(key=lambda s: s[0])
    cands += [m for _, m in scored[:3]]
    return cands


def _fit(
    uv: FloatArray, X: FloatArray, K0: FloatArray, dist0: FloatArray, estimate: str,
    image_size: tuple[int, int],
) -> _Model | None:
    best: _Model | None = None
    best_e = np.inf
    for m in _initial_models(uv, X, K0, dist0, estimate, image_size):
        try:
            r = _refine(m, uv, X, estimate)
        except (ValueError, cv2.error):
            continue
        e = float(np.sqrt(np.mean(np.minimum(r.errors(uv, X), 1e6) ** 2)))
        if e < best_e and r.K[0, 0] > 0:
            best, best_e = r, e
    return best


def _minimal_fit(
    uv: FloatArray, X: FloatArray, K0: FloatArray, dist0: FloatArray, estimate: str,
    image_size: tuple[int, int],
) -> _Model | None:
    """Model from a minimal sample (RANSAC hypothesis)."""
    if estimate == "none":
        try:
            ok, r, t = cv2.solvePnP(X.reshape(-1, 1, 3), uv.reshape(-1, 1, 2), K0, dist0,
                                    flags=cv2.SOLVEPNP_SQPNP)
        except cv2.error:
            return None
        if not ok:
            return None
        return _Model(K0, dist0, np.asarray(r, float).ravel(), np.asarray(t, float).ravel())
    w, _ = image_size
    pp = (float(K0[0, 2]), float(K0[1, 2]))
    f: float | None = None
    if _is_coplanar(X):
        E, c = _plane_frame(X)
        q = (X - c) @ E[:2].T
        Hm, _ = cv2.findHomography(q, uv, 0)
        if Hm is not None:
            f = focal_from_homography(Hm, pp)
    else:
        try:
            Kd, _, _ = decompose_projection_matrix(dlt_projection(uv, X))
            f = 0.5 * (Kd[0, 0] + Kd[1, 1])
        except (CalibrationError, InsufficientPointsError, np.linalg.LinAlgError):
            f = None
    if f is None or not 0.05 * w < f < 50 * w:
        return None
    K = K0.copy()
    K[0, 0] = K[1, 1] = f
    return _pnp(uv, X, K, dist0)


def _ransac(
    uv: FloatArray, X: FloatArray, K0: FloatArray, dist0: FloatArray, estimate: str,
    image_size: tuple[int, int], threshold: float, rng: np.random.Generator,
    max_iter: int = 1500, confidence: float = 0.999,
) -> NDArray[np.bool_]:
    n = len(uv)
    sample = 4 if estimate == "none" else 6
    best = np.ones(n, dtype=bool)
    best_count = -1
    best_cost = np.inf
    it = 0
    needed = max_iter
    while it < min(needed, max_iter):
        it += 1
        idx = rng.choice(n, sample, replace=False)
        if _rank_ratios(X[idx])[1] < 1e-3:
            continue
        m = _minimal_fit(uv[idx], X[idx], K0, dist0, estimate, image_size)
        if m is None:
            continue
        e = m.errors(uv, X)
        inl = e < threshold
        cnt = int(inl.sum())
        cost = float(np.sum(np.minimum(e, threshold) ** 2))
        if cnt > best_count or (cnt == best_count and cost < best_cost):
            best, best_count, best_cost = inl, cnt, cost
            frac = cnt / n
            if frac >= 1.0:
                break
            denom = math.log(max(1e-12, 1.0 - frac ** sample))
            needed = math.ceil(math.log(1.0 - confidence) / denom) if denom < 0 else max_iter
    return best


# --------------------------------------------------------------------------- public API
def default_origin(X: FloatArray, crs_units_round: float = 1.0) -> FloatArray:
    """Local origin: rounded mean easting/northing and median height of the GCPs.

    Parameters
    ----------
    X : ndarray, shape (N, 3)
        World points in CRS units.
    crs_units_round : float
        Rounding step of x, y (whole CRS units by default).

    Returns
    -------
    ndarray, shape (3,)
    """
    xy = np.round(X[:, :2].mean(axis=0) / crs_units_round) * crs_units_round
    return np.array([xy[0], xy[1], float(np.median(X[:, 2]))])


def calibrate_from_gcps(
    uv: ArrayLike,
    xyz: ArrayLike,
    image_size: tuple[int, int],
    *,
    crs: str | None = None,
    allow_local: bool = False,
    intrinsics: Intrinsics | None = None,
    estimate: Estimate | None = None,
    ids: Sequence[Any] | None = None,
    origin: ArrayLike | None = None,
    ransac: bool | None = None,
    ransac_threshold_px: float | None = None,
    leave_one_out: bool = True,
    seed: int = 0,
) -> GCPResult:
    """Calibrate a camera from 2D–3D ground control points.

    Parameters
    ----------
    uv : array_like, shape (N, 2)
        Observed (distorted) pixels.
    xyz : array_like, shape (N, 3)
        World coordinates in ``crs`` units (e.g. EPSG:3424 US survey feet).
    image_size : tuple of int
        ``(width, height)``.
    crs : str, optional
        CRS of ``xyz``. Required unless ``allow_local``.
    allow_local : bool, default False
        Accept world coordinates in a local frame without CRS (no lon/lat later).
    intrinsics : Intrinsics, optional
        Known ``K`` and distortion. Without them the focal length is estimated.
    estimate : {"none", "f", "f_k1", "full"}, optional
        Intrinsics to estimate with the pose. Default ``"none"`` with intrinsics, ``"f"``
        without (square pixels, principal point at the image centre). ``"full"`` fits
        ``fx, fy`` from a DLT start (non-coplanar points).
    ids : sequence, optional
        Point names for messages and the per-point report.
    origin : array_like, shape (3,), optional
        Local origin; default :func:`default_origin`.
    ransac : bool, optional
        Force RANSAC on/off. Default: on from :data:`RANSAC_MIN_POINTS` points.
    ransac_threshold_px : float, optional
        Inlier threshold; default ``max(3, 0.0025 · image diagonal)`` pixels.
    leave_one_out : bool, default True
        Compute leave-one-out errors (one refit per inlier, warm-started).
    seed : int, default 0
        RANSAC random seed.

    Returns
    -------
    GCPResult

    Raises
    ------
    MissingCRSError
        No CRS and not ``allow_local``.
    InsufficientPointsError, DegenerateGeometryError, CalibrationError
        Too few / duplicated / collinear points, or no solution.
    """
    if crs is None and not allow_local:
        raise MissingCRSError(
            "no CRS given for the GCP world coordinates; give one (e.g. --crs EPSG:3424), "
            "or declare a local metric frame without lon/lat (--local / allow_local=True)"
        )
    if crs is not None:
        from pipeline.georef import metres_per_unit  # local import: georef imports model

        metres_per_unit(crs)  # validates the CRS (projected, known)
    u = np.asarray(uv, dtype=float).reshape(-1, 2)
    Xw = np.asarray(xyz, dtype=float).reshape(-1, 3)
    names = [str(i) for i in ids] if ids is not None else [str(i + 1) for i in range(len(u))]
    if len(names) != len(u):
        raise CalibrationError(f"{len(names)} ids for {len(u)} points")
    w, h = int(image_size[0]), int(image_size[1])
    if w <= 0 or h <= 0:
        raise CalibrationError(f"image size must be positive, got {w}x{h}")
    est: str = estimate or ("none" if intrinsics is not None else "f")
    if est not in MIN_POINTS:
        raise CalibrationError(f"unknown estimate mode {est!r}; use none, f, f_k1 or full")
    if est == "none" and intrinsics is None:
        raise CalibrationError("estimate='none' needs known intrinsics")
    check_points(u, Xw, names, MIN_POINTS[est])
    org = default_origin(Xw) if origin is None else np.asarray(origin, dtype=float).ravel()
    X = Xw - org
    if est == "full" and _is_coplanar(X, 0.005):
        raise DegenerateGeometryError(
            "estimating the full K needs GCPs off the ground plane (they are coplanar); "
            "use estimate='f' or give intrinsics"
        )
    if intrinsics is not None:
        K0 = np.asarray(intrinsics.K, dtype=float).copy()
        dist0 = as_dist(intrinsics.dist)
    else:
        K0 = default_camera_matrix(w, h, 1.2 * max(w, h))
        dist0 = np.zeros(5)
    n = len(u)
    use_ransac = ransac if ransac is not None else n >= RANSAC_MIN_POINTS[est]
    thr = ransac_threshold_px or max(3.0, 0.0025 * math.hypot(w, h))
    inliers = np.ones(n, dtype=bool)
    rng = np.random.default_rng(seed)
    if use_ransac and n > MIN_POINTS[est]:
        inliers = _ransac(u, X, K0, dist0, est, (w, h), thr, rng)
        if inliers.sum() < MIN_POINTS[est]:
            inliers = np.ones(n, dtype=bool)
    model = _fit(u[inliers], X[inliers], K0, dist0, est, (w, h))
    if model is None:
        raise CalibrationError("no camera fits these GCPs (check the pixel/world pairing and units)")
    errors = model.errors(u, X)
    if use_ransac:
        # grow the consensus with the refined model, then refit once
        new_inl = errors < thr
        if new_inl.sum() >= MIN_POINTS[est] and not np.array_equal(new_inl, inliers):
            inliers = new_inl
            m2 = _fit(u[inliers], X[inliers], K0, dist0, est, (w, h))
            if m2 is not None:
                model = m2
                errors = model.errors(u, X)
    if not np.all(np.isfinite(errors[inliers])):
        raise CalibrationError("fitted camera puts some GCPs behind it; check the correspondences")
    loo = np.full(n, np.nan)
    if leave_one_out and inliers.sum() - 1 >= MIN_POINTS[est]:
        idx = np.flatnonzero(inliers)
        for j in idx:
            keep = idx[idx != j]
            try:
                mi = _refine(model, u[keep], X[keep], est)
            except (ValueError, cv2.error):
                continue
            loo[j] = float(mi.errors(u[j:j + 1], X[j:j + 1])[0])
    e_in = errors[inliers]
    per_point = []
    for i in range(n):
        per_point.append({
            "id": names[i], "u": float(u[i, 0]), "v": float(u[i, 1]),
            "x": float(Xw[i, 0]), "y": float(Xw[i, 1]), "z": float(Xw[i, 2]),
            "error_px": float(errors[i]) if np.isfinite(errors[i]) else None,
            "inlier": bool(inliers[i]),
            "loo_px": float(loo[i]) if np.isfinite(loo[i]) else None,
        })
    loo_in = loo[inliers & np.isfinite(loo)]
    reproj: dict[str, Any] = {
        "per_point": per_point,
        "mean_px": float(np.mean(e_in)),
        "rms_px": float(np.sqrt(np.mean(e_in ** 2))),
        "mse_px2": float(np.mean(e_in ** 2)),
        "median_px": float(np.median(e_in)),
        "max_px": float(np.max(e_in)),
        "n_points": n,
        "n_inliers": int(inliers.sum()),
        "loo_mean_px": float(np.mean(loo_in)) if loo_in.size else None,
        "loo_rms_px": float(np.sqrt(np.mean(loo_in ** 2))) if loo_in.size else None,
        "ransac": bool(use_ransac),
        "ransac_threshold_px": float(thr) if use_ransac else None,
        "estimate": est,
    }
    cal = Calibration(
        K=model.K, dist=model.dist, rvec=model.rvec, tvec=model.tvec, origin=org, crs=crs,
        image_size=(w, h), ground={"type": "plane", "z": float(org[2])}, reprojection=reproj,
        extra={"method": "gcp", "intrinsics_source": intrinsics.source if intrinsics else
               f"estimated:{est}"},
    )
    return GCPResult(calibration=cal, errors_px=errors, inliers=inliers, loo_px=loo)


__all__ = [
    "MIN_POINTS",
    "GCPResult",
    "calibrate_from_gcps",
    "check_points",
    "default_origin",
    "dlt_projection",
    "focal_from_homography",
]
