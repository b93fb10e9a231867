"""One attempt at one job: claim it, process the video, write results atomically.

Kept apart from Celery so that it can be called and tested directly. The only state that
matters lives in the job row (see :mod:`simt_api.services.jobs`).
"""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from typing import Any

from pipeline.errors import SimtError
from simt_api.config import get_settings
from simt_api.db import session_scope
from simt_api.models import Job, VideoSource
from simt_api.services import jobs as jobs_service
from simt_api.services import tracks as tracks_service
from simt_api.services import videos as videos_service
from simt_api.streams import public_url

log = logging.getLogger(__name__)

#: share of the progress bar for decoding + extraction; georeferencing and saving follow
_PROCESS_SHARE = 0.92


class _Heartbeat(threading.Thread):
    """Keeps the job's heartbeat fresh while a long stage (decode, DB write) runs."""

    def __init__(self, job_id: uuid.UUID, lease: uuid.UUID, every_s: float) -> None:
        super().__init__(name=f"heartbeat-{job_id}", daemon=True)
        self.job_id, self.lease, self.every_s = job_id, lease, every_s
        self.stopped = threading.Event()
        self.lost = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(self.every_s):
            try:
                with session_scope() as db:
                    jobs_service.report(db, self.job_id, self.lease)
            except jobs_service.LeaseLost:
                self.lost.set()
                return
            except Exception:
                log.exception("heartbeat failed for job %s", self.job_id)


class _Progress:
    """Throttled progress writer; raises LeaseLost so a superseded attempt stops early."""

    def __init__(self, job_id: uuid.UUID, lease: uuid.UUID, hb: _Heartbeat) -> None:
        self.job_id, self.lease, self.hb = job_id, lease, hb
        self.last_t = 0.0
        self.last: tuple[float, str] | None = None
        self.values: list[float] = []

    def __call__(self, fraction: float, stage: str) -> None:
        if self.hb.lost.is_set():
            raise jobs_service.LeaseLost(str(self.job_id))
        value = round(max(0.0, min(1.0, fraction)), 4)
        now = time.monotonic()
        if self.last is not None:
            changed_stage = stage != self.last[1]
            if not changed_stage and (now - self.last_t < 0.5 or value == self.last[0]):
                return
        with session_scope() as db:
            jobs_service.report(db, self.job_id, self.lease, progress=value, stage=stage)
        self.last_t, self.last = now, (value, stage)
        self.values.append(value)


def _forget_credentials(job: Job) -> None:
    """A finished stream job keeps its URL without the user and password it connected with."""
    stream = (job.params or {}).get("stream")
    if isinstance(stream, dict) and isinstance(stream.get("url"), str):
        public = public_url(stream["url"])
        if public != stream["url"]:
            job.params = {**job.params, "stream": {**stream, "url": public}}


def _summary(result: Any) -> dict[str, Any]:
    counts: dict[str, int] = {}
    for tr in result.tracks:
        counts[tr.scanline_id] = counts.get(tr.scanline_id, 0) + 1
    return {
        "frames": int(result.frames),
        "fps": float(result.fps),
        "width": int(result.width),
        "height": int(result.height),
        "processing_s": round(float(result.processing_s), 3),
        "vehicles": len(result.tracks),
        "per_scanline": counts,
        "georeferenced": any(tr.world is not None for tr in result.tracks),
        # metres of road per pixel at each scanline's first and last point (calibrated only)
        "resolution": {
            sid: {"entry_m_per_px": round(m[0], 4), "exit_m_per_px": round(m[1], 4)}
            for sid, m in result.resolution.items()
            if m is not None
        },
        "warnings": list(result.warnings),
        # why reading ended before the video did (a stream's duration_s: "max_frames")
        "stopped": result.stopped,
    }


def run_job(job_id: uuid.UUID, *, task_id: str) -> str:
    """Run one attempt of ``job_id``. Returns what happened: ``succeeded``, ``failed``, ``skipped``…"""
    from jobs.process import process_video  # the heavy imports (cv2, av) live in the worker only
    from pipeline.scanline import parse_scanlines
    from pipeline.vehicles import vehicle_rows

    settings = get_settings()
    with session_scope() as db:
        claim = jobs_service.claim(
            db,
            job_id,
            task_id=task_id,
            stale_after_s=settings.job_stale_after_s,
            max_attempts=settings.max_attempts,
        )
        if claim is None:
            return "skipped"
        video = db.get(VideoSource, claim.video_id)
        path = videos_service.video_path(video, settings) if video is not None else None
        camera_id = video.camera_id if video is not None else None
    log.info("job %s attempt %d on %s", job_id, claim.attempt, path)

    hb = _Heartbeat(job_id, claim.lease, settings.heartbeat_every_s)
    hb.start()
    progress = _Progress(job_id, claim.lease, hb)
    stream = claim.params.get("stream") or None
    try:
        if camera_id is None or (stream is None and (path is None or not path.is_file())):
            raise SimtError("the raw video is no longer stored (purged or missing)")
        scan_doc = claim.params.get("scanlines") or {}
        calibration = claim.params.get("calibration")
        progress(0.0, "decode")
        # frame size is checked against the scanlines by process_video once the video is open
        scanlines = parse_scanlines(scan_doc, frame_size=None)
        source: Any = path
        max_frames = None
        if stream is not None:
            from jobs.video_io import VideoReader

            source = VideoReader(str(stream["url"]))  # a live source: read for duration_s
            max_frames = math.ceil(float(stream["duration_s"]) * source.fps)
        try:
            result = process_video(
                source,
                scanlines,
                calibration=calibration,
                progress=lambda f, stage: progress(f * _PROCESS_SHARE, stage),
                max_frames=max_frames,
                stop=hb.lost.is_set,  # superseded: stop reading (the lease check then ends it)
            )
        finally:
            if stream is not None:
                source.close()  # the connection, should process_video fail before reading
        progress(_PROCESS_SHARE, "saving")
        movements = {s.id: s.movement for s in scanlines}
        # the vehicle summary of vehicles.csv, stored with each track (GET /api/v1/vehicles)
        summaries = {
            row["track_id"]: row
            for row in vehicle_rows(
                result.tracks,
                {s.id: float(s.arclength()[-1]) for s in scanlines},
                movements,
                clip_s=(0.0, (result.frames - 1) / result.fps if result.fps else 0.0),
            )
        }
        with session_scope() as db:
            job = jobs_service.lock_for_finish(db, job_id, claim.lease)
            n = tracks_service.replace_job_tracks(
                db,
                job_id=job_id,
                camera_id=camera_id,
                tracks=result.tracks,
                movements=movements,
                vehicles=summaries,
            )
            summary = _summary(result)
            summary["stored_tracks"] = n
            summary["progress_reported"] = len(progress.values) + 1
            if video is not None:
                vrow = db.get(VideoSource, video.id)
                if vrow is not None:
                    vrow.fps, vrow.frames = float(result.fps), int(result.frames)
                    vrow.width, vrow.height = int(result.width), int(result.height)
                    if not settings.keep_video:
                        videos_service.purge(db, vrow, settings)
            _forget_credentials(job)
            jobs_service.succeed(job, summary=summary)
        return "succeeded"
    except jobs_service.LeaseLost:
        log.warning("job %s attempt %d was superseded; stopping", job_id, claim.attempt)
        return "superseded"
    except SimtError as exc:  # permanent: bad input; record it, do not retry
        log.info("job %s failed: %s", job_id, exc)
        with session_scope() as db:
            try:
                jobs_service.fail(db, job_id, claim.lease, str(exc))
            except jobs_service.LeaseLost:
                return "superseded"
            failed = db.get(Job, job_id)
            if failed is not None:
                _forget_credentials(failed)
            vrow = db.get(VideoSource, claim.video_id)
            if vrow is not None and not settings.keep_video:
                videos_service.purge(db, vrow, settings)
        return "failed"
    except Exception as exc:  # transient or a bug: give the job back; the reaper re-sends it
        log.exception("job %s attempt %d crashed", job_id, claim.attempt)
        with session_scope() as db:
            jobs_service.release_for_retry(db, job_id, claim.lease, f"{type(exc).__name__}: {exc}")
        raise
    finally:
        hb.stopped.set()
