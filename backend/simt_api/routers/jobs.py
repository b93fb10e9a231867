from __future__ import annotations

import uuid
from typing import Annotated

from fastapi import APIRouter, Query

from simt_api.deps import DB, Config
from simt_api.errors import Conflict
from simt_api.models import Job, JobState, VideoSource
from simt_api.queue import enqueue_process_video
from simt_api.schemas import JobOut
from simt_api.services import jobs as jobs_service

router = APIRouter(prefix="/jobs", tags=["jobs"])


def job_out(job: Job, track_count: int) -> JobOut:
    out = JobOut.model_validate(job)
    out.track_count = track_count
    return out


@router.get("", response_model=list[JobOut], operation_id="jobs-list")
def list_jobs(
    db: DB,
    site: Annotated[uuid.UUID | None, Query(description="only this site's jobs")] = None,
    state: Annotated[JobState | None, Query()] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> list[JobOut]:
    jobs = jobs_service.list_jobs(db, site_id=site, state=state, limit=limit)
    counts = jobs_service.track_counts(db, [j.id for j in jobs])
    return [job_out(j, counts.get(j.id, 0)) for j in jobs]


@router.get("/{job_id}", response_model=JobOut, operation_id="jobs-get")
def get_job(job_id: uuid.UUID, db: DB) -> JobOut:
    job = jobs_service.get(db, job_id)
    return job_out(job, jobs_service.track_counts(db, [job.id]).get(job.id, 0))


@router.post("/{job_id}/retry", response_model=JobOut, operation_id="jobs-retry")
def retry_job(job_id: uuid.UUID, db: DB, settings: Config) -> JobOut:
    job = jobs_service.get(db, job_id)
    video = db.get(VideoSource, job.video_id)
    if video is None or video.storage_key is None:
        raise Conflict(
            "the raw video was purged after processing (set SIMT_KEEP_VIDEO=1 to keep it)"
        )
    job = jobs_service.retry_failed(db, job_id)
    db.commit()
    enqueue_process_video(job.id)
    return job_out(job, 0)
