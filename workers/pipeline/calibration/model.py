"""The camera model behind ``CALIB.json``.

A world point ``X`` (CRS units) projects as
``cv2.projectPoints(X − origin, rvec, tvec, K, dist)`` (see ``docs/contracts.md``). The
``origin`` keeps large projected coordinates (UTM, State Plane) out of the rotation and
translation, so every quantity stays well conditioned in float64.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import rq

from pipeline.calibration.errors import CalibrationError
from pipeline.calibration.intrinsics import as_camera_matrix, as_dist, undistort_normalized
from pipeline.calibration.surface import PlaneSurface, Surface, surface_from_json

FloatArray = NDArray[np.float64]

#: Keys written by :meth:`Calibration.to_json` itself (everything else is passed through).
CORE_KEYS = frozenset({
    "K", "dist", "rvec", "tvec", "origin", "P", "camera_position", "crs", "image_size",
    "reprojection", "ground", "R",
})


def _vec3(value: Any, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size != 3:
        raise CalibrationError(f"{name} must have 3 values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{name} contains non-finite values")
    return arr


def rotation_from_rvec(rvec: ArrayLike) -> FloatArray:
    """Rodrigues vector → 3×3 rotation matrix."""
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3, 1))
    return np.asarray(R, dtype=float)


def rvec_from_rotation(R: ArrayLike) -> FloatArray:
    """3×3 rotation matrix (re-orthonormalised by SVD) → Rodrigues vector."""
    Rm = np.asarray(R, dtype=float).reshape(3, 3)
    U, _, Vt = np.linalg.svd(Rm)
    Rm = U @ Vt
    if np.linalg.det(Rm) < 0:
        raise CalibrationError("rotation matrix has determinant -1 (a reflection)")
    rv, _ = cv2.Rodrigues(Rm)
    return np.asarray(rv, dtype=float).ravel()


def decompose_projection_matrix(P: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Split ``P = λ K [R | t]`` into ``K`` (K[2,2] = 1, positive focal), ``R``, ``t``.

    Parameters
    ----------
    P : array_like, shape (3, 4)
        Finite projective camera.

    Returns
    -------
    K, R, t : ndarray
        Shapes (3, 3), (3, 3), (3,).

    Raises
    ------
    CalibrationError
        When the left 3×3 block is singular.
    """
    Pm = np.asarray(P, dtype=float)
    if Pm.shape == (4, 4):
        Pm = Pm[:3]
    if Pm.shape != (3, 4):
        raise CalibrationError(f"projection matrix must be 3x4, got {Pm.shape}")
    M = Pm[:, :3]
    det = np.linalg.det(M)
    if abs(det) < 1e-12 * max(1.0, float(np.abs(M).max())) ** 3:
        raise CalibrationError("projection matrix is singular (not a finite camera)")
    if det < 0:
        Pm = -Pm
        M = -M
    Kr, R = rq(M)
    D = np.diag(np.sign(np.diag(Kr)))
    Kr = Kr @ D
    R = D @ R
    t = np.linalg.solve(Kr, Pm[:, 3])
    K = Kr / Kr[2, 2]
    if np.linalg.det(R) < 0:  # cannot happen after the sign fix, kept as a guard
        R = -R
        t = -t
    return K, R, t


@dataclass(eq=False)
class Calibration:
    """A calibrated pinhole camera with lens distortion in a (projected) CRS.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        Camera matrix (OpenCV ignores the skew term ``K[0, 1]`` when projecting).
    dist : ndarray, shape (n,)
        OpenCV distortion coefficients.
    rvec, tvec : ndarray, shape (3,)
        World-to-camera rotation (Rodrigues) and translation for origin-shifted points.
    origin : ndarray, shape (3,)
        Local origin in CRS units, subtracted from world points before ``R, t``.
    crs : str or None
        CRS of world coordinates (e.g. ``"EPSG:32618"``); ``None`` for a local frame.
    image_size : tuple of int or None
        ``(width, height)``.
    ground : dict or None
        The ``ground`` block (see :func:`pipeline.calibration.surface.surface_from_json`).
    reprojection : dict or None
        Fit statistics (``per_point``, ``mean_px``, ``rms_px``, ``mse_px2``...).
    extra : dict
        Any other keys of the JSON, passed through unchanged.
    """

    K: FloatArray
    dist: FloatArray
    rvec: FloatArray
    tvec: FloatArray
    origin: FloatArray = field(default_factory=lambda: np.zeros(3))
    crs: str | None = None
    image_size: tuple[int, int] | None = None
    ground: dict[str, Any] | None = None
    reprojection: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.K = as_camera_matrix(self.K)
        self.dist = as_dist(self.dist)
        self.rvec = _vec3(self.rvec, "rvec")
        self.tvec = _vec3(self.tvec, "tvec")
        self.origin = _vec3(self.origin, "origin")
        if self.image_size is not None:
            w, h = (int(self.image_size[0]), int(self.image_size[1]))
            if w <= 0 or h <= 0:
                raise CalibrationError(f"image_size must be positive, got {w}x{h}")
            self.image_size = (w, h)
        self._surface: Surface | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_json(cls, obj: Mapping[str, Any] | str | bytes) -> Calibration:
        """Build from a CALIB.json document (dict or JSON text).

        ``rvec`` may be replaced by a 3×3 ``R``; ``tvec`` by ``camera_position``; and
        ``K``/``rvec``/``tvec`` together by a 3×4 ``P`` (for origin-shifted points).

        Parameters
        ----------
        obj : mapping, str or bytes
            The decoded JSON object or its text.

        Returns
        -------
        Calibration

        Raises
        ------
        CalibrationError
            Missing or malformed fields.
        """
        if isinstance(obj, str | bytes):
            try:
                obj = json.loads(obj)
            except json.JSONDecodeError as exc:
                raise CalibrationError(f"calibration is not valid JSON: {exc}") from exc
        if not isinstance(obj, Mapping):
            raise CalibrationError("calibration must be a JSON object")
        try:
            origin = _vec3(obj.get("origin", [0.0, 0.0, 0.0]), "origin")
            K_raw = obj.get("K")
            rvec: FloatArray | None = None
            tvec: FloatArray | None = None
            if obj.get("rvec") is not None:
                rvec = _vec3(obj["rvec"], "rvec")
            elif obj.get("R") is not None:
                rvec = rvec_from_rotation(np.asarray(obj["R"], dtype=float))
            if obj.get("tvec") is not None:
                tvec = _vec3(obj["tvec"], "tvec")
            if K_raw is None or rvec is None or tvec is None:
                if obj.get("P") is not None:
                    Kp, Rp, tp = decompose_projection_matrix(obj["P"])
                    K_raw = Kp if K_raw is None else K_raw
                    rvec = rvec_from_rotation(Rp) if rvec is None else rvec
                    tvec = tp if tvec is None else tvec
                elif rvec is not None and obj.get("camera_position") is not None:
                    C = _vec3(obj["camera_position"], "camera_position") - origin
                    tvec = -rotation_from_rvec(rvec) @ C
            missing = [n for n, v in (("K", K_raw), ("rvec", rvec), ("tvec", tvec)) if v is None]
            if missing:
                raise CalibrationError(
                    f"calibration is missing {', '.join(missing)} (or a 3x4 'P' to derive them)"
                )
            size = obj.get("image_size")
            if size is not None:
                size = (int(size[0]), int(size[1]))
            crs = obj.get("crs")
            ground = obj.get("ground")
            if ground is not None and not isinstance(ground, Mapping):
                raise CalibrationError("'ground' must be an object")
            extra = {k: v for k, v in obj.items() if k not in CORE_KEYS}
            assert rvec is not None and tvec is not None
            return cls(
                K=np.asarray(K_raw, dtype=float), dist=as_dist(obj.get("dist")), rvec=rvec,
                tvec=tvec, origin=origin, crs=None if crs in (None, "") else str(crs),
                image_size=size, ground=dict(ground) if ground is not None else None,
                reprojection=obj.get("reprojection"), extra=extra,
            )
        except (TypeError, ValueError, IndexError) as exc:
            if isinstance(exc, CalibrationError):
                raise
            raise CalibrationError(f"malformed calibration: {exc}") from exc

    @classmethod
    def from_projection_matrix(
        cls, P: ArrayLike, *, origin: ArrayLike = (0.0, 0.0, 0.0), crs: str | None = None,
        image_size: tuple[int, int] | None = None, dist: ArrayLike | None = None,
    ) -> Calibration:
        """Build from a 3×4 projection matrix acting on origin-shifted points.

        Parameters
        ----------
        P : array_like, shape (3, 4)
            Projection matrix.
        origin : array_like, shape (3,)
            Local origin in CRS units.
        crs : str, optional
            CRS of world coordinates.
        image_size : tuple of int, optional
            ``(width, height)``.
        dist : array_like, optional
            Distortion coefficients applied after the projection.

        Returns
        -------
        Calibration
        """
        K, R, t = decompose_projection_matrix(P)
        return cls(K=K, dist=as_dist(dist), rvec=rvec_from_rotation(R), tvec=t,
                   origin=np.asarray(origin, dtype=float), crs=crs, image_size=image_size)

    def to_json(self) -> dict[str, Any]:
        """Return the CALIB.json document (all contract keys plus pass-through extras)."""
        out: dict[str, Any] = dict(self.extra)
        out.update({
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "rvec": self.rvec.tolist(),
            "tvec": self.tvec.tolist(),
            "origin": self.origin.tolist(),
            "P": self.P.tolist(),
            "camera_position": self.camera_position.tolist(),
            "crs": self.crs,
            "image_size": list(self.image_size) if self.image_size is not None else None,
        })
        if self.reprojection is not None:
            out["reprojection"] = self.reprojection
        if self.ground is not None:
            out["ground"] = self.ground
        return out

    # ------------------------------------------------------------------ geometry
    @property
    def R(self) -> FloatArray:
        """World-to-camera rotation matrix."""
        return rotation_from_rvec(self.rvec)

    @property
    def P(self) -> FloatArray:
        """``K [R | t]`` for origin-shifted world points (ignores distortion)."""
        return np.asarray(self.K @ np.column_stack([self.R, self.tvec]), dtype=float)

    @property
    def camera_center_local(self) -> FloatArray:
        """Camera centre in the origin-shifted frame, ``−Rᵀ t``."""
        return np.asarray(-self.R.T @ self.tvec, dtype=float)

    @property
    def camera_position(self) -> FloatArray:
        """Camera centre in CRS units."""
        return self.origin + self.camera_center_local

    @property
    def surface(self) -> Surface:
        """Ground surface from the ``ground`` block (default: plane ``z = origin z``)."""
        if self._surface is None:
            self._surface = surface_from_json(self.ground, default_z=float(self.origin[2]))
        return self._surface

    def set_surface(self, surface: Surface | None) -> None:
        """Replace the ground surface (and the ``ground`` block, unless it is a TIN/DEM object).

        Parameters
        ----------
        surface : Surface or None
            New surface; ``None`` resets to the ``ground`` block.
        """
        self._surface = surface
        if isinstance(surface, PlaneSurface):
            self.ground = surface.to_json()

    def camera_points(self, X: ArrayLike) -> FloatArray:
        """World points (CRS units) → camera-frame coordinates ``R (X − origin) + t``."""
        Xw = np.asarray(X, dtype=float).reshape(-1, 3)
        return np.asarray((Xw - self.origin) @ self.R.T + self.tvec, dtype=float)

    def project(self, X: ArrayLike, *, keep_behind: bool = False) -> FloatArray:
        """Project world points to distorted pixels.

        Parameters
        ----------
        X : array_like, shape (N, 3)
            World points in CRS units.
        keep_behind : bool, default False
            Keep OpenCV's (meaningless) projection of points behind the camera instead of NaN.

        Returns
        -------
        ndarray, shape (N, 2)
        """
        Xw = np.asarray(X, dtype=float).reshape(-1, 3)
        if len(Xw) == 0:
            return np.zeros((0, 2))
        uv, _ = cv2.projectPoints(
            (Xw - self.origin).reshape(-1, 1, 3), self.rvec, self.tvec, self.K, self.dist
        )
        out = np.asarray(uv, dtype=float).reshape(-1, 2)
        if not keep_behind:
            depth = self.camera_points(Xw)[:, 2]
            out[~(depth > 0)] = np.nan
        return out

    def pixel_to_ray(self, uv: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Back-project pixels to world rays.

        Parameters
        ----------
        uv : array_like, shape (N, 2)
            Distorted pixel coordinates.

        Returns
        -------
        origin : ndarray, shape (3,)
            Camera centre in CRS units.
        directions : ndarray, shape (N, 3)
            Unit ray directions in the world frame (NaN for non-finite pixels).
        """
        xy = undistort_normalized(uv, self.K, self.dist)
        d_cam = np.column_stack([xy, np.ones(len(xy))])
        d = d_cam @ self.R  # = (Rᵀ d_cam)ᵀ
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        return self.camera_position, d

    def pixel_to_ground(self, uv: ArrayLike, surface: Surface | None = None) -> FloatArray:
        """Intersect pixel rays with the ground surface.

        Parameters
        ----------
        uv : array_like, shape (N, 2)
            Distorted pixel coordinates.
        surface : Surface, optional
            Overrides :attr:`surface`.

        Returns
        -------
        ndarray, shape (N, 3)
            World points in CRS units; NaN where the ray misses (e.g. above the horizon).
        """
        C, d = self.pixel_to_ray(uv)
        surf = surface if surface is not None else self.surface
        return surf.intersect(C, d)

    def reprojection_errors(self, uv: ArrayLike, X: ArrayLike) -> FloatArray:
        """Per-point pixel distance between observed ``uv`` and projected ``X``."""
        proj = self.project(X, keep_behind=True)
        return np.asarray(np.linalg.norm(proj - np.asarray(uv, dtype=float).reshape(-1, 2),
                                         axis=1), dtype=float)

    def horizon_v(self, u: float) -> float:
        """Image row of the horizon of the plane ``z = const`` at column ``u`` (no distortion)."""
        l_inf = np.linalg.inv(self.K).T @ (self.R @ np.array([0.0, 0.0, 1.0]))
        if abs(l_inf[1]) < 1e-15:
            return float("nan")
        return float(-(l_inf[0] * u + l_inf[2]) / l_inf[1])


__all__ = [
    "Calibration",
    "decompose_projection_matrix",
    "rotation_from_rvec",
    "rvec_from_rotation",
]
