"""Is a track on one scanline the body of a vehicle tracked on the neighbouring one?

A tall vehicle seen in perspective covers the scanline of the lane next to it, and draws a
strand there, locked to its own. In pixels alone, such an *invader* looks much like a second
vehicle driving side by side with the first: both leave a green light together. With a
calibrated camera the question has a physical answer: the invader's front pixel looks at the
vehicle's body. For each frame the neighbour's front pixel is located on the ground (``P``)
with the direction of its lane there (``e``), and the ray of the questioned front pixel is
intersected with the box a large vehicle fills behind ``P``: ``length`` back along ``e``,
``width`` across, ``height`` up. A real vehicle in the other lane is seen on the road beside
that box, not through it.

Pure geometry: arrays in, arrays out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]


class Camera(Protocol):
    """What the test needs of a calibration (``pipeline.calibration.model.Calibration``)."""

    crs: str | None

    def pixel_to_ray(self, uv: npt.ArrayLike) -> tuple[F64, F64]: ...

    def pixel_to_ground(self, uv: npt.ArrayLike) -> F64: ...


@dataclass(frozen=True)
class BodyBox:
    """The space a large vehicle fills behind its front, in metres.

    Attributes
    ----------
    length, width, height : float
    ahead : float
        Margin in front of the located front point.
    """

    length: float = 10.0
    width: float = 2.2
    height: float = 3.8
    ahead: float = 0.5


def lane_directions(
    camera: Camera, lane_uv: npt.NDArray[Any], rows: F64, step: int = 4
) -> F64:
    """Unit ground direction of a scanline at fractional rows (pixels along it).

    Parameters
    ----------
    camera : Camera
    lane_uv : ndarray, shape (L, 2)
        The scanline's pixels in order.
    rows : ndarray, shape (N,)
        Rows at which the direction is wanted.
    step : int
        Half-width (rows) of the finite difference.

    Returns
    -------
    ndarray, shape (N, 3)
        Horizontal unit vectors (NaN where the ground is not hit).
    """
    n = lane_uv.shape[0]
    r = np.clip(np.rint(rows).astype(np.int64), 0, n - 1)
    a = np.clip(r - step, 0, n - 1)
    b = np.clip(r + step, 0, n - 1)
    ga = camera.pixel_to_ground(lane_uv[a].astype(np.float64))
    gb = camera.pixel_to_ground(lane_uv[b].astype(np.float64))
    d = gb - ga
    d[:, 2] = 0.0
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(d / norm, dtype=np.float64)


def rays_through_body(
    camera: Camera,
    ray_uv: F64,
    front_uv: F64,
    front_dir: F64,
    box: BodyBox,
    metres_per_unit: float = 1.0,
) -> npt.NDArray[np.bool_]:
    """Per frame: does the ray of ``ray_uv`` pass through the body behind ``front_uv``?

    Parameters
    ----------
    camera : Camera
    ray_uv : ndarray, shape (N, 2)
        Pixels of the questioned front.
    front_uv : ndarray, shape (N, 2)
        Pixels of the other vehicle's front (located on the ground).
    front_dir : ndarray, shape (N, 3)
        Its lane direction on the ground (unit, horizontal).
    box : BodyBox
    metres_per_unit : float
        Metres per CRS unit (the box is in metres).

    Returns
    -------
    ndarray of bool, shape (N,)
        False where the ground or the direction is unknown.
    """
    C, d = camera.pixel_to_ray(ray_uv)
    P = camera.pixel_to_ground(front_uv)
    s = 1.0 / metres_per_unit
    e = front_dir
    z = np.broadcast_to(np.array([0.0, 0.0, 1.0]), e.shape)
    lat = np.cross(z, e)
    rel = C[None, :] - P
    # ray in the box frame: origin o, direction q
    o = np.stack([(rel * e).sum(1), (rel * lat).sum(1), rel[:, 2]], axis=1)
    q = np.stack([(d * e).sum(1), (d * lat).sum(1), d[:, 2]], axis=1)
    lo = np.array([-box.length, -0.5 * box.width, 0.0]) * s
    hi = np.array([box.ahead, 0.5 * box.width, box.height]) * s
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - o) / q
        t2 = (hi - o) / q
    # a ray parallel to a slab is inside it for all t, or never
    par = np.abs(q) < 1e-12
    inside_par = (o >= lo) & (o <= hi)
    tmin = np.where(par, np.where(inside_par, -np.inf, np.inf), np.minimum(t1, t2))
    tmax = np.where(par, np.where(inside_par, np.inf, -np.inf), np.maximum(t1, t2))
    enter = tmin.max(axis=1)
    leave = tmax.min(axis=1)
    ok = np.isfinite(P).all(axis=1) & np.isfinite(e).all(axis=1)
    return np.asarray(ok & (leave >= np.maximum(enter, 0.0)), dtype=bool)
