"""The Celery application of the SIMT worker.

Start a worker with ``simt worker`` (or ``celery -A jobs.celery_app worker -Q video``).
Delivery is at-least-once (``acks_late`` + ``reject_on_worker_lost``); the job row's lease makes
a second delivery harmless. A reaper thread in every worker re-queues jobs whose worker died
(no heartbeat for ``SIMT_JOB_STALE_AFTER_S``) or whose queue message was lost.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from celery import Celery
from celery.signals import worker_process_init, worker_ready, worker_shutdown

from simt_api.config import get_settings
from simt_api.queue import VIDEO_QUEUE

log = logging.getLogger(__name__)

settings = get_settings()
app = Celery("simt", broker=settings.broker_url, include=["jobs.tasks"])
app.conf.update(
    task_default_queue=VIDEO_QUEUE,
    task_acks_late=True,
    task_reject_on_worker_lost=True,
    worker_prefetch_multiplier=1,
    task_ignore_result=True,
    broker_connection_retry_on_startup=True,
    broker_transport_options={"visibility_timeout": settings.visibility_timeout_s},
    worker_hijack_root_logger=False,
)

_stop = threading.Event()


@worker_process_init.connect
def _fresh_connections(**_: Any) -> None:
    """A forked pool process must not share the parent's pooled DB connections.

    It also caps glibc's malloc arenas, as ``simt process`` does, so a long video's peak
    memory does not drift with thread timing (bench/README.md, memory).
    """
    from jobs.background import limit_malloc_arenas
    from simt_api.db import get_engine

    limit_malloc_arenas()
    get_engine().dispose(close=False)


def _queue_is_empty() -> bool:
    """True when no message waits in the video queue (so a stale queued job lost its message)."""
    try:
        with app.connection_for_read() as conn:
            declared = conn.default_channel.queue_declare(queue=VIDEO_QUEUE, passive=True)
            return int(declared.message_count) == 0
    except Exception:  # the queue does not exist yet, or the broker is unreachable
        return True


def reap_once() -> list[str]:
    """Re-queue stale jobs now; returns the ids that were re-sent."""
    from simt_api.db import session_scope
    from simt_api.queue import enqueue_process_video
    from simt_api.services import jobs as jobs_service

    with session_scope() as db:
        ids = jobs_service.requeue_stale(
            db, stale_after_s=get_settings().job_stale_after_s, include_queued=_queue_is_empty()
        )
    for job_id in ids:
        log.warning("re-queueing stale job %s", job_id)
        enqueue_process_video(job_id)
    return [str(i) for i in ids]


def _reaper_loop() -> None:
    every = get_settings().reap_every_s
    while not _stop.wait(every):
        try:
            reap_once()
        except Exception:  # keep the reaper alive through DB/broker hiccups
            log.exception("reaper pass failed")


@worker_ready.connect
def _start_reaper(**_: Any) -> None:
    _stop.clear()
    threading.Thread(target=_reaper_loop, name="simt-reaper", daemon=True).start()


@worker_shutdown.connect
def _stop_reaper(**_: Any) -> None:
    _stop.set()
