"""LiDAR base map: parse point clouds (bytes/arrays), clean them, build ground surfaces.

Parsing works on bytes already read by the caller (``jobs.pointcloud_io`` reads files):
LAS/LAZ through laspy (with the lazrs backend), PLY (ASCII and binary) and PCD
(ASCII and binary). Then: crop to a region, drop noise and non-ground classes (or
extract the ground when the cloud is unclassified), build a grid DEM or a TIN for
pixel → world ray intersection, and pick the cloud point nearest to a pixel's ray.
"""

from __future__ import annotations

import io
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from pipeline.calibration.errors import PointCloudError
from pipeline.calibration.surface import DemSurface, TinSurface

FloatArray = NDArray[np.float64]

#: ASPRS LAS classes: 2 ground, 7 low noise, 9 water, 11 road surface (LAS 1.4), 18 high noise.
LAS_GROUND_CLASSES = (2, 11)
LAS_NOISE_CLASSES = (7, 18)


@dataclass(frozen=True)
class PointCloud:
    """An (N, 3) point cloud with optional per-point attributes.

    Attributes
    ----------
    xyz : ndarray, shape (N, 3)
        Coordinates (CRS units, float64).
    classification : ndarray of uint8, shape (N,), or None
        ASPRS classes when the format carries them.
    intensity : ndarray, shape (N,), or None
    rgb : ndarray, shape (N, 3), or None
    crs : str or None
        ``"EPSG:n"`` when identifiable, else WKT, else None.
    """

    xyz: FloatArray
    classification: NDArray[np.uint8] | None = None
    intensity: NDArray[Any] | None = None
    rgb: NDArray[Any] | None = None
    crs: str | None = None

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    def subset(self, mask: NDArray[np.bool_] | NDArray[np.intp]) -> PointCloud:
        """Points selected by a boolean mask or index array."""
        return PointCloud(
            xyz=self.xyz[mask],
            classification=None if self.classification is None else self.classification[mask],
            intensity=None if self.intensity is None else self.intensity[mask],
            rgb=None if self.rgb is None else self.rgb[mask],
            crs=self.crs,
        )

    def with_crs(self, crs: str | None) -> PointCloud:
        """Same points with ``crs`` set (e.g. a CRS the file did not store)."""
        return replace(self, crs=crs)


def _crs_string(crs_obj: Any) -> str | None:
    if crs_obj is None:
        return None
    try:
        epsg = crs_obj.to_epsg()
    except Exception:  # pyproj raises various errors for odd WKT
        epsg = None
    if epsg:
        return f"EPSG:{epsg}"
    try:
        wkt = crs_obj.to_wkt()
    except Exception:
        return None
    return str(wkt) if wkt else None


# --------------------------------------------------------------------------- parsers
def parse_las_bytes(data: bytes) -> PointCloud:
    """Parse LAS or LAZ content.

    Parameters
    ----------
    data : bytes
        The file content.

    Returns
    -------
    PointCloud
        With the CRS from the file's WKT/GeoTIFF VLRs when present and parseable.

    Raises
    ------
    PointCloudError
        Corrupt data or no LAZ backend.
    """
    import laspy

    try:
        las = laspy.read(io.BytesIO(data))
    except Exception as exc:
        raise PointCloudError(f"cannot read LAS/LAZ data: {exc}") from exc
    xyz = np.column_stack([np.asarray(las.x, dtype=float), np.asarray(las.y, dtype=float),
                           np.asarray(las.z, dtype=float)])
    dims = set(las.point_format.dimension_names)
    cls = np.asarray(las.classification, dtype=np.uint8) if "classification" in dims else None
    inten = np.asarray(las.intensity) if "intensity" in dims else None
    rgb = (np.column_stack([np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)])
           if {"red", "green", "blue"} <= dims else None)
    try:
        crs = _crs_string(las.header.parse_crs())
    except Exception:  # empty/invalid WKT VLR (e.g. warsaw_small) → unknown CRS
        crs = None
    return PointCloud(xyz=xyz, classification=cls, intensity=inten, rgb=rgb, crs=crs)


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def parse_ply_bytes(data: bytes) -> PointCloud:
    """Parse a PLY point cloud (ASCII, binary little- or big-endian).

    Only the ``vertex`` element is read (``x, y, z`` and, when present, ``classification``,
    ``intensity``/``scalar_intensity``, ``red, green, blue``). Other elements must come after it.

    Parameters
    ----------
    data : bytes
        File content.

    Returns
    -------
    PointCloud
    """
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise PointCloudError("not a PLY file (missing 'ply' magic or 'end_header')")
    header = data[:end].decode("ascii", errors="replace").splitlines()
    body_start = end + len(b"end_header")
    if data[body_start:body_start + 2] == b"\r\n":
        body_start += 2
    elif data[body_start:body_start + 1] == b"\n":
        body_start += 1
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    for line in header[1:]:
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property":
            if not elements:
                raise PointCloudError("PLY property before any element")
            if parts[1] == "list":
                raise PointCloudError("PLY list properties in the vertex element are not supported")
            if parts[1] not in _PLY_TYPES:
                raise PointCloudError(f"unknown PLY property type {parts[1]!r}")
            elements[-1][2].append((parts[2], _PLY_TYPES[parts[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise PointCloudError(f"unsupported PLY format {fmt!r}")
    if not elements or elements[0][0] != "vertex":
        raise PointCloudError("PLY file must start with a 'vertex' element")
    _, n, props = elements[0]
    names = [p[0] for p in props]
    if not {"x", "y", "z"} <= set(names):
        raise PointCloudError("PLY vertex element lacks x, y, z")
    if fmt == "ascii":
        text = data[body_start:].decode("ascii", errors="replace").split("\n")[:n]
        try:
            arr = np.loadtxt(text, ndmin=2)
        except ValueError as exc:
            raise PointCloudError(f"bad PLY ASCII body: {exc}") from exc
        if arr.shape[0] < n:
            raise PointCloudError(f"PLY declares {n} vertices but holds {arr.shape[0]}")
        cols = {nm: arr[:, i] for i, nm in enumerate(names)}
    else:
        endian = "<" if fmt == "binary_little_endian" else ">"
        dt = np.dtype([(nm, endian + t) for nm, t in props])
        need = dt.itemsize * n
        if len(data) - body_start < need:
            raise PointCloudError(f"PLY body truncated: need {need} bytes")
        rec = np.frombuffer(data, dtype=dt, count=n, offset=body_start)
        cols = {nm: rec[nm] for nm in names}
    xyz = np.column_stack([cols["x"], cols["y"], cols["z"]]).astype(float)
    cls = cols.get("classification")
    inten = cols.get("intensity", cols.get("scalar_intensity"))
    rgb = (np.column_stack([cols["red"], cols["green"], cols["blue"]])
           if all(k in cols for k in ("red", "green", "blue")) else None)
    return PointCloud(xyz=xyz, classification=None if cls is None else cls.astype(np.uint8),
                      intensity=None if inten is None else np.asarray(inten), rgb=rgb)


def parse_pcd_bytes(data: bytes) -> PointCloud:
    """Parse a PCL PCD v0.7 file (``DATA ascii`` or ``binary``).

    Parameters
    ----------
    data : bytes
        File content.

    Returns
    -------
    PointCloud
        PCD stores no CRS; set one with :meth:`PointCloud.with_crs`.
    """
    meta: dict[str, list[str]] = {}
    pos = 0
    while True:
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise PointCloudError("PCD header has no DATA line")
        line = data[pos:nl].decode("ascii", errors="replace").strip()
        pos = nl + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        meta[key.upper()] = vals
        if key.upper() == "DATA":
            break
    try:
        fields = meta["FIELDS"]
        sizes = [int(s) for s in meta["SIZE"]]
        types = meta["TYPE"]
        counts = [int(c) for c in meta.get("COUNT", ["1"] * len(fields))]
        n = int(meta["POINTS"][0]) if "POINTS" in meta else (
            int(meta["WIDTH"][0]) * int(meta["HEIGHT"][0]))
    except (KeyError, ValueError, IndexError) as exc:
        raise PointCloudError(f"bad PCD header: {exc}") from exc
    mode = meta["DATA"][0].lower()
    lower = [f.lower() for f in fields]
    if not {"x", "y", "z"} <= set(lower):
        raise PointCloudError("PCD has no x, y, z fields")
    kind = {"F": "f", "I": "i", "U": "u"}
    dt_fields = []
    for name, s, t, c in zip(lower, sizes, types, counts, strict=True):
        base = f"<{kind[t.upper()]}{s}"
        dt_fields.append((name, base) if c == 1 else (name, base, (c,)))
    dt = np.dtype(dt_fields)
    cols: dict[str, NDArray[Any]]
    if mode == "ascii":
        text = data[pos:].decode("ascii", errors="replace").split("\n")
        rows = [r for r in text if r.strip()][:n]
        arr = np.loadtxt(rows, ndmin=2)
        cols = {}
        k = 0
        for name, c in zip(lower, counts, strict=True):
            cols[name] = arr[:, k] if c == 1 else arr[:, k:k + c]
            k += c
    elif mode == "binary":
        if len(data) - pos < dt.itemsize * n:
            raise PointCloudError("PCD binary body truncated")
        rec = np.frombuffer(data, dtype=dt, count=n, offset=pos)
        cols = {name: rec[name] for name in lower}
    else:
        raise PointCloudError(f"PCD DATA {mode!r} is not supported (use ascii or binary)")
    xyz = np.column_stack([cols["x"], cols["y"], cols["z"]]).astype(float)
    cls = cols.get("classification", cols.get("label"))
    inten = cols.get("intensity")
    rgb = None
    if all(k in cols for k in ("red", "green", "blue")):
        rgb = np.column_stack([cols["red"], cols["green"], cols["blue"]])
    return PointCloud(xyz=xyz, classification=None if cls is None else np.asarray(cls).astype(np.uint8),
                      intensity=inten, rgb=rgb)


def parse_point_cloud(data: bytes, fmt: str) -> PointCloud:
    """Dispatch on format name: ``las``, ``laz``, ``ply``, ``pcd``, ``bin`` (float32 x,y,z,…).

    Parameters
    ----------
    data : bytes
        File content.
    fmt : str
        Format (file suffix without dot, case-insensitive).

    Returns
    -------
    PointCloud
    """
    f = fmt.lower().lstrip(".")
    if f in ("las", "laz"):
        return parse_las_bytes(data)
    if f == "ply":
        return parse_ply_bytes(data)
    if f == "pcd":
        return parse_pcd_bytes(data)
    raise PointCloudError(f"unsupported point cloud format {fmt!r}; use LAS, LAZ, PLY or PCD")


def parse_float32_bin(data: bytes, n_fields: int) -> PointCloud:
    """Parse a raw little-endian float32 point file (KITTI ``.bin``: 4 fields, nuScenes: 5).

    Parameters
    ----------
    data : bytes
        Content.
    n_fields : int
        Floats per point; the first three are x, y, z, the fourth (if any) intensity.

    Returns
    -------
    PointCloud
    """
    arr = np.frombuffer(data, dtype="<f4")
    if arr.size % n_fields:
        raise PointCloudError(f"{arr.size} floats is not a multiple of {n_fields}")
    arr = arr.reshape(-1, n_fields)
    return PointCloud(xyz=arr[:, :3].astype(float),
                      intensity=arr[:, 3].copy() if n_fields > 3 else None)


# --------------------------------------------------------------------------- cleaning
def crop(cloud: PointCloud, bbox: Sequence[float] | None = None, polygon: Any = None) -> PointCloud:
    """Keep points inside an xy bounding box and/or a polygon.

    Parameters
    ----------
    cloud : PointCloud
    bbox : sequence of float, optional
        ``(xmin, ymin, xmax, ymax)`` or ``(xmin, ymin, zmin, xmax, ymax, zmax)``.
    polygon : shapely Polygon or (M, 2) array_like, optional
        Region in the cloud's xy coordinates.

    Returns
    -------
    PointCloud
    """
    keep = np.ones(len(cloud), dtype=bool)
    x, y, z = cloud.xyz.T
    if bbox is not None:
        b = [float(v) for v in bbox]
        if len(b) == 4:
            keep &= (x >= b[0]) & (y >= b[1]) & (x <= b[2]) & (y <= b[3])
        elif len(b) == 6:
            keep &= ((x >= b[0]) & (y >= b[1]) & (z >= b[2]) & (x <= b[3]) & (y <= b[4])
                     & (z <= b[5]))
        else:
            raise PointCloudError("bbox must have 4 or 6 numbers")
    if polygon is not None:
        import shapely

        poly = polygon if hasattr(polygon, "geom_type") else shapely.Polygon(
            np.asarray(polygon, dtype=float))
        inside = shapely.contains_xy(poly, x, y)
        keep &= np.asarray(inside, dtype=bool)
    return cloud.subset(keep)


def remove_outliers(cloud: PointCloud, k: int = 8, std_ratio: float = 3.0) -> PointCloud:
    """Statistical outlier removal on the mean distance to the ``k`` nearest neighbours.

    Parameters
    ----------
    cloud : PointCloud
    k : int, default 8
    std_ratio : float, default 3.0
        Points whose mean neighbour distance exceeds ``mean + std_ratio·std`` are dropped.

    Returns
    -------
    PointCloud
    """
    if len(cloud) <= k + 1:
        return cloud
    tree = cKDTree(cloud.xyz)
    d, _ = tree.query(cloud.xyz, k=k + 1)
    md = d[:, 1:].mean(axis=1)
    thr = md.mean() + std_ratio * md.std()
    return cloud.subset(md <= thr)


def ground_points(
    cloud: PointCloud,
    *,
    ground_classes: Iterable[int] = LAS_GROUND_CLASSES,
    noise_classes: Iterable[int] = LAS_NOISE_CLASSES,
    cell: float | None = None,
    tolerance: float | None = None,
) -> PointCloud:
    """Drop noise and non-ground points.

    When the cloud has ground-classified points, those are kept (noise classes dropped).
    Otherwise the ground is extracted: lowest point per ``cell``, a robust local surface
    through them (median filter of the cell minima), and every point within ``tolerance``
    of it.

    Parameters
    ----------
    cloud : PointCloud
    ground_classes, noise_classes : iterable of int
        ASPRS class codes.
    cell : float, optional
        Grid cell for unclassified clouds (default: 2 % of the extent, ≥ 4·point spacing).
    tolerance : float, optional
        Height tolerance above the local ground (default 0.3 m-equivalent: 1 % of the extent,
        clipped to [0.1, 1.0] CRS units).

    Returns
    -------
    PointCloud

    Raises
    ------
    PointCloudError
        Empty result.
    """
    if len(cloud) == 0:
        raise PointCloudError("the point cloud is empty")
    noise = {int(c) for c in noise_classes}
    gcls = {int(c) for c in ground_classes}
    if cloud.classification is not None:
        c = cloud.classification
        not_noise = ~np.isin(c, list(noise))
        is_ground = np.isin(c, list(gcls))
        if np.any(is_ground):
            return cloud.subset(is_ground & not_noise)
        cloud = cloud.subset(not_noise)
    g = _extract_ground(cloud.xyz, cell, tolerance)
    out = cloud.subset(g)
    if len(out) == 0:
        raise PointCloudError("no ground points found in the cloud")
    return out


def _extract_ground(xyz: FloatArray, cell: float | None, tol: float | None) -> NDArray[np.bool_]:
    from scipy.ndimage import median_filter

    x, y, z = xyz.T
    ext = float(max(np.ptp(x), np.ptp(y), 1e-6))
    if cell is None:
        spacing = ext / max(1.0, np.sqrt(len(xyz)))
        cell = max(0.02 * ext, 4 * spacing)
    if tol is None:
        tol = float(np.clip(0.01 * ext, 0.1, 1.0))
    ix = np.floor((x - x.min()) / cell).astype(int)
    iy = np.floor((y - y.min()) / cell).astype(int)
    nx, ny = ix.max() + 1, iy.max() + 1
    zmin = np.full((ny, nx), np.inf)
    np.minimum.at(zmin, (iy, ix), z)
    empty = ~np.isfinite(zmin)
    if np.any(empty):
        idx = distance_transform_edt(empty, return_distances=False, return_indices=True)
        zmin = zmin[idx[0], idx[1]]
    smooth = median_filter(zmin, size=3, mode="nearest")
    surface = np.minimum(zmin, smooth + tol)  # drop isolated high minima (roofs, cars)
    return np.asarray(z <= surface[iy, ix] + tol, dtype=bool)


# --------------------------------------------------------------------------- surfaces
def build_dem(
    points: ArrayLike, cell: float, *, max_fill_cells: int = 3, stat: str = "mean"
) -> DemSurface:
    """Grid DEM from ground points (cell mean or median), small holes filled.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Ground points.
    cell : float
        Cell size in CRS units.
    max_fill_cells : int, default 3
        Empty cells within this many cells of data take the nearest cell's height;
        farther ones stay NaN (holes).
    stat : {"mean", "median", "min"}
        Per-cell statistic.

    Returns
    -------
    DemSurface
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) < 3:
        raise PointCloudError(f"a DEM needs at least 3 ground points, got {len(p)}")
    if not cell > 0:
        raise PointCloudError("DEM cell size must be positive")
    x0, y0 = p[:, 0].min(), p[:, 1].min()
    ix = np.round((p[:, 0] - x0) / cell).astype(int)
    iy = np.round((p[:, 1] - y0) / cell).astype(int)
    nx, ny = max(ix.max() + 1, 2), max(iy.max() + 1, 2)
    if nx * ny > 25_000_000:
        raise PointCloudError(f"DEM of {nx}x{ny} cells is too large; crop or use a larger cell")
    flat = iy * nx + ix
    if stat == "min":
        z = np.full(nx * ny, np.inf)
        np.minimum.at(z, flat, p[:, 2])
        z[~np.isfinite(z)] = np.nan
    elif stat == "median":
        z = np.full(nx * ny, np.nan)
        order = np.argsort(flat, kind="stable")
        fs = flat[order]
        zs = p[order, 2]
        bounds = np.flatnonzero(np.diff(fs)) + 1
        for seg_f, seg_z in zip(np.split(fs, bounds), np.split(zs, bounds), strict=True):
            z[seg_f[0]] = np.median(seg_z)
    elif stat == "mean":
        s = np.bincount(flat, weights=p[:, 2], minlength=nx * ny)
        c = np.bincount(flat, minlength=nx * ny)
        with np.errstate(invalid="ignore", divide="ignore"):
            z = s / c
        z[c == 0] = np.nan
    else:
        raise PointCloudError(f"unknown DEM statistic {stat!r}")
    grid = z.reshape(ny, nx)
    holes = ~np.isfinite(grid)
    if np.any(holes) and max_fill_cells > 0:
        dist, idx = distance_transform_edt(holes, return_distances=True, return_indices=True)
        fill = holes & (dist <= max_fill_cells)
        grid[fill] = grid[idx[0][fill], idx[1][fill]]
    return DemSurface(float(x0), float(y0), float(cell), float(cell), grid)


def build_tin(points: ArrayLike, *, max_points: int = 200_000, thin_cell: float | None = None) -> TinSurface:
    """TIN from ground points, thinned to one point per ``thin_cell`` if there are many.

    Parameters
    ----------
    points : array_like, shape (N, 3)
    max_points : int, default 200000
        Thin (lowest point per cell) when exceeded.
    thin_cell : float, optional
        Thinning cell; default chosen so about ``max_points`` remain.

    Returns
    -------
    TinSurface
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) > max_points or thin_cell is not None:
        if thin_cell is None:
            area = float(np.ptp(p[:, 0]) * np.ptp(p[:, 1])) or 1.0
            thin_cell = float(np.sqrt(area / max_points))
        key = np.floor(p[:, :2] / thin_cell).astype(np.int64)
        order = np.lexsort((p[:, 2], key[:, 1], key[:, 0]))
        ks = key[order]
        first = np.ones(len(ks), dtype=bool)
        first[1:] = np.any(ks[1:] != ks[:-1], axis=1)
        p = p[order[first]]
    return TinSurface(p)


def nearest_point_to_ray(
    points: ArrayLike, origin: ArrayLike, direction: ArrayLike, *, max_angle_deg: float = 0.5,
) -> tuple[int, float, float]:
    """Cloud point closest (in angle) to a camera ray, for picking GCPs on the cloud.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Cloud points (same frame as ``origin``).
    origin : array_like, shape (3,)
        Camera centre.
    direction : array_like, shape (3,)
        Ray direction.
    max_angle_deg : float, default 0.5
        Points farther than this angle from the ray are not candidates.

    Returns
    -------
    index : int
        Index of the chosen point, or -1 when none is within ``max_angle_deg``.
    distance : float
        Perpendicular distance from the ray (CRS units).
    depth : float
        Distance along the ray.

    Notes
    -----
    Among the points within the angular tolerance, only the front-most surface is considered
    (depth within 5 % + 0.5 units of the nearest candidate, so points behind an occluder are
    ignored); of those, the one with the smallest angle to the ray wins.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    o = np.asarray(origin, dtype=float).ravel()
    d = np.asarray(direction, dtype=float).ravel()
    d = d / np.linalg.norm(d)
    rel = P - o
    s = rel @ d
    perp = np.linalg.norm(rel - s[:, None] * d, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ang = np.degrees(np.arctan2(perp, s))
    cand = np.flatnonzero((s > 0) & (ang <= max_angle_deg))
    if cand.size == 0:
        return -1, float("nan"), float("nan")
    smin = s[cand].min()
    near = cand[s[cand] <= smin * 1.05 + 0.5]
    best = int(near[np.argmin(ang[near])])
    return best, float(perp[best]), float(s[best])


def reproject_cloud(cloud: PointCloud, dst_crs: str) -> PointCloud:
    """Transform a cloud to another CRS (x, y by pyproj; z scaled by the unit ratio).

    Parameters
    ----------
    cloud : PointCloud
        Must have a CRS.
    dst_crs : str
        Target CRS.

    Returns
    -------
    PointCloud
    """
    from pyproj import CRS, Transformer

    if cloud.crs is None:
        raise PointCloudError("the cloud has no CRS; give one (e.g. --surface-crs EPSG:26910)")
    src, dst = CRS.from_user_input(cloud.crs), CRS.from_user_input(dst_crs)
    tr = Transformer.from_crs(src, dst, always_xy=True)
    x, y = tr.transform(cloud.xyz[:, 0], cloud.xyz[:, 1])
    fs = src.axis_info[0].unit_conversion_factor or 1.0
    fd = dst.axis_info[0].unit_conversion_factor or 1.0
    xyz = np.column_stack([x, y, cloud.xyz[:, 2] * fs / fd])
    return replace(cloud, xyz=xyz, crs=dst_crs)


_EPSG_RE = re.compile(r"^\s*epsg:\d+\s*$", re.IGNORECASE)


def same_crs(a: str | None, b: str | None) -> bool:
    """Whether two CRS strings denote the same CRS (None matches anything)."""
    if a is None or b is None:
        return True
    if _EPSG_RE.match(a) and _EPSG_RE.match(b):
        return a.strip().upper() == b.strip().upper()
    from pyproj import CRS

    return bool(CRS.from_user_input(a).equals(CRS.from_user_input(b), ignore_axis_order=True))


__all__ = [
    "LAS_GROUND_CLASSES",
    "LAS_NOISE_CLASSES",
    "PointCloud",
    "build_dem",
    "build_tin",
    "crop",
    "ground_points",
    "nearest_point_to_ray",
    "parse_float32_bin",
    "parse_las_bytes",
    "parse_pcd_bytes",
    "parse_ply_bytes",
    "parse_point_cloud",
    "remove_outliers",
    "reproject_cloud",
    "same_crs",
]
