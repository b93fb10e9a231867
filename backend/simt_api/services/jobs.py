"""The job row in Postgres is the truth about a job: its state, stage, progress and lease.

A job moves ``queued → running → succeeded | failed``. Every attempt takes a fresh *lease*;
progress, heartbeats and the final write only succeed while the lease is still the job's, so a
worker that was presumed dead and came back can never overwrite a newer attempt's results.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import func, or_, select, update
from sqlalchemy.orm import Session

from simt_api.errors import Conflict, NotFound
from simt_api.models import Job, JobState, Track


class LeaseLost(Exception):
    """This attempt no longer owns the job (it was re-queued or taken over)."""


@dataclass(frozen=True)
class Claim:
    job_id: uuid.UUID
    lease: uuid.UUID
    attempt: int
    video_id: uuid.UUID
    params: dict[str, Any]


def now() -> datetime:
    return datetime.now(UTC)


def create(
    db: Session,
    *,
    video_id: uuid.UUID,
    site_id: uuid.UUID,
    camera_id: uuid.UUID,
    calibration_id: uuid.UUID | None,
    params: dict[str, Any],
) -> Job:
    job = Job(
        video_id=video_id,
        site_id=site_id,
        camera_id=camera_id,
        calibration_id=calibration_id,
        state=JobState.queued,
        stage="queued",
        progress=0.0,
        params=params,
        heartbeat_at=now(),
    )
    db.add(job)
    db.flush()
    return job


def get(db: Session, job_id: uuid.UUID) -> Job:
    job = db.get(Job, job_id)
    if job is None:
        raise NotFound(f"job {job_id} not found")
    return job


def get_succeeded(db: Session, job_id: uuid.UUID, what: str) -> Job:
    """The job, when it has succeeded (its tracks are final).

    Raises
    ------
    NotFound
        No such job.
    Conflict
        The job has not succeeded: it has no ``what`` yet.
    """
    job = get(db, job_id)
    if job.state != JobState.succeeded:
        raise Conflict(
            f"job {job_id} has not succeeded (state {job.state.value}): it has no {what} yet"
        )
    return job


def list_jobs(
    db: Session,
    *,
    site_id: uuid.UUID | None = None,
    state: JobState | None = None,
    limit: int = 100,
) -> list[Job]:
    q = select(Job).order_by(Job.created_at.desc()).limit(limit)
    if site_id is not None:
        q = q.where(Job.site_id == site_id)
    if state is not None:
        q = q.where(Job.state == state)
    return list(db.execute(q).scalars())


def track_counts(db: Session, job_ids: list[uuid.UUID]) -> dict[uuid.UUID, int]:
    if not job_ids:
        return {}
    rows = db.execute(
        select(Track.job_id, func.count(Track.id))
        .where(Track.job_id.in_(job_ids))
        .group_by(Track.job_id)
    )
    return {job_id: int(n) for job_id, n in rows.all()}


def claim(
    db: Session, job_id: uuid.UUID, *, task_id: str, stale_after_s: float, max_attempts: int
) -> Claim | None:
    """Start an attempt, or return ``None`` when there is nothing to do.

    Idempotent under at-least-once delivery: a finished job is left alone, and a job another
    task is actively working on (fresh heartbeat) is not taken over. A redelivery of the *same*
    task id (its worker process died) takes over at once.
    """
    job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one_or_none()
    if job is None or job.state in (JobState.succeeded, JobState.failed):
        return None
    fresh = job.heartbeat_at is not None and job.heartbeat_at > now() - timedelta(
        seconds=stale_after_s
    )
    if job.state == JobState.running and fresh and job.celery_task_id != task_id:
        return None
    if job.attempts >= max_attempts:
        job.state = JobState.failed
        job.error = f"gave up after {job.attempts} attempts; last: {job.error or 'worker lost'}"
        job.finished_at = now()
        job.lease = None
        return None
    job.state = JobState.running
    job.attempts += 1
    job.lease = uuid.uuid4()
    job.celery_task_id = task_id
    job.started_at = now()
    job.heartbeat_at = now()
    job.stage = "starting"
    job.progress = 0.0
    job.finished_at = None
    db.flush()
    return Claim(job.id, job.lease, job.attempts, job.video_id, dict(job.params or {}))


def report(
    db: Session,
    job_id: uuid.UUID,
    lease: uuid.UUID,
    *,
    progress: float | None = None,
    stage: str | None = None,
) -> None:
    """Record progress (and a heartbeat). Raises :class:`LeaseLost` if the attempt was superseded."""
    values: dict[str, Any] = {"heartbeat_at": now()}
    if progress is not None:
        values["progress"] = max(0.0, min(1.0, float(progress)))
    if stage is not None:
        values["stage"] = stage
    res = db.execute(
        update(Job)
        .where(Job.id == job_id, Job.lease == lease, Job.state == JobState.running)
        .values(**values)
    )
    if res.rowcount == 0:  # type: ignore[attr-defined]
        raise LeaseLost(str(job_id))


def lock_for_finish(db: Session, job_id: uuid.UUID, lease: uuid.UUID) -> Job:
    job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one()
    if job.lease != lease or job.state != JobState.running:
        raise LeaseLost(str(job_id))
    return job


def succeed(job: Job, *, summary: dict[str, Any]) -> None:
    job.state = JobState.succeeded
    job.stage = "done"
    job.progress = 1.0
    job.summary = summary
    job.error = None
    job.finished_at = now()
    job.lease = None


def fail(db: Session, job_id: uuid.UUID, lease: uuid.UUID | None, reason: str) -> None:
    job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one()
    if lease is not None and job.lease != lease:
        raise LeaseLost(str(job_id))
    job.state = JobState.failed
    job.error = reason[:4000]
    job.finished_at = now()
    job.lease = None


def release_for_retry(db: Session, job_id: uuid.UUID, lease: uuid.UUID, reason: str) -> None:
    """A transient failure: back to ``queued`` so that a retry can claim it."""
    job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one()
    if job.lease != lease:
        return
    job.state = JobState.queued
    job.stage = "queued"
    job.error = f"attempt {job.attempts} failed, retrying: {reason}"[:4000]
    job.lease = None
    job.heartbeat_at = now()


def requeue_stale(
    db: Session, *, stale_after_s: float, include_queued: bool = True
) -> list[uuid.UUID]:
    """Jobs whose worker vanished (no heartbeat) or whose message was lost go back to the queue.

    ``include_queued`` re-sends stale *queued* jobs too; the caller passes it only when the broker
    queue is empty (their message was lost), so a long backlog is not flooded with duplicates.
    Returns the ids to re-send. Safe to run from several workers at once (``SKIP LOCKED``).
    """
    cutoff = now() - timedelta(seconds=stale_after_s)
    states = [JobState.running, JobState.queued] if include_queued else [JobState.running]
    jobs = db.execute(
        select(Job)
        .where(
            Job.state.in_(states),
            or_(Job.heartbeat_at.is_(None), Job.heartbeat_at < cutoff),
        )
        .with_for_update(skip_locked=True)
    ).scalars()
    ids = []
    for job in jobs:
        if job.state == JobState.running:
            job.error = f"worker lost during attempt {job.attempts}; re-queued"
        job.state = JobState.queued
        job.stage = "queued"
        job.lease = None
        job.heartbeat_at = now()
        ids.append(job.id)
    return ids


def retry_failed(db: Session, job_id: uuid.UUID) -> Job:
    job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one_or_none()
    if job is None:
        raise NotFound(f"job {job_id} not found")
    if job.state != JobState.failed:
        raise Conflict(f"job {job_id} is {job.state.value}; only failed jobs can be retried")
    job.state = JobState.queued
    job.stage = "queued"
    job.progress = 0.0
    job.attempts = 0
    job.heartbeat_at = now()
    return job
