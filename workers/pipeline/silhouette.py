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
a taller vehicle keeps a smaller residual (``(H − h₀)/(H − h)``). The same projection gives the
nearest covered point, the trailing edge (:meth:`FrontModel.rear_path_distance`).

Which size? :func:`choose_profile` picks one of :data:`VEHICLE_PROFILES` (sedan, SUV, pickup,
van, truck) per track: the ground fronts read off the leading and off the trailing edge differ
by a constant (the true length less the model's) only under a profile of the right height.

Pure numpy on a :class:`~pipeline.calibration.model.Calibration`; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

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
    #: lengths a vehicle of this class has (metres): :func:`choose_profile` takes this
    #: profile only for a track whose two edges put its length in this range
    length_range: tuple[float, float] = (3.5, 5.3)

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
#: a tracked rear this close to the scanline's first point is the strand cut off there
REAR_CLIP_PX = 3.0
_EXTEND_M = 12.0


#: the 28 corner pairs of an 8-corner box, and for each the six other corners
_PAIRS = np.array([(i, j) for i in range(8) for j in range(i + 1, 8)])
_OTHERS = np.array([[k for k in range(8) if k not in p] for p in _PAIRS])


def _hull_spans(
    Q: F64, seg_a: F64, seg_d: F64, seg_s0: F64, seg_len: F64
) -> tuple[F64, F64]:
    """Smallest and largest polyline arclength inside the convex hull of each point set.

    ``Q`` has shape (M, 8, 2): the projected corners of one box at M positions. The hull is
    the intersection of the half-planes through two corners with all others on one side;
    the polyline is clipped against them (Cyrus–Beck), all positions at once. NaN where
    the polyline misses the hull, the hull is degenerate or a corner is not finite.
    """
    A = Q[:, _PAIRS[:, 0]]  # (M, 28, 2)
    E = Q[:, _PAIRS[:, 1]] - A
    nrm = np.stack([-E[..., 1], E[..., 0]], axis=-1)  # a normal of each pair's line
    side = np.einsum("mpk,mpok->mpo", nrm, Q[:, _OTHERS] - A[:, :, None, :])  # (M, 28, 6)
    scale = np.einsum("mpk,mpk->mp", E, E)
    tol = 1e-9 * np.maximum(scale, 1e-12)[..., None]
    inward = np.all(side >= -tol, axis=2)
    outward = np.all(side <= tol, axis=2)
    flat = inward & outward  # every corner on the line: no area on either side
    edge = (inward | outward) & (scale > 1e-18)
    nrm = np.where(outward[..., None] & ~inward[..., None], -nrm, nrm)
    # per position, segment and half-plane: n·(A − Q) + t n·D ≥ 0
    num = np.einsum("mpk,mspk->msp", nrm, seg_a[None, :, None, :] - A[:, None, :, :])
    den = np.einsum("mpk,sk->msp", nrm, seg_d)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = -num / den
    use = edge[:, None, :]
    lo = np.where(use & (den > 0), bound, -np.inf).max(axis=2, initial=0.0)
    hi = np.where(use & (den < 0), bound, np.inf).min(axis=2, initial=1.0)
    lo = np.maximum(lo, 0.0)
    hi = np.minimum(hi, 1.0)
    parallel_out = (use & (den == 0) & (num < 0)).any(axis=2)
    ok = (hi >= lo) & ~parallel_out
    ok &= np.all(np.isfinite(Q), axis=(1, 2))[:, None]
    ok &= ~np.all(flat | ~edge, axis=1)[:, None]  # a hull with no area
    entry = np.where(ok, seg_s0 + lo * seg_len, np.inf).min(axis=1)
    exit_ = np.where(ok, seg_s0 + hi * seg_len, -np.inf).max(axis=1)
    miss = ~ok.any(axis=1)
    entry[miss] = np.nan
    exit_[miss] = np.nan
    return entry, exit_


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
        self.box = box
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
        self.d_trail = np.zeros(0)
        self.s_trail = np.zeros(0)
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
        trail = np.full(len(P), np.nan)
        for b0, b0_top, b1, hw, z0, z1 in box.boxes():
            corners = []
            for back_base, back_top in ((b0, b0_top), (b1, b1)):
                for side in (-hw, hw):
                    for hgt, back in ((z0, back_base), (z1, back_top)):
                        corners.append(P + units_per_m * (-back * T + side * N + hgt * up))
            C = np.stack(corners, axis=1)  # (M, 8, 3)
            uvc = _project_checked(camera, C.reshape(-1, 3)).reshape(len(P), 8, 2)
            b, e = _hull_spans(uvc, seg_a, seg_d, seg_s0, seg_len)
            lead = np.fmax(lead, e)
            trail = np.fmin(trail, b)
        ok = np.isfinite(lead)
        if ok.sum() < 2:
            return
        dq, lead, trail, P = dq[ok], lead[ok], trail[ok], P[ok]
        # the leading edge moves on as the vehicle does: keep it monotone, strictly
        lead = np.maximum.accumulate(lead)
        self.d = dq
        self.s_lead = lead + np.arange(len(lead)) * 1e-9
        self.path = P
        self.valid = True
        # the trailing edge, where the whole vehicle is on the scanline (before that it is
        # the first point; fronts beyond the last point are not modelled)
        trail = np.maximum.accumulate(np.nan_to_num(trail, nan=0.0))
        on = trail > 0.5
        self.d_trail = dq[on]
        self.s_trail = trail[on] + np.arange(int(on.sum())) * 1e-9

    def _edge(self, s_px: npt.ArrayLike) -> F64:
        """The leading image edge for tracked fronts ``s_px`` (``lead_px`` taken off)."""
        return np.asarray(s_px, dtype=np.float64).ravel() - self.lead_px

    def ground_front(self, s_px: npt.ArrayLike) -> F64:
        """Ground front-centre points (CRS units) for leading-edge arclengths ``s_px``.

        Returns
        -------
        ndarray, shape (N, 3)
            NaN rows when the model is not :attr:`valid` or ``s_px`` is NaN. Values beyond
            the modelled range are clamped to its ends.
        """
        s = self._edge(s_px)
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
        s = self._edge(s_px)
        if not self.valid:
            return np.full(s.size, np.nan)
        out = np.interp(s, self.s_lead, self.d) / self.units_per_m
        out[~np.isfinite(s)] = np.nan
        return np.asarray(out, dtype=np.float64)

    def rear_path_distance(self, rear_s_px: npt.ArrayLike) -> F64:
        """Distance in metres along the ground path of the ground front, read off the
        vehicle's *trailing* image edge ``rear_s_px`` (a vehicle of this model's size).

        The engine's rears lie ``lead_px`` behind the trailing edge, as its fronts lie ahead
        of the leading one. NaN where the trailing edge is not modelled: the vehicle not yet
        wholly on the scanline, or its front already beyond the last point.
        """
        r = np.asarray(rear_s_px, dtype=np.float64).ravel()
        s = r + self.lead_px
        out = np.full(s.size, np.nan)
        if not self.valid or self.s_trail.size < 2:
            return out
        # a rear at the first point is the strand cut there, not the vehicle's rear
        ok = np.isfinite(s) & (r >= REAR_CLIP_PX) & (s >= self.s_trail[0]) & (s <= self.s_trail[-1])
        out[ok] = np.interp(s[ok], self.s_trail, self.d_trail) / self.units_per_m
        return out

    def metres_per_px(self, s_px: npt.ArrayLike) -> F64:
        """Metres of road the ground front moves per pixel of leading edge, at ``s_px``.

        Taken over ±1 px, so that the model's steps (a leading edge that holds while the
        ground front moves on) do not show. NaN when the model is not :attr:`valid`.
        """
        s = self._edge(s_px)
        if not self.valid:
            return np.full(s.size, np.nan)
        d = np.interp(s + 1.0, self.s_lead, self.d) - np.interp(s - 1.0, self.s_lead, self.d)
        return np.asarray(np.abs(d) / (2.0 * self.units_per_m), dtype=np.float64)


#: nominal profiles of the common vehicle classes (metres), the sedan first: what
#: :func:`choose_profile` picks among. Heights matter most: the leading edge of a receding
#: vehicle is its roof's front, and the parallax of a roof ``h`` high seen from ``H`` scales
#: its ground distance by ``(H − h₀)/(H − h)`` under a model of height ``h₀``.
VEHICLE_PROFILES: dict[str, VehicleBox] = {
    "sedan": VehicleBox(),
    "suv": VehicleBox(length=4.85, width=1.95, height=1.75, hood_height=1.05,
                      cabin_base_back=1.3, roof_back=1.9, roof_rear=0.3,
                      length_range=(4.2, 5.4)),
    "pickup": VehicleBox(length=5.6, width=2.0, height=1.9, hood_height=1.1,
                         cabin_base_back=1.6, roof_back=2.1, roof_rear=2.4,
                         length_range=(5.0, 6.5)),
    "van": VehicleBox(length=5.4, width=2.0, height=2.3, hood_height=1.1,
                      cabin_base_back=0.8, roof_back=1.3, roof_rear=0.05,
                      length_range=(4.6, 6.6)),
    "truck": VehicleBox(length=9.0, width=2.5, height=3.3, hood_height=2.6,
                        cabin_base_back=2.5, roof_back=2.6, roof_rear=0.0,
                        length_range=(6.5, 14.0)),
}  # fmt: skip


def _robust_slope(x: F64, y: F64, min_dx: float, max_points: int = 300) -> float:
    """Theil–Sen slope of ``y`` over ``x`` (pairs at least ``min_dx`` apart), or NaN."""
    if x.size > max_points:
        k = np.linspace(0, x.size - 1, max_points).round().astype(np.int64)
        x, y = x[k], y[k]
    i, j = np.triu_indices(x.size, 1)
    dx = x[j] - x[i]
    use = np.abs(dx) >= min_dx
    if not use.any():
        return float("nan")
    return float(np.median((y[j] - y[i])[use] / dx[use]))


def choose_profile(
    models: list[FrontModel],
    s_px: npt.ArrayLike,
    rear_s_px: npt.ArrayLike | None,
    measured: npt.ArrayLike | None = None,
    min_samples: int = 30,
    min_range_m: float = 8.0,
) -> int:
    """Which of ``models`` (one scanline, one vehicle profile each) fits a track best.

    A rigid vehicle keeps its length: the ground front read off the leading edge and the one
    read off the trailing edge (each under the model's profile) differ by a constant. Under a
    profile of the wrong height that difference drifts in proportion to the distance driven
    (the parallax scales one edge's ground distance and not the other's). The profile whose
    drift (a Theil–Sen slope over the measured samples with both edges) is smallest wins,
    among those whose implied length (the model's plus the median difference) lies in the
    profile's :attr:`VehicleBox.length_range`; the first is always a candidate.

    Returns 0 (the first, nominal model) when the track has fewer than ``min_samples`` such
    samples or drives less than ``min_range_m`` over them.
    """
    s = np.asarray(s_px, dtype=np.float64).ravel()
    if rear_s_px is None or not models or not models[0].valid:
        return 0
    r = np.asarray(rear_s_px, dtype=np.float64).ravel()
    meas = np.ones(s.size, bool) if measured is None else np.asarray(measured, bool).ravel()
    best, best_slope = 0, np.inf
    for k, m in enumerate(models):
        if not m.valid:
            continue
        F = m.path_distance(s)
        R = m.rear_path_distance(r)
        ok = meas & np.isfinite(F) & np.isfinite(R)
        if ok.sum() < min_samples or np.ptp(F[ok]) < min_range_m:
            return 0
        gap = F[ok] - R[ok]  # the true length less the model's, if the heights are right
        length = m.box.length + float(np.median(gap))
        lo, hi = m.box.length_range
        slope = abs(_robust_slope(F[ok], gap, min_dx=2.0))
        if k > 0 and not lo <= length <= hi:
            continue
        if slope < best_slope:
            best, best_slope = k, slope
    return best


__all__ = ["VEHICLE_PROFILES", "FrontModel", "VehicleBox", "choose_profile"]
