from __future__ import annotations

import uuid
from typing import Annotated, Any

from fastapi import APIRouter, Query

from simt_api.deps import DB
from simt_api.services import heatmap as heatmap_service

router = APIRouter(prefix="/heatmap", tags=["heatmap"])


@router.get("", operation_id="heatmap", response_model=dict[str, Any])
def heatmap(
    db: DB,
    job: Annotated[uuid.UUID, Query(description="job id")],
    cell: Annotated[
        float | None,
        Query(gt=0, le=1000, description="cell size: metres when georeferenced (default 2), "
                                         "image pixels otherwise (default 8)"),
    ] = None,
    scanline: Annotated[
        list[str] | None,
        Query(description="only these scanlines' tracks (repeat the parameter for several)"),
    ] = None,
    t0: Annotated[float | None, Query(description="points from this time (s)")] = None,
    t1: Annotated[float | None, Query(description="points up to this time (s)")] = None,
    measured_only: Annotated[
        bool, Query(description="only points measured on the STmap (not bridged or extrapolated)")
    ] = False,
) -> dict[str, Any]:
    """Speed and traffic heatmap of a finished job: its track points binned in square cells.

    A GeoJSON FeatureCollection with one polygon per cell that vehicles drove through:
    ``vehicles``, ``samples``, ``dwell_s`` (vehicle-seconds in the cell), ``mean_speed_mps``
    and ``p85_speed_mps``. Cells are on the ground for georeferenced jobs (``mode`` "geo",
    lon/lat polygons) and in image pixels otherwise (``mode`` "pixel", geometry null and
    ``properties.pixel_polygon``). 409 until the job has succeeded.
    """
    return heatmap_service.job_heatmap(
        db, job, cell=cell, scanline=scanline, t0=t0, t1=t1, measured_only=measured_only
    )
