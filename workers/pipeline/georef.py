"""Pixel tracks → world tracks: ray → ground surface → CRS → WGS84, plus kinematics.

This is the function ``jobs.process`` calls for every track when a calibration is
given (``docs/contracts.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError

from pipeline.calibration.errors import CalibrationError, MissingCRSError
from pipeline.calibration.model import Calibration
from pipeline.calibration.surface import Surface
from pipeline.kinematics import KinematicsParams, path_kinematics, smooth_kinematics

FloatArray = NDArray[np.float64]

WORLD_KEYS = ("x", "y", "z", "lon", "lat", "speed_mps", "accel_mps2")


@lru_cache(maxsize=32)
def _to_wgs84(crs: str) -> Transformer:
    try:
        src = CRS.from_user_input(crs)
    except CRSError as exc:
        raise CalibrationError(f"unknown CRS {crs!r}: {exc}") from exc
    return Transformer.from_crs(src, CRS.from_epsg(4326), always_xy=True)


@lru_cache(maxsize=32)
def _metres_per_unit(crs: str) -> float:
    try:
        c = CRS.from_user_input(crs)
    except CRSError as exc:
        raise CalibrationError(f"unknown CRS {crs!r}: {exc}") from exc
    if c.is_geographic:
        raise CalibrationError(
            f"CRS {crs} is geographic (degrees); calibrate in a projected CRS such as UTM"
        )
    axes = c.axis_info
    if axes and axes[0].unit_conversion_factor:
        return float(axes[0].unit_conversion_factor)
    return 1.0


def metres_per_unit(crs: str | None) -> float:
    """Length of one horizontal CRS unit in metres (1.0 for a local frame).

    Parameters
    ----------
    crs : str or None
        e.g. ``"EPSG:3424"`` (US survey feet) → 0.3048006.

    Returns
    -------
    float
    """
    return 1.0 if crs is None else _metres_per_unit(crs)


def to_wgs84(crs: str | None, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Transform CRS coordinates to WGS84 longitude/latitude (degrees).

    Parameters
    ----------
    crs : str or None
        Source CRS; ``None`` gives NaN (local frames have no geographic position).
    x, y : array_like
        Coordinates in CRS units.

    Returns
    -------
    lon, lat : ndarray
    """
    xa = np.asarray(x, dtype=float)
    ya = np.asarray(y, dtype=float)
    if crs is None:
        return np.full(xa.shape, np.nan), np.full(ya.shape, np.nan)
    lon, lat = _to_wgs84(crs).transform(xa, ya)
    lon = np.asarray(lon, dtype=float)
    lat = np.asarray(lat, dtype=float)
    bad = ~(np.isfinite(xa) & np.isfinite(ya))
    lon[bad] = np.nan
    lat[bad] = np.nan
    return lon, lat


_CACHE: dict[str, Any] = {"obj": None, "key": None, "cal": None}
_SMALL_KEYS = ("K", "dist", "rvec", "tvec", "R", "P", "origin", "camera_position", "crs",
               "image_size")


def _as_calibration(calib: Mapping[str, Any] | Calibration) -> Calibration:
    """Parse a CALIB.json mapping, reusing the last result for the same unchanged mapping.

    ``jobs.process`` passes the same dict for every track; re-parsing a DEM or TIN ground
    block each time would dominate the georeferencing time.
    """
    if isinstance(calib, Calibration):
        return calib
    key = (repr([calib.get(k) for k in _SMALL_KEYS]), id(calib.get("ground")))
    if _CACHE["obj"] is calib and _CACHE["key"] == key:
        return _CACHE["cal"]
    cal = Calibration.from_json(calib)
    _CACHE.update(obj=calib, key=key, cal=cal)
    return cal


def pixels_to_world(
    calib: Mapping[str, Any] | Calibration, u: ArrayLike, v: ArrayLike, *,
    surface: Surface | None = None, require_crs: bool = False,
) -> dict[str, FloatArray]:
    """Locate pixels on the ground.

    Parameters
    ----------
    calib : mapping or Calibration
        CALIB.json content.
    u, v : array_like, shape (N,)
        Distorted pixel coordinates.
    surface : Surface, optional
        Ground surface overriding the calibration's ``ground`` block.
    require_crs : bool, default False
        Raise :class:`MissingCRSError` when the calibration has no CRS.

    Returns
    -------
    dict
        ``x, y, z`` (CRS units) and ``lon, lat`` (WGS84 degrees; NaN without a CRS or
        where the ray misses the ground).
    """
    cal = _as_calibration(calib)
    if require_crs and cal.crs is None:
        raise MissingCRSError("the calibration has no 'crs'; cannot compute lon/lat")
    ua = np.asarray(u, dtype=float).ravel()
    va = np.asarray(v, dtype=float).ravel()
    if ua.shape != va.shape:
        raise CalibrationError(f"u and v differ in length ({ua.size} vs {va.size})")
    X = cal.pixel_to_ground(np.column_stack([ua, va]), surface=surface)
    lon, lat = to_wgs84(cal.crs, X[:, 0], X[:, 1])
    return {"x": X[:, 0], "y": X[:, 1], "z": X[:, 2], "lon": lon, "lat": lat}


def georeference_track(
    calib: Mapping[str, Any] | Calibration, time_s: ArrayLike, u: ArrayLike, v: ArrayLike, *,
    surface: Surface | None = None, params: KinematicsParams | None = None,
) -> dict[str, FloatArray]:
    """Georeference one pixel track and derive smoothed kinematics.

    Parameters
    ----------
    calib : mapping or Calibration
        CALIB.json content (see ``docs/contracts.md``).
    time_s : array_like, shape (N,)
        Sample times in seconds, increasing.
    u, v : array_like, shape (N,)
        Pixel coordinates of the tracked point (e.g. the vehicle front on the ground).
    surface : Surface, optional
        Ground surface overriding the calibration's ``ground`` block.
    params : KinematicsParams, optional
        Smoothing window and physical caps.

    Returns
    -------
    dict
        ``x, y, z`` (CRS units), ``lon, lat`` (WGS84), ``speed_mps``, ``accel_mps2``; all
        shape (N,). Samples whose ray misses the ground are NaN everywhere.

    Raises
    ------
    CalibrationError
        Malformed calibration or mismatched array lengths.
    """
    cal = _as_calibration(calib)
    t = np.asarray(time_s, dtype=float).ravel()
    world = pixels_to_world(cal, u, v, surface=surface)
    if world["x"].size != t.size:
        raise CalibrationError(f"time_s has {t.size} samples but u/v have {world['x'].size}")
    return _with_kinematics(cal, t, world, params)


def georeference_points(
    calib: Mapping[str, Any] | Calibration, time_s: ArrayLike, xyz: ArrayLike, *,
    params: KinematicsParams | None = None, m_per_px: ArrayLike | None = None,
    path_m: ArrayLike | None = None, measured: ArrayLike | None = None,
) -> dict[str, FloatArray]:
    """World columns and smoothed kinematics of a track already located in the world.

    Used for the ground front points of :class:`pipeline.silhouette.FrontModel`.

    Parameters
    ----------
    calib : mapping or Calibration
    time_s : array_like, shape (N,)
    xyz : array_like, shape (N, 3)
        CRS coordinates; NaN rows stay NaN everywhere.
    params : KinematicsParams, optional
    m_per_px : array_like, shape (N,), optional
        Metres of road one pixel of the tracked front covers at each sample (the noise of
        that sample in :func:`pipeline.kinematics.path_kinematics`).
    path_m : array_like, shape (N,), optional
        Distance in metres along the path the points lie on (``FrontModel.path_distance``).
        When given, speed and acceleration are those of the robust path smoother
        (:func:`pipeline.kinematics.path_kinematics`); otherwise a Savitzky–Golay fit of the
        positions.
    measured : array_like of bool, shape (N,), optional
        False where the front was inferred (bridged or extrapolated): such samples weigh
        less in the path smoother.

    Returns
    -------
    dict
        As :func:`georeference_track`.
    """
    cal = _as_calibration(calib)
    t = np.asarray(time_s, dtype=float).ravel()
    X = np.asarray(xyz, dtype=float).reshape(-1, 3)
    if X.shape[0] != t.size:
        raise CalibrationError(f"time_s has {t.size} samples but xyz has {X.shape[0]}")
    lon, lat = to_wgs84(cal.crs, X[:, 0], X[:, 1])
    world = {"x": X[:, 0], "y": X[:, 1], "z": X[:, 2], "lon": lon, "lat": lat}
    if path_m is None:
        return _with_kinematics(cal, t, world, params)
    D = np.asarray(path_m, dtype=float).ravel().copy()
    D[~np.all(np.isfinite(X), axis=1)] = np.nan
    return _with_speeds(world, lambda: path_kinematics(t, D, m_per_px, measured, params))


def _with_kinematics(
    cal: Calibration, t: FloatArray, world: dict[str, FloatArray],
    params: KinematicsParams | None,
) -> dict[str, FloatArray]:
    scale = metres_per_unit(cal.crs)
    pos_m = np.column_stack([world["x"], world["y"], world["z"]]) * scale
    # subtract the first valid point to keep the polynomial fit well conditioned
    finite = np.all(np.isfinite(pos_m), axis=1)
    if np.any(finite):
        pos_m = pos_m - pos_m[np.flatnonzero(finite)[0]]
    return _with_speeds(world, lambda: smooth_kinematics(t, pos_m, params))


def _with_speeds(
    world: dict[str, FloatArray], smooth: Callable[[], dict[str, FloatArray]]
) -> dict[str, FloatArray]:
    """The world columns with ``speed_mps`` and ``accel_mps2`` from one of the smoothers."""
    try:
        kin = smooth()
    except ValueError as exc:
        raise CalibrationError(f"cannot derive kinematics: {exc}") from exc
    world["speed_mps"] = kin["speed_mps"]
    world["accel_mps2"] = kin["accel_mps2"]
    return {k: np.asarray(world[k], dtype=float) for k in WORLD_KEYS}


__all__ = ["WORLD_KEYS", "georeference_points", "georeference_track", "metres_per_unit", "pixels_to_world", "to_wgs84"]
