"""The job row's state machine against a real PostgreSQL (no worker involved)."""

from __future__ import annotations

import uuid
from datetime import timedelta

import pytest

pytestmark = pytest.mark.integration


@pytest.fixture
def job_id(platform_env):
    from simt_api.db import session_scope
    from simt_api.models import VideoSource
    from simt_api.services import jobs, sites

    with session_scope() as db:
        site = sites.get_or_create_site(db, name=f"svc-{uuid.uuid4().hex[:6]}")
        cam = sites.get_or_create_camera(db, site=site, name="c")
        video = VideoSource(
            camera_id=cam.id, filename="x.mp4", storage_key=None, size_bytes=1, sha256="0" * 64
        )
        db.add(video)
        db.flush()
        job = jobs.create(
            db, video_id=video.id, site_id=site.id, camera_id=cam.id, calibration_id=None, params={}
        )
        return job.id


def _age(job_id, seconds):
    from simt_api.db import session_scope
    from simt_api.models import Job
    from simt_api.services import jobs

    with session_scope() as db:
        db.get(Job, job_id).heartbeat_at = jobs.now() - timedelta(seconds=seconds)


def _get(job_id):
    from simt_api.db import session_scope
    from simt_api.models import Job

    with session_scope() as db:
        j = db.get(Job, job_id)
        return j.state.value, j.attempts, j.lease


def test_claim_is_idempotent_and_leases_exclude_the_superseded(job_id):
    from simt_api.db import session_scope
    from simt_api.services import jobs

    with session_scope() as db:
        first = jobs.claim(db, job_id, task_id="t1", stale_after_s=60, max_attempts=3)
    assert first is not None and first.attempt == 1
    with session_scope() as db:  # another delivery while t1 is alive: nothing to do
        assert jobs.claim(db, job_id, task_id="t2", stale_after_s=60, max_attempts=3) is None
    with session_scope() as db:  # the same task redelivered (its pool process died): takes over
        again = jobs.claim(db, job_id, task_id="t1", stale_after_s=60, max_attempts=3)
    assert again is not None and again.attempt == 2 and again.lease != first.lease
    with session_scope() as db, pytest.raises(jobs.LeaseLost):
        jobs.report(db, job_id, first.lease, progress=0.5)
    with session_scope() as db:
        jobs.report(db, job_id, again.lease, progress=0.5, stage="decode")
        job = jobs.lock_for_finish(db, job_id, again.lease)
        jobs.succeed(job, summary={})
    with session_scope() as db:  # a late duplicate after success does nothing
        assert jobs.claim(db, job_id, task_id="t3", stale_after_s=60, max_attempts=3) is None
    assert _get(job_id)[0] == "succeeded"


def test_reaper_requeues_stale_running_jobs_and_lost_queued_ones_only_when_asked(job_id):
    from simt_api.db import session_scope
    from simt_api.services import jobs

    _age(job_id, 600)
    with session_scope() as db:  # a stale *queued* job is left alone while the queue holds messages
        assert job_id not in jobs.requeue_stale(db, stale_after_s=60, include_queued=False)
    with session_scope() as db:
        assert job_id in jobs.requeue_stale(db, stale_after_s=60, include_queued=True)

    with session_scope() as db:
        claim = jobs.claim(db, job_id, task_id="t1", stale_after_s=60, max_attempts=3)
    assert claim is not None
    with session_scope() as db:  # fresh heartbeat: not stale
        assert job_id not in jobs.requeue_stale(db, stale_after_s=60, include_queued=False)
    _age(job_id, 600)
    with session_scope() as db:  # worker gone: back to the queue, lease revoked
        assert job_id in jobs.requeue_stale(db, stale_after_s=60, include_queued=False)
    state, _, lease = _get(job_id)
    assert state == "queued" and lease is None


def test_attempts_are_capped(job_id):
    from simt_api.db import session_scope
    from simt_api.services import jobs

    for i in range(2):
        with session_scope() as db:
            assert (
                jobs.claim(db, job_id, task_id=f"t{i}", stale_after_s=0.001, max_attempts=2)
                is not None
            )
        _age(job_id, 10)
    with session_scope() as db:
        assert jobs.claim(db, job_id, task_id="t9", stale_after_s=0.001, max_attempts=2) is None
    state, attempts, _ = _get(job_id)
    assert state == "failed" and attempts == 2
