from __future__ import annotations

import uuid
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import Response

from simt_api.deps import DB
from simt_api.services import counts as counts_service

router = APIRouter(prefix="/counts", tags=["counts"])

JobQ = Annotated[uuid.UUID, Query(description="job id")]
BinQ = Annotated[
    float,
    Query(gt=0, le=86_400, description="interval in seconds (default 900: 15 minutes)"),
]


@router.get("", operation_id="counts", response_model=dict[str, Any])
def counts(db: DB, job: JobQ, bin_s: BinQ = 900.0) -> dict[str, Any]:
    """Vehicles per scanline and interval of a finished job (a turning-movement count).

    A vehicle counts once, in the interval holding its last time on the scanline; every
    scanline gets a row for every interval, zeros included (409 until the job has succeeded).
    """
    return counts_service.job_counts(db, job, bin_s)


@router.get(
    ".csv",
    operation_id="counts-csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}, "description": "counts.csv of simt process"}},
)
def counts_csv(db: DB, job: JobQ, bin_s: BinQ = 900.0) -> Response:
    """The same counts as CSV (the columns of ``simt process``'s ``counts.csv``)."""
    text = counts_service.counts_csv(counts_service.job_counts(db, job, bin_s))
    return Response(
        text,
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="simt-{job}-counts.csv"'},
    )
