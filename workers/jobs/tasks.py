"""Thin Celery tasks: ids in, work done by :mod:`jobs.runner`."""

from __future__ import annotations

import uuid

from celery import Task

from jobs.celery_app import app
from jobs.runner import run_job
from simt_api.queue import PROCESS_VIDEO, VIDEO_QUEUE


@app.task(
    name=PROCESS_VIDEO, bind=True, queue=VIDEO_QUEUE, acks_late=True, reject_on_worker_lost=True
)
def process_video(self: Task, job_id: str) -> str:
    """Process one uploaded video: scanlines → STmaps → trajectories → PostGIS."""
    return run_job(uuid.UUID(job_id), task_id=str(self.request.id))
