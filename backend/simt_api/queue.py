"""Enqueue work by task name, so the API never imports the worker code (or OpenCV)."""

from __future__ import annotations

import uuid
from functools import lru_cache

from celery import Celery

from simt_api.config import get_settings

PROCESS_VIDEO = "simt.process_video"
VIDEO_QUEUE = "video"  # long, decode-bound jobs; one at a time per worker process


@lru_cache
def producer() -> Celery:
    settings = get_settings()
    app = Celery("simt-producer", broker=settings.broker_url)
    app.conf.broker_transport_options = {"visibility_timeout": settings.visibility_timeout_s}
    app.conf.broker_connection_retry_on_startup = True
    return app


def enqueue_process_video(job_id: uuid.UUID) -> str:
    task_id = uuid.uuid4().hex
    producer().send_task(PROCESS_VIDEO, args=[str(job_id)], queue=VIDEO_QUEUE, task_id=task_id)
    return task_id
