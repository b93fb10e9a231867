"""Where on the ground is the front of a vehicle whose leading image edge is at ``s_px``?

An STmap strand's leading edge is the farthest scanline pixel covered by the vehicle's image,
not the image of its ground front point. For a vehicle driving away from the camera that edge
is the top of its front (a roof or cab edge), which a ray through it meets on the ground well
beyond the vehicle: at ``d · H / (H − h)`` from the camera's foot for a point of height ``h``
seen from height ``H``. Speeds taken from it are too high by the same factor (9–12 % for a car
seen from 9 m). For a vehicle driving towards the camera the leading edge is its front bumper,
close to the ground.

:class:`FrontModel` removes this parallax with a box model of a vehicle: for ground front
positions along the scanline's ground path it projects a box of the nominal size placed there
(heading along the path), finds the farthest polyline point its image covers, and inverts that
monotone relation. The result is the ground front-centre point of a vehicle of nominal size;
a taller vehicle keeps a smaller residual (``(H − h₀)/(H − h)``).

Pure numpy on a :class:`~pipeline.calibration.model.Calibration`; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from pipeline.calibration.intrinsics import undistort_normalized
from pipeline.calibration.model import Calibration

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class VehicleBox:
    """Nominal vehicle profile in metres: a mid-size sedan by default.

    Two boxes: the body (front to rear, up to the hood's height) and the cabin, whose base
    starts ``cabin_base_back`` behind the front and whose roof starts ``roof_back`` behind it
    (the windscreen's slope). The leading image edge of a receding car is its roof's front or
    its hood's, whichever the camera sees farther; a single box of full height at the front
    would put that edge too far ahead.
    """

    length: float = 4.7
    width: float = 1.85
    height: float = 1.47
    hood_height: float = 0.95
    cabin_base_back: float = 1.5
    roof_back: float = 2.1
    roof_rear: float = 0.9  # roof ends this far before the rear

    def boxes(self) -> list[tuple[float, float, float, float, float, float]]:
        """``(back0_base, back0_top, back1, half_width, z0, z1)`` per box, front at 0."""
        w = 0.5 * self.width
        return [
            (0.0, 0.0, self.length, w, 0.0, self.hood_height),
            (self.cabin_base_back, self.roof_back, self.length - self.roof_rear, 0.95 * w,
             self.hood_height, self.height),
        ]


#: step of the ground front positions (metres), and how far the path is extended before the
#: scanline's first point (a vehicle whose roof is already on the scanline while its front is
#: not)
_STEP_M = 0.25
_EXTEND_M = 12.0


def _hull_exit(hull: F64, seg_a: F64, seg_d: F64, seg_s0: F64, seg_len: F64) -> float:
    """Largest polyline arclength inside the convex polygon ``hull`` (Cyrus–Beck), or NaN."""
    n = hull.shape[0]
    if n < 3:
        return float("nan")
    nx = np.roll(hull, -1, axis=0)
    e = nx - hull
    area2 = float(np.sum(hull[:, 0] * nx[:, 1] - nx[:, 0] * hull[:, 1]))
    sign = 1.0 if area2 > 0 else -1.0
    # inward normals: left of each edge for a counter-clockwise (positive area) polygon
    nrm = sign * np.column_stack([-e[:, 1], e[:, 0]])
    # per segment (rows) and edge (columns): n·(A − Q) + t n·D ≥ 0
    num = np.einsum("ek,sek->se", nrm, seg_a[:, None, :] - hull[None, :, :])
    den = seg_d @ nrm.T
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = -num / den
    lo = np.where(den > 0, bound, -np.inf).max(axis=1, initial=0.0)
    hi = np.where(den < 0, bound, np.inf).min(axis=1, initial=1.0)
    lo = np.maximum(lo, 0.0)
    hi = np.minimum(hi, 1.0)
    parallel_out = ((den == 0) & (num < 0)).any(axis=1)
    ok = (hi >= lo) & ~parallel_out
    if not ok.any():
        return float("nan")
    return float(np.max((seg_s0 + hi * seg_len)[ok]))


def _project_checked(camera: Calibration, X: F64) -> F64:
    """Project points; NaN where the lens model is not invertible (folded back).

    Far outside the field of view a radial polynomial folds over: ``cv2.projectPoints`` then
    puts a point on the wrong side of the image, and a box corner there would make its hull
    cover the whole scanline. Such points do not survive a round trip through
    :func:`undistort_normalized`.
    """
    uv = camera.project(X)
    if not np.any(camera.dist):
        return uv  # a pinhole does not fold
    Xc = camera.camera_points(X)
    with np.errstate(divide="ignore", invalid="ignore"):
        ideal = Xc[:, :2] / Xc[:, 2:3]
    back = undistort_normalized(uv, camera.K, camera.dist)
    bad = ~(np.linalg.norm(back - ideal, axis=1) <= 1e-4 * (1.0 + np.linalg.norm(ideal, axis=1)))
    uv[bad] = np.nan
    return uv


class FrontModel:
    """Maps a scanline's leading-edge arclength ``s_px`` to the vehicle's ground front point.

    Parameters
    ----------
    camera : Calibration
    points : ndarray, shape (N, 2)
        The scanline's turning points ``(u, v)`` (its polyline; ``s_px`` is arclength on it).
    box : VehicleBox, optional
    units_per_m : float
        CRS units per metre (1 for metres, 1/0.3048006 for US survey feet).
    lead_px : float
        How far the ``s_px`` given lie ahead of the leading image edge (pixels of arclength;
        :data:`pipeline.strands.FRONT_LEAD_PX` for the engine's fronts, 0 for true edges).
        It is taken off every ``s_px`` before the model is read.

    Attributes
    ----------
    valid : bool
        False when less than two metres of the scanline meet the ground; :meth:`ground_front`
        then returns NaN and callers fall back to the plain ray through the front pixel.
    """

    def __init__(
        self,
        camera: Calibration,
        points: npt.ArrayLike,
        box: VehicleBox | None = None,
        units_per_m: float = 1.0,
        lead_px: float = 0.0,
    ) -> None:
        box = box or VehicleBox()
        self.units_per_m = units_per_m
        self.lead_px = float(lead_px)
        pts = np.asarray(points, dtype=np.float64)
        d = np.diff(pts, axis=0)
        seg_len = np.hypot(d[:, 0], d[:, 1])
        keep = seg_len > 0
        seg_a, seg_d, seg_len = pts[:-1][keep], d[keep], seg_len[keep]
        seg_s0 = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
        total = float(seg_len.sum())
        # the scanline's ground path, one point per pixel of arclength
        s = np.linspace(0.0, total, max(2, int(np.ceil(total)) + 1))
        uv = np.column_stack([np.interp(s, np.r_[seg_s0, total], np.r_[seg_a[:, 0], pts[-1, 0]]),
                              np.interp(s, np.r_[seg_s0, total], np.r_[seg_a[:, 1], pts[-1, 1]])])
        G = camera.pixel_to_ground(uv)
        finite = np.all(np.isfinite(G), axis=1)
        # the contiguous stretch that meets the ground from the first point on
        stop = int(np.argmin(finite)) if not finite.all() else len(finite)
        G = G[:stop]
        self.valid = False
        self.d = np.zeros(0)
        self.s_lead = np.zeros(0)
        self.path = np.zeros((0, 3))
        if stop < 2:
            return
        step = np.linalg.norm(np.diff(G, axis=0), axis=1)
        dist = np.concatenate([[0.0], np.cumsum(step)])
        if dist[-1] < 2.0 * units_per_m:
            return
        # resample the ground path evenly, extended backwards along its first direction
        ext = _EXTEND_M * units_per_m
        dq = np.arange(-ext, dist[-1] + 1e-9, _STEP_M * units_per_m)
        P = np.column_stack([np.interp(dq, dist, G[:, k]) for k in range(3)])
        head = G[min(len(G) - 1, int(np.searchsorted(dist, 1.0 * units_per_m)))] - G[0]
        head /= max(np.linalg.norm(head), 1e-12)
        before = dq < 0
        P[before] = G[0] + dq[before, None] * head
        # heading: the path's direction over ±1 m
        k = max(1, round(1.0 / _STEP_M))
        T = np.roll(P, -k, axis=0) - np.roll(P, k, axis=0)
        T[:k] = P[2 * k] - P[0]
        T[-k:] = P[-1] - P[-1 - 2 * k] if len(P) > 2 * k else P[-1] - P[0]
        T[:, 2] = 0.0
        T /= np.maximum(np.linalg.norm(T, axis=1, keepdims=True), 1e-12)
        N = np.column_stack([-T[:, 1], T[:, 0], np.zeros(len(T))])
        up = np.array([0.0, 0.0, 1.0])
        lead = np.full(len(P), np.nan)
        for b0, b0_top, b1, hw, z0, z1 in box.boxes():
            corners = []
            for back_base, back_top in ((b0, b0_top), (b1, b1)):
                for side in (-hw, hw):
                    for hgt, back in ((z0, back_base), (z1, back_top)):
                        corners.append(P + units_per_m * (-back * T + side * N + hgt * up))
            C = np.stack(corners, axis=1)  # (M, 8, 3)
            uvc = _project_checked(camera, C.reshape(-1, 3)).reshape(len(P), 8, 2)
            for i in range(len(P)):
                q = uvc[i]
                if not np.all(np.isfinite(q)):
                    continue
                hull = cv2.convexHull(q.astype(np.float32)).reshape(-1, 2).astype(np.float64)
                e = _hull_exit(hull, seg_a, seg_d, seg_s0, seg_len)
                if np.isfinite(e) and not e <= lead[i]:
                    lead[i] = e
        ok = np.isfinite(lead)
        if ok.sum() < 2:
            return
        dq, lead, P = dq[ok], lead[ok], P[ok]
        # the leading edge moves on as the vehicle does: keep it monotone, strictly
        lead = np.maximum.accumulate(lead)
        self.d = dq
        self.s_lead = lead + np.arange(len(lead)) * 1e-9
        self.path = P
        self.valid = True

    def ground_front(self, s_px: npt.ArrayLike) -> F64:
        """Ground front-centre points (CRS units) for leading-edge arclengths ``s_px``.

        Returns
        -------
        ndarray, shape (N, 3)
            NaN rows when the model is not :attr:`valid` or ``s_px`` is NaN. Values beyond
            the modelled range are clamped to its ends.
        """
        s = np.asarray(s_px, dtype=np.float64).ravel() - self.lead_px
        if not self.valid:
            return np.full((s.size, 3), np.nan)
        dd = np.interp(s, self.s_lead, self.d)
        out = np.column_stack([np.interp(dd, self.d, self.path[:, k]) for k in range(3)])
        out[~np.isfinite(s)] = np.nan
        return out

    def path_distance(self, s_px: npt.ArrayLike) -> F64:
        """Distance in metres along the ground path of the ground front for ``s_px``.

        Zero at the scanline's first point (negative before it); the same clamping and NaN
        rules as :meth:`ground_front`. Its time derivative is the vehicle's speed.
        """
        s = np.asarray(s_px, dtype=np.float64).ravel() - self.lead_px
        if not self.valid:
            return np.full(s.size, np.nan)
        out = np.interp(s, self.s_lead, self.d) / self.units_per_m
        out[~np.isfinite(s)] = np.nan
        return np.asarray(out, dtype=np.float64)

    def metres_per_px(self, s_px: npt.ArrayLike) -> F64:
        """Metres of road the ground front moves per pixel of leading edge, at ``s_px``.

        Taken over ±1 px, so that the model's steps (a leading edge that holds while the
        ground front moves on) do not show. NaN when the model is not :attr:`valid`.
        """
        s = np.asarray(s_px, dtype=np.float64).ravel() - self.lead_px
        if not self.valid:
            return np.full(s.size, np.nan)
        d = np.interp(s + 1.0, self.s_lead, self.d) - np.interp(s - 1.0, self.s_lead, self.d)
        return np.asarray(np.abs(d) / (2.0 * self.units_per_m), dtype=np.float64)


__all__ = ["FrontModel", "VehicleBox"]
