"""Point-cloud file reading (the file I/O half of ``pipeline.calibration.lidar``).

``read_point_cloud`` reads LAS/LAZ/PLY/PCD (and raw float32 ``.bin`` scans) and returns a
:class:`pipeline.calibration.lidar.PointCloud`; ``ground_surface_from_file`` goes on to a
ground DEM or TIN ready for ``Calibration.pixel_to_ground``.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.calibration.errors import PointCloudError
from pipeline.calibration.lidar import (
    PointCloud,
    build_dem,
    build_tin,
    crop,
    ground_points,
    parse_float32_bin,
    parse_point_cloud,
    remove_outliers,
    reproject_cloud,
    same_crs,
)
from pipeline.calibration.surface import DemSurface, TinSurface

SUPPORTED_SUFFIXES = (".las", ".laz", ".ply", ".pcd", ".bin")


def read_point_cloud(path: str | Path, *, crs: str | None = None, bin_fields: int = 4) -> PointCloud:
    """Read a point cloud file.

    Parameters
    ----------
    path : str or Path
        ``.las``, ``.laz``, ``.ply``, ``.pcd`` or ``.bin`` (float32 records of ``bin_fields``).
    crs : str, optional
        CRS to use when the file stores none; when the file has one and ``crs`` differs,
        the points are reprojected to ``crs``.
    bin_fields : int, default 4
        Floats per point for ``.bin`` (KITTI 4, nuScenes 5).

    Returns
    -------
    PointCloud

    Raises
    ------
    PointCloudError
        Missing file, unsupported suffix, or unparsable content.
    """
    p = Path(path)
    if not p.is_file():
        raise PointCloudError(f"point cloud file not found: {p}")
    suffix = p.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise PointCloudError(f"unsupported point cloud {p.name}; use {', '.join(SUPPORTED_SUFFIXES)}")
    data = p.read_bytes()
    cloud = parse_float32_bin(data, bin_fields) if suffix == ".bin" else parse_point_cloud(
        data, suffix[1:])
    if crs is not None:
        if cloud.crs is None:
            cloud = cloud.with_crs(crs)
        elif not same_crs(cloud.crs, crs):
            cloud = reproject_cloud(cloud, crs)
    return cloud


def ground_surface_from_file(
    path: str | Path, *, crs: str | None = None, file_crs: str | None = None, kind: str = "dem",
    cell: float | None = None, bbox: tuple[float, float, float, float] | None = None,
    denoise: bool = True,
) -> DemSurface | TinSurface:
    """Read a cloud and build its ground surface.

    Parameters
    ----------
    path : str or Path
        Cloud file.
    crs : str, optional
        The calibration's CRS (the cloud is reprojected to it when it has another one).
    file_crs : str, optional
        CRS of the cloud when the file stores none (PCD, some LAS).
    kind : {"dem", "tin"}
        Grid DEM (bilinear) or TIN.
    cell : float, optional
        DEM cell (CRS units); default ≈ 2 × mean ground point spacing, at least 0.25.
    bbox : tuple of float, optional
        ``(xmin, ymin, xmax, ymax)`` crop.
    denoise : bool, default True
        Statistical outlier removal before the ground filter.

    Returns
    -------
    DemSurface or TinSurface
    """
    cloud = read_point_cloud(path, crs=file_crs)
    if crs is not None:
        if cloud.crs is None:
            cloud = cloud.with_crs(crs)
        elif not same_crs(cloud.crs, crs):
            cloud = reproject_cloud(cloud, crs)
    if bbox is not None:
        cloud = crop(cloud, bbox)
    if len(cloud) == 0:
        raise PointCloudError(f"no points left in {Path(path).name} after cropping")
    if denoise:
        cloud = remove_outliers(cloud)
    g = ground_points(cloud)
    if kind == "tin":
        return build_tin(g.xyz)
    if kind != "dem":
        raise PointCloudError(f"unknown surface kind {kind!r}; use dem or tin")
    if cell is None:
        import numpy as np

        area = float(np.ptp(g.xyz[:, 0]) * np.ptp(g.xyz[:, 1])) or 1.0
        cell = max(0.25, 2.0 * float(np.sqrt(area / len(g))))
    return build_dem(g.xyz, cell)


__all__ = ["SUPPORTED_SUFFIXES", "ground_surface_from_file", "read_point_cloud"]
