"""Pinhole camera of the synthetic scene (local metric frame, no lens distortion).

The local frame is metric with ``x`` east, ``y`` north and ``z`` up; its origin is the scene
origin in the site CRS (EPSG:32618), so a CRS point ``X`` has local coordinates ``X - origin``,
exactly as in the CALIB.json convention of ``docs/contracts.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    Attributes
    ----------
    K : ndarray, shape (3, 3)
        Intrinsic matrix.
    R : ndarray, shape (3, 3)
        Rotation local frame -> camera frame (camera ``x`` right, ``y`` down, ``z`` forward).
    C : ndarray, shape (3,)
        Camera centre in local metres.
    width, height : int
        Image size in pixels.
    """

    K: FloatArray
    R: FloatArray
    C: FloatArray
    width: int
    height: int

    @property
    def t(self) -> FloatArray:
        """Translation ``t = -R C`` of the world -> camera transform."""
        return np.asarray(-self.R @ self.C, dtype=np.float64)

    @property
    def forward(self) -> FloatArray:
        """Unit optical axis in the local frame."""
        return np.asarray(self.R[2], dtype=np.float64)

    def to_camera(self, pts: FloatArray) -> FloatArray:
        """Local points ``(..., 3)`` -> camera coordinates ``(..., 3)``."""
        return np.asarray((np.asarray(pts, dtype=np.float64) - self.C) @ self.R.T)

    def project(self, pts: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Project local points.

        Parameters
        ----------
        pts : ndarray, shape (..., 3)
            Local points in metres.

        Returns
        -------
        uv : ndarray, shape (..., 2)
            Pixel coordinates (meaningless where ``depth <= 0``).
        depth : ndarray, shape (...)
            Depth along the optical axis.
        """
        pc = self.to_camera(pts)
        z = pc[..., 2]
        zs = np.where(np.abs(z) < 1e-9, 1e-9, z)
        k = self.K
        u = k[0, 0] * pc[..., 0] / zs + k[0, 1] * pc[..., 1] / zs + k[0, 2]
        v = k[1, 1] * pc[..., 1] / zs + k[1, 2]
        return np.stack([u, v], axis=-1), z

    def pixel_rays(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """Unit viewing rays (local frame) through pixel coordinates ``u, v`` (same shape)."""
        kinv = np.linalg.inv(self.K)
        pix = np.stack([u, v, np.ones_like(u)], axis=-1)
        d = pix @ kinv.T @ self.R
        return np.asarray(d / np.linalg.norm(d, axis=-1, keepdims=True))

    def ground_points(
        self, u: FloatArray, v: FloatArray, z: float = 0.0
    ) -> tuple[FloatArray, FloatArray]:
        """Intersect pixel rays with the plane ``Z = z``.

        Returns
        -------
        xy : ndarray, shape (..., 2)
            Ground point (NaN where the ray does not hit the plane in front of the camera).
        dist : ndarray, shape (...)
            Distance along the ray (``inf`` where it misses).
        """
        d = self.pixel_rays(u, v)
        dz = d[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (z - self.C[2]) / dz
        hit = (dz < -1e-6) & (lam > 0)
        lam = np.where(hit, lam, np.inf)
        xy = self.C[:2] + d[..., :2] * np.where(hit, lam, np.nan)[..., None]
        return xy, lam


def look_camera(
    position: FloatArray,
    heading_rad: float,
    tilt_rad: float,
    roll_rad: float,
    hfov_rad: float,
    width: int,
    height: int,
    principal_offset: tuple[float, float] = (0.0, 0.0),
) -> Camera:
    """Build a camera from a position and viewing angles.

    Parameters
    ----------
    position : ndarray, shape (3,)
        Camera centre (local metres).
    heading_rad : float
        Direction of the optical axis in the ground plane, counter-clockwise from local ``+x``.
    tilt_rad : float
        Depression angle below the horizon (positive looks down).
    roll_rad : float
        Rotation about the optical axis.
    hfov_rad : float
        Horizontal field of view.
    width, height : int
        Image size.
    principal_offset : (du, dv)
        Principal point offset from the image centre, pixels.

    Returns
    -------
    Camera
    """
    f = np.array(
        [
            math.cos(tilt_rad) * math.cos(heading_rad),
            math.cos(tilt_rad) * math.sin(heading_rad),
            -math.sin(tilt_rad),
        ]
    )
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(f, up)
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    right2 = cr * right + sr * down
    down2 = -sr * right + cr * down
    rot = np.stack([right2, down2, f])
    fx = (width / 2.0) / math.tan(hfov_rad / 2.0)
    k = np.array(
        [
            [fx, 0.0, width / 2.0 + principal_offset[0]],
            [0.0, fx, height / 2.0 + principal_offset[1]],
            [0.0, 0.0, 1.0],
        ]
    )
    return Camera(K=k, R=rot, C=np.asarray(position, dtype=np.float64), width=width, height=height)


def calibration_dict(cam: Camera, origin: FloatArray, crs: str = "EPSG:32618") -> dict[str, Any]:
    """The true camera in the CALIB.json format of ``docs/contracts.md``.

    Parameters
    ----------
    cam : Camera
        Camera in the local frame (local = CRS - origin).
    origin : ndarray, shape (3,)
        Local origin ``[x0, y0, z0]`` in CRS units; the ground plane is ``Z = z0``.
    crs : str
        CRS of the origin.

    Returns
    -------
    dict
        JSON-serialisable calibration with zero reprojection errors.
    """
    rvec, _ = cv2.Rodrigues(cam.R)
    tvec = cam.t
    p = cam.K @ np.hstack([cam.R, tvec[:, None]])
    org = np.asarray(origin, dtype=np.float64)
    return {
        "K": cam.K.tolist(),
        "dist": [0.0, 0.0, 0.0, 0.0, 0.0],
        "rvec": rvec.ravel().tolist(),
        "tvec": tvec.tolist(),
        "origin": org.tolist(),
        "P": p.tolist(),
        "camera_position": (org + cam.C).tolist(),
        "crs": crs,
        "image_size": [cam.width, cam.height],
        "reprojection": {"per_point": [], "mean_px": 0.0, "rms_px": 0.0, "mse_px2": 0.0},
        "ground": {"type": "plane", "z": float(org[2])},
        "source": "simt synth (ground truth)",
    }
