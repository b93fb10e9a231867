from __future__ import annotations

import uuid
from collections.abc import Iterator
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import StreamingResponse

from simt_api.db import session_scope
from simt_api.deps import DB
from simt_api.services import jobs as jobs_service
from simt_api.services import tracks as tracks_service

router = APIRouter(prefix="/tracks", tags=["tracks"])


@router.get("", operation_id="tracks-list", response_model=dict[str, Any])
def list_tracks(
    db: DB,
    job: Annotated[uuid.UUID, Query(description="job id")],
    bbox: Annotated[str | None, Query(description="minlon,minlat,maxlon,maxlat (WGS84)")] = None,
    t0: Annotated[float | None, Query(description="seconds from video start")] = None,
    t1: Annotated[float | None, Query(description="seconds from video start")] = None,
    scanline: Annotated[str | None, Query(description="scanline id")] = None,
    limit: Annotated[int, Query(ge=1, le=100_000)] = 10_000,
) -> dict[str, Any]:
    """Trajectories of one job as a GeoJSON FeatureCollection (one LineString per vehicle)."""
    jobs_service.get(db, job)
    return tracks_service.tracks_geojson(
        db,
        job_id=job,
        bbox=tracks_service.parse_bbox(bbox),
        t0=t0,
        t1=t1,
        scanline=scanline,
        limit=limit,
    )


@router.get(
    ".csv",
    operation_id="tracks-csv",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/csv": {}}, "description": "one row per vehicle per frame"}},
)
def tracks_csv(db: DB, job: Annotated[uuid.UUID, Query(description="job id")]) -> StreamingResponse:
    """Download a job's trajectories as CSV (the columns of `simt process`'s trajectories.csv)."""
    jobs_service.get(db, job)

    def rows() -> Iterator[str]:  # its own session: the request's may close before streaming ends
        with session_scope() as stream_db:
            yield from tracks_service.iter_points_csv(stream_db, job)

    return StreamingResponse(
        rows(),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="simt-{job}-trajectories.csv"'},
    )


@router.get("/{track_id}/points", operation_id="tracks-points", response_model=list[dict[str, Any]])
def track_points(track_id: uuid.UUID, db: DB) -> list[dict[str, Any]]:
    return tracks_service.track_points(db, track_id)
