"""Synthetic cameras and ground views for tests and benchmarks (generated, never stored).

``make_camera`` builds a roadside camera from height, heading, tilt and focal length;
``ground_texture`` and ``render_ground_view`` render what a (PTZ) camera sees of a textured
ground plane, so feature matching can be exercised with an exactly known geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.calibration.model import Calibration

FloatArray = NDArray[np.float64]

#: A local origin near the seed's site (New Brunswick, NJ: 40.4963 N, 74.4461 W) in UTM 18N.
UTM18_ORIGIN = np.array([546937.0, 4482991.0, 20.0])


def look_rotation(yaw_deg: float, tilt_deg: float, roll_deg: float = 0.0) -> FloatArray:
    """World→camera rotation of a camera with heading ``yaw`` and tilt from the nadir.

    Parameters
    ----------
    yaw_deg : float
        Heading, clockwise from +y (north).
    tilt_deg : float
        Angle between the optical axis and the downward vertical (90 = horizontal view).
    roll_deg : float
        Rotation about the optical axis.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    yaw, tilt = np.radians(yaw_deg), np.radians(tilt_deg)
    fwd = np.array([np.sin(yaw) * np.sin(tilt), np.cos(yaw) * np.sin(tilt), -np.cos(tilt)])
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.vstack([right, down, fwd])
    if roll_deg:
        c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R
    return R


def make_camera(
    *, f: float = 1800.0, size: tuple[int, int] = (2704, 1520), height: float = 12.0,
    yaw: float = 20.0, tilt: float = 62.0, roll: float = 0.0, dist: ArrayLike | None = None,
    origin: ArrayLike = UTM18_ORIGIN, crs: str | None = "EPSG:32618",
    centre_xy: tuple[float, float] = (-3.0, -5.0),
) -> Calibration:
    """A pinhole camera ``height`` metres above the origin's ground (``centre_xy`` offset).

    Returns
    -------
    Calibration
        Principal point at the image centre, square pixels.
    """
    w, h = size
    K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    R = look_rotation(yaw, tilt, roll)
    C = np.array([centre_xy[0], centre_xy[1], height])
    rvec = np.asarray(cv2.Rodrigues(R)[0], dtype=float).ravel()
    return Calibration(K=K, dist=np.zeros(5) if dist is None else np.asarray(dist, float),
                       rvec=rvec, tvec=-R @ C, origin=np.asarray(origin, dtype=float), crs=crs,
                       image_size=(int(w), int(h)))


def visible_points(
    cam: Calibration, n: int, rng: np.random.Generator, *, elevated_every: int = 0,
    margin: float = 30.0, xy_range: tuple[float, float, float, float] = (-30, 40, 0, 80),
) -> tuple[FloatArray, FloatArray]:
    """``n`` random ground points (every ``elevated_every``-th 1–5 m up) inside the image.

    Returns
    -------
    X : ndarray, shape (n, 3)
        World points (CRS units).
    uv : ndarray, shape (n, 2)
        Their exact projections.
    """
    assert cam.image_size is not None
    w, h = cam.image_size
    pts: list[FloatArray] = []
    for _ in range(200 * n):
        p = cam.origin + np.array([rng.uniform(*xy_range[:2]), rng.uniform(*xy_range[2:]), 0.0])
        if elevated_every and len(pts) % elevated_every == elevated_every - 1:
            p[2] += rng.uniform(1.0, 5.0)
        uv = cam.project(p[None])[0]
        if (np.all(np.isfinite(uv)) and margin < uv[0] < w - margin and margin < uv[1] < h - margin
                and _monotonic(cam, p)):
            pts.append(p)
            if len(pts) == n:
                break
    X = np.array(pts)
    return X, cam.project(X)


def _monotonic(cam: Calibration, X: FloatArray) -> bool:
    """Whether X lies where the radial distortion is still monotonic (inside the real FOV).

    Beyond that radius OpenCV's polynomial folds back and maps points behind the lens' field
    of view into the image, which no real camera sees.
    """
    d = np.zeros(8)
    d[: min(8, cam.dist.size)] = cam.dist[:8]
    k1, k2, k3 = d[0], d[1], d[4] if cam.dist.size >= 5 else 0.0
    xc = cam.camera_points(X[None])[0]
    r2 = (xc[0] ** 2 + xc[1] ** 2) / xc[2] ** 2
    return bool(1 + 3 * k1 * r2 + 5 * k2 * r2 ** 2 + 7 * k3 * r2 ** 3 > 0.2)


@dataclass(frozen=True)
class GroundTexture:
    """A north-up orthophoto of the ground plane ``z = origin z``.

    Attributes
    ----------
    image : ndarray of uint8, shape (N, N)
    x0, y0 : float
        Local (origin-shifted) coordinates of the south-west corner.
    size_m : float
        Side length in metres.
    """

    image: NDArray[np.uint8]
    x0: float
    y0: float
    size_m: float

    @property
    def pixel_to_local(self) -> FloatArray:
        """3×3 map from texture pixels ``(col, row, 1)`` to local ground ``(x, y, 1)``."""
        res = self.size_m / self.image.shape[1]
        return np.array([[res, 0.0, self.x0], [0.0, -res, self.y0 + self.size_m], [0.0, 0.0, 1.0]])


def ground_texture(
    rng: np.random.Generator, *, pixels: int = 2048, size_m: float = 120.0,
    x0: float = -60.0, y0: float = -20.0,
) -> GroundTexture:
    """Multi-scale random texture (asphalt-like noise plus blobs) for feature matching."""
    tex = np.zeros((pixels, pixels), np.float32)
    for sigma in (40.0, 12.0, 4.0, 1.5):
        noise = rng.normal(0.0, 1.0, (pixels, pixels)).astype(np.float32)
        tex += np.sqrt(sigma) * cv2.GaussianBlur(noise, (0, 0), sigma)
    img = cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return GroundTexture(np.asarray(img), float(x0), float(y0), float(size_m))


def render_ground_view(cam: Calibration, texture: GroundTexture) -> NDArray[np.uint8]:
    """What ``cam`` (no distortion) sees of the textured ground plane.

    The camera must not see the horizon (the plane's image would wrap around).
    """
    assert cam.image_size is not None
    R = cam.R
    H = cam.K @ np.column_stack([R[:, 0], R[:, 1], cam.tvec]) @ texture.pixel_to_local
    return np.asarray(cv2.warpPerspective(texture.image, H, cam.image_size, flags=cv2.INTER_LINEAR))


def checkerboard_image(cols: int = 9, rows: int = 6, square: int = 60, border: int = 60
                       ) -> NDArray[np.uint8]:
    """A flat checkerboard with ``cols × rows`` inner corners (white border)."""
    h, w = (rows + 1) * square + 2 * border, (cols + 1) * square + 2 * border
    img = np.full((h, w), 255, np.uint8)
    for r in range(rows + 1):
        for c in range(cols + 1):
            if (r + c) % 2 == 0:
                y, x = border + r * square, border + c * square
                img[y:y + square, x:x + square] = 0
    return img


def render_checkerboard_views(
    K: ArrayLike, dist: ArrayLike, size: tuple[int, int], n: int = 7, seed: int = 0,
    pattern: tuple[int, int] = (9, 6),
) -> list[NDArray[np.uint8]]:
    """Views of a checkerboard through a camera with lens distortion (exact inverse mapping).

    Parameters
    ----------
    K : array_like, shape (3, 3)
    dist : array_like
        OpenCV distortion.
    size : tuple of int
        ``(width, height)``.
    n : int
        Number of views (random poses 1100–1500 board pixels away, ±15° roll).
    seed : int
    pattern : tuple of int
        Inner corners.

    Returns
    -------
    list of ndarray
    """
    rng = np.random.default_rng(seed)
    board = checkerboard_image(*pattern)
    Km = np.asarray(K, dtype=float)
    dm = np.asarray(dist, dtype=float)
    w, h = size
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    xy = cv2.undistortPoints(np.stack([uu, vv], -1).reshape(-1, 1, 2), Km, dm,
                             criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 1e-9))
    rays = np.column_stack([xy.reshape(-1, 2), np.ones(w * h)])
    views: list[NDArray[np.uint8]] = []
    for _ in range(n):
        centre = np.array([board.shape[1] / 2, board.shape[0] / 2, 0.0])
        C = centre + np.array([rng.uniform(-450, 450), rng.uniform(-350, 350),
                               -rng.uniform(1100, 1500)])
        z = centre + np.r_[rng.uniform(-40, 40, 2), 0.0] - C
        z /= np.linalg.norm(z)
        roll = np.radians(rng.uniform(-15, 15))
        x = np.cross([np.sin(roll), np.cos(roll), 0.0], z)
        x /= np.linalg.norm(x)
        R = np.vstack([x, np.cross(z, x), z])  # board frame: x right, y down, z into the board
        d = rays @ R
        s = -C[2] / d[:, 2]
        P = C + s[:, None] * d
        mapx = P[:, 0].reshape(h, w).astype(np.float32)
        mapy = P[:, 1].reshape(h, w).astype(np.float32)
        views.append(np.asarray(cv2.remap(board, mapx, mapy, cv2.INTER_LINEAR, borderValue=255),
                                dtype=np.uint8))
    return views


__all__ = [
    "UTM18_ORIGIN",
    "GroundTexture",
    "checkerboard_image",
    "ground_texture",
    "look_rotation",
    "make_camera",
    "render_checkerboard_views",
    "render_ground_view",
    "visible_points",
]
