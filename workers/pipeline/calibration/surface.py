"""Ground surfaces and ray–surface intersection (pixel → world).

Three surfaces share one interface (:class:`Surface`):

* :class:`PlaneSurface` – a plane ``n·X = d`` (default horizontal, ``z = z0``), solved exactly;
* :class:`DemSurface` – a regular grid DEM in CRS units with bilinear heights;
* :class:`TinSurface` – a Delaunay TIN over ground points (linear on each triangle).

Height-field surfaces are intersected by marching along the ray inside the slab
``zmin ≤ z ≤ zmax`` with a step of half a cell and refining the first sign change of
``ray_z − ground_z`` by the secant/bisection method, which is exact to < 1 mm for
bilinear cells. All coordinates are world (CRS) units.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import Delaunay, QhullError

from pipeline.calibration.errors import CalibrationError, PointCloudError

FloatArray = NDArray[np.float64]


@runtime_checkable
class Surface(Protocol):
    """Something a camera ray can hit."""

    def intersect(self, origin: ArrayLike, directions: ArrayLike) -> FloatArray:
        """Return the first intersection of each ray with the surface ((N, 3), NaN for misses)."""
        ...

    def to_json(self) -> dict[str, Any]:
        """Return the JSON ``ground`` block describing the surface."""
        ...


def _rays(origin: ArrayLike, directions: ArrayLike) -> tuple[FloatArray, FloatArray]:
    d = np.asarray(directions, dtype=float).reshape(-1, 3)
    o = np.asarray(origin, dtype=float)
    if o.size == 3:
        o = np.broadcast_to(o.reshape(1, 3), d.shape)
    else:
        o = o.reshape(-1, 3)
        if o.shape != d.shape:
            raise CalibrationError(f"ray origins {o.shape} and directions {d.shape} differ")
    return np.array(o, dtype=float), d


@dataclass(frozen=True)
class PlaneSurface:
    """The plane ``normal · X = offset`` (world units).

    Attributes
    ----------
    normal : ndarray, shape (3,)
        Unit normal (pointing up for a ground plane).
    offset : float
        Signed distance of the plane from the world origin along ``normal``.
    """

    normal: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    offset: float = 0.0

    @classmethod
    def horizontal(cls, z0: float) -> PlaneSurface:
        """Horizontal plane ``z = z0``."""
        return cls(np.array([0.0, 0.0, 1.0]), float(z0))

    def intersect(self, origin: ArrayLike, directions: ArrayLike) -> FloatArray:
        """Intersect rays with the plane (only forward hits, ``s > 0``).

        Parameters
        ----------
        origin : array_like, shape (3,) or (N, 3)
            Ray origins.
        directions : array_like, shape (N, 3)
            Ray directions (need not be unit).

        Returns
        -------
        ndarray, shape (N, 3)
            Hit points, NaN where the ray is parallel to or points away from the plane.
        """
        o, d = _rays(origin, directions)
        n = np.asarray(self.normal, dtype=float)
        denom = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (self.offset - o @ n) / denom
        ok = np.isfinite(s) & (s > 0) & (np.abs(denom) > 1e-12)
        out = np.full(d.shape, np.nan)
        out[ok] = o[ok] + s[ok, None] * d[ok]
        return out

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Plane height ``z(x, y)`` (NaN for vertical planes)."""
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        n = self.normal
        if abs(n[2]) < 1e-12:
            return np.full(np.broadcast(xa, ya).shape, np.nan)
        return np.asarray((self.offset - n[0] * xa - n[1] * ya) / n[2], dtype=float)

    def to_json(self) -> dict[str, Any]:
        """Return ``{"type": "plane", "z": z0}`` or the general normal/offset form."""
        n = np.asarray(self.normal, dtype=float)
        if abs(n[0]) < 1e-15 and abs(n[1]) < 1e-15 and n[2] > 0:
            return {"type": "plane", "z": float(self.offset / n[2])}
        return {"type": "plane", "normal": n.tolist(), "offset": float(self.offset)}


class _HeightField:
    """Shared marching intersection for surfaces defined as ``z = h(x, y)``."""

    bounds: tuple[float, float, float, float, float, float]  # xmin, xmax, ymin, ymax, zmin, zmax
    step: float

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def intersect(self, origin: ArrayLike, directions: ArrayLike) -> FloatArray:
        """First intersection of each ray with the height field.

        Parameters
        ----------
        origin : array_like, shape (3,) or (N, 3)
            Ray origins (world units).
        directions : array_like, shape (N, 3)
            Ray directions.

        Returns
        -------
        ndarray, shape (N, 3)
            Hit points; NaN where the ray leaves the surface's extent without hitting it.
        """
        o, d = _rays(origin, directions)
        n = len(d)
        out = np.full((n, 3), np.nan)
        if n == 0:
            return out
        norm = np.linalg.norm(d, axis=1)
        good = norm > 0
        d = np.where(good[:, None], d / np.where(good, norm, 1.0)[:, None], 0.0)
        xmin, xmax, ymin, ymax, zmin, zmax = self.bounds
        pad = 1e-6 * max(1.0, abs(zmax - zmin))
        lo = np.array([xmin, ymin, zmin - pad])
        hi = np.array([xmax, ymax, zmax + pad])
        # slab test: parametric interval inside the bounding box
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - o) / d
            t2 = (hi - o) / d
        tmin = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
        tmax = np.where(np.isnan(t2), np.inf, np.maximum(t1, t2))
        # axis with d == 0: inside slab → (-inf, inf), outside → empty
        for k in range(3):
            flat = np.abs(d[:, k]) < 1e-15
            inside = (o[:, k] >= lo[k]) & (o[:, k] <= hi[k])
            tmin[flat, k] = np.where(inside[flat], -np.inf, np.inf)
            tmax[flat, k] = np.where(inside[flat], np.inf, -np.inf)
        s0 = np.maximum(tmin.max(axis=1), 0.0)
        s1 = tmax.min(axis=1)
        todo = np.flatnonzero(good & (s1 > s0) & np.all(np.isfinite(o), axis=1))
        if todo.size == 0:
            return out
        step = self.step
        for chunk in np.array_split(todo, max(1, todo.size // 2048)):
            self._march(o[chunk], d[chunk], s0[chunk], s1[chunk], step, out, chunk)
        return out

    def _f(self, o: FloatArray, d: FloatArray, s: FloatArray) -> FloatArray:
        p = o + s[:, None] * d
        return p[:, 2] - self.height(p[:, 0], p[:, 1])

    def _march(
        self, o: FloatArray, d: FloatArray, s0: FloatArray, s1: FloatArray, step: float,
        out: FloatArray, idx: NDArray[np.intp],
    ) -> None:
        m = len(o)
        nsteps = np.ceil((s1 - s0) / step).astype(int) + 1
        max_steps = int(nsteps.max())
        prev_s = s0.copy()
        prev_f = self._f(o, d, prev_s)
        found = np.zeros(m, dtype=bool)
        a = np.zeros(m)
        b = np.zeros(m)
        fa = np.zeros(m)
        fb = np.zeros(m)
        active = np.ones(m, dtype=bool)
        for k in range(1, max_steps + 1):
            act = np.flatnonzero(active)
            if act.size == 0:
                break
            s = np.minimum(s0[act] + k * step, s1[act])
            f = self._f(o[act], d[act], s)
            pf = prev_f[act]
            # first sign change from above (f > 0) to below/at ground (f <= 0)
            hit = np.isfinite(pf) & np.isfinite(f) & (pf > 0) & (f <= 0)
            # a start point already below the ground (e.g. camera under a DEM hole) is a miss
            h = act[hit]
            found[h] = True
            a[h], b[h], fa[h], fb[h] = prev_s[h], s[hit], pf[hit], f[hit]
            done = hit | (s >= s1[act])
            active[act[done]] = False
            keep = ~done
            prev_s[act[keep]] = s[keep]
            prev_f[act[keep]] = f[keep]
        h = np.flatnonzero(found)
        if h.size == 0:
            return
        aa, bb, faa, fbb = a[h], b[h], fa[h], fb[h]
        oh, dh = o[h], d[h]
        for _ in range(40):
            with np.errstate(divide="ignore", invalid="ignore"):
                sm = aa - faa * (bb - aa) / (fbb - faa)
            bad = ~np.isfinite(sm) | (sm <= aa) | (sm >= bb)
            sm = np.where(bad, 0.5 * (aa + bb), sm)
            fm = self._f(oh, dh, sm)
            fm = np.where(np.isfinite(fm), fm, 0.0)
            up = fm > 0
            aa = np.where(up, sm, aa)
            faa = np.where(up, fm, faa)
            bb = np.where(up, bb, sm)
            fbb = np.where(up, fbb, fm)
            if np.all(np.abs(fm) < 1e-7) or np.all(bb - aa < 1e-7):
                break
        s_hit = np.where(np.abs(faa) < np.abs(fbb), aa, bb)
        p = oh + s_hit[:, None] * dh
        out[idx[h]] = p


class DemSurface(_HeightField):
    """Regular-grid DEM, bilinear between cell centres.

    Parameters
    ----------
    x0, y0 : float
        World coordinates of the centre of cell ``z[0, 0]``.
    dx, dy : float
        Cell size along x (columns) and y (rows); ``dy`` may be negative for north-up rasters.
    z : array_like, shape (ny, nx)
        Heights; NaN marks holes.
    """

    def __init__(self, x0: float, y0: float, dx: float, dy: float, z: ArrayLike) -> None:
        zz = np.asarray(z, dtype=float)
        if zz.ndim != 2 or zz.shape[0] < 2 or zz.shape[1] < 2:
            raise CalibrationError(f"DEM needs a 2-D grid of at least 2x2 cells, got {zz.shape}")
        if dx == 0 or dy == 0:
            raise CalibrationError("DEM cell size must be non-zero")
        if not np.any(np.isfinite(zz)):
            raise CalibrationError("DEM has no finite heights")
        self.x0, self.y0, self.dx, self.dy = float(x0), float(y0), float(dx), float(dy)
        self.z = zz
        ny, nx = zz.shape
        xs = (self.x0, self.x0 + (nx - 1) * self.dx)
        ys = (self.y0, self.y0 + (ny - 1) * self.dy)
        self.bounds = (min(xs), max(xs), min(ys), max(ys),
                       float(np.nanmin(zz)), float(np.nanmax(zz)))
        self.step = 0.5 * min(abs(self.dx), abs(self.dy))

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Bilinear height at ``(x, y)``; NaN outside the grid or next to holes."""
        xa = np.asarray(x, dtype=float)
        ya = np.asarray(y, dtype=float)
        ny, nx = self.z.shape
        cx = (xa - self.x0) / self.dx
        cy = (ya - self.y0) / self.dy
        inside = (cx >= 0) & (cx <= nx - 1) & (cy >= 0) & (cy <= ny - 1)
        cxc = np.clip(np.nan_to_num(cx), 0, nx - 1 - 1e-9)
        cyc = np.clip(np.nan_to_num(cy), 0, ny - 1 - 1e-9)
        i = np.floor(cyc).astype(int)
        j = np.floor(cxc).astype(int)
        fy = cyc - i
        fx = cxc - j
        z = self.z
        h = (z[i, j] * (1 - fx) * (1 - fy) + z[i, j + 1] * fx * (1 - fy)
             + z[i + 1, j] * (1 - fx) * fy + z[i + 1, j + 1] * fx * fy)
        return np.where(inside, h, np.nan)

    def to_json(self) -> dict[str, Any]:
        """Return the ``{"type": "dem", ...}`` block (NaN holes as ``null``)."""
        zl = [[None if not np.isfinite(v) else float(v) for v in row] for row in self.z]
        return {"type": "dem", "x0": self.x0, "y0": self.y0, "dx": self.dx, "dy": self.dy,
                "z": zl}


class TinSurface(_HeightField):
    """Triangulated irregular network over ground points (Delaunay in x, y).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Ground points in world units (N ≥ 3, not all collinear).
    """

    def __init__(self, points: ArrayLike) -> None:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) < 3:
            raise PointCloudError(f"a TIN needs at least 3 ground points, got {len(p)}")
        self.points = p
        self._shift = p[:, :2].mean(axis=0)
        try:
            tri = Delaunay(p[:, :2] - self._shift)
        except QhullError as exc:
            raise PointCloudError(f"cannot triangulate ground points (collinear?): {exc}") from exc
        self._interp = LinearNDInterpolator(tri, p[:, 2], fill_value=np.nan)
        edges = np.concatenate([
            np.linalg.norm(p[tri.simplices[:, a], :2] - p[tri.simplices[:, b], :2], axis=1)
            for a, b in ((0, 1), (1, 2), (2, 0))
        ])
        self.bounds = (float(p[:, 0].min()), float(p[:, 0].max()), float(p[:, 1].min()),
                       float(p[:, 1].max()), float(p[:, 2].min()), float(p[:, 2].max()))
        self.step = max(0.5 * float(np.median(edges)), 1e-3)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Linear (per-triangle) height; NaN outside the convex hull."""
        xa = np.asarray(x, dtype=float)
        ya = np.asarray(y, dtype=float)
        q = np.column_stack([xa.ravel() - self._shift[0], ya.ravel() - self._shift[1]])
        return np.asarray(self._interp(q), dtype=float).reshape(xa.shape)

    def to_json(self) -> dict[str, Any]:
        """Return ``{"type": "tin", "points": [[x, y, z], ...]}``."""
        return {"type": "tin", "points": self.points.tolist()}


def surface_from_json(spec: Mapping[str, Any] | None, default_z: float = 0.0) -> Surface:
    """Build a surface from a CALIB.json ``ground`` block.

    Parameters
    ----------
    spec : mapping or None
        ``{"type": "plane", "z": z0}``, ``{"type": "plane", "normal": [...], "offset": d}``,
        ``{"type": "dem", "x0", "y0", "dx", "dy", "z": [[...]]}`` or
        ``{"type": "tin", "points": [[x, y, z], ...]}``. ``None`` means the plane ``z = default_z``.
    default_z : float
        Height of the default plane (the calibration origin's z).

    Returns
    -------
    Surface

    Raises
    ------
    CalibrationError
        Unknown type or malformed block.
    """
    if spec is None:
        return PlaneSurface.horizontal(default_z)
    kind = str(spec.get("type", "plane")).lower()
    try:
        if kind == "plane":
            if "normal" in spec:
                n = np.asarray(spec["normal"], dtype=float).ravel()
                nn = float(np.linalg.norm(n))
                if n.size != 3 or nn == 0:
                    raise CalibrationError("plane normal must be a non-zero 3-vector")
                return PlaneSurface(n / nn, float(spec.get("offset", 0.0)) / nn)
            z = spec.get("z")
            return PlaneSurface.horizontal(default_z if z is None else float(z))
        if kind == "dem":
            z_grid = np.array([[np.nan if v is None else v for v in row] for row in spec["z"]],
                              dtype=float)
            return DemSurface(float(spec["x0"]), float(spec["y0"]), float(spec["dx"]),
                              float(spec["dy"]), z_grid)
        if kind == "tin":
            return TinSurface(np.asarray(spec["points"], dtype=float))
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, CalibrationError):
            raise
        raise CalibrationError(f"malformed ground block of type {kind!r}: {exc}") from exc
    raise CalibrationError(f"unknown ground type {kind!r}; use plane, dem or tin")


__all__ = ["DemSurface", "PlaneSurface", "Surface", "TinSurface", "surface_from_json"]
