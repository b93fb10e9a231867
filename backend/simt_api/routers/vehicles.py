from __future__ import annotations

import uuid
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import Response

from simt_api.deps import DB
from simt_api.services import vehicles as vehicles_service

router = APIRouter(prefix="/vehicles", tags=["vehicles"])

JobQ = Annotated[uuid.UUID, Query(description="job id")]
ScanlineQ = Annotated[str | None, Query(description="scanline id")]


@router.get("", operation_id="vehicles", response_model=list[dict[str, Any]])
def vehicles(db: DB, job: JobQ, scanline: ScanlineQ = None) -> list[dict[str, Any]]:
    """One row per vehicle of a finished job: when its front reached the scanline's first and
    last point (entry, exit; null when outside the clip or lost), the travel time between, its
    progress, the share of measured points and, when georeferenced, the distance, mean and
    largest speed (409 until the job has succeeded)."""
    return vehicles_service.job_vehicles(db, job, scanline)


@router.get(
    ".csv",
    operation_id="vehicles-csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}, "description": "one row per vehicle"}},
)
def vehicles_csv(db: DB, job: JobQ, scanline: ScanlineQ = None) -> Response:
    """The same rows as CSV (the columns of ``simt process``'s ``vehicles.csv`` but the frames)."""
    text = vehicles_service.vehicles_csv(vehicles_service.job_vehicles(db, job, scanline))
    return Response(
        text,
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="simt-{job}-vehicles.csv"'},
    )
