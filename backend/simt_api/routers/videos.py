from __future__ import annotations

import json
import logging
import uuid
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, UploadFile, status
from geoalchemy2.shape import to_shape
from pydantic import ValidationError
from sqlalchemy import select

from simt_api.deps import DB, Config
from simt_api.errors import BadInput
from simt_api.models import Calibration, Scanline
from simt_api.queue import enqueue_process_video
from simt_api.routers.jobs import job_out
from simt_api.schemas import (
    CalibrationIn,
    ScanlineIn,
    ScanlinesIn,
    StreamIn,
    UploadOut,
    VideoOut,
)
from simt_api.services import jobs as jobs_service
from simt_api.services import sites as sites_service
from simt_api.services import videos as videos_service

log = logging.getLogger(__name__)
router = APIRouter(prefix="/videos", tags=["videos"])
streams_router = APIRouter(prefix="/streams", tags=["videos"])


def _parse_json(raw: str | None, name: str) -> Any:
    if raw is None or raw == "":
        return None
    try:
        return json.loads(raw)
    except json.JSONDecodeError as exc:
        raise BadInput(
            f"{name} is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from exc


def _validated(model: type[ScanlinesIn] | type[CalibrationIn], obj: Any, name: str) -> Any:
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise BadInput(f"{name}: {where}: {first['msg']}") from exc


@router.post(
    "",
    response_model=UploadOut,
    status_code=status.HTTP_202_ACCEPTED,
    operation_id="videos-upload",
)
def upload_video(
    db: DB,
    settings: Config,
    file: Annotated[UploadFile, File(description="the video (MP4, AVI, MKV, TS…)")],
    scanlines: Annotated[str | None, Form(description="SCANLINES.json content")] = None,
    calibration: Annotated[str | None, Form(description="CALIB.json content (optional)")] = None,
    site_id: Annotated[uuid.UUID | None, Form()] = None,
    site_name: Annotated[str | None, Form(max_length=200)] = None,
    camera_name: Annotated[str, Form(max_length=200)] = "camera-1",
) -> UploadOut:
    """Upload a video and queue it for scanline processing. Poll the returned job.

    Scanlines may be omitted to reuse the ones stored for this camera by an earlier upload.
    """
    lines = (
        _validated(ScanlinesIn, _parse_json(scanlines, "scanlines"), "scanlines")
        if scanlines
        else None
    )
    calib_obj = _parse_json(calibration, "calibration")
    setup = _prepare(db, lines, calib_obj, site_id, site_name, camera_name)
    video = videos_service.store_upload(
        db,
        stream=file.file,
        filename=file.filename or "video",
        camera_id=setup.camera_id,
        settings=settings,
    )
    return _queue(db, video, setup, {})


@streams_router.post(
    "",
    response_model=UploadOut,
    status_code=status.HTTP_202_ACCEPTED,
    operation_id="streams-record",
)
def record_stream(db: DB, body: StreamIn) -> UploadOut:
    """Process ``duration_s`` seconds of a live stream (RTSP, SRT, RTMP, TCP, UDP, HTTP).

    A worker opens the stream, reads it for that long and processes it like an upload; nothing
    of the video is stored. The job fails with the reason when the stream cannot be opened.
    The URL's user and password are used to connect and never shown (they are removed from the
    job once it ends). Scanlines may be omitted to reuse the camera's stored ones.
    """
    setup = _prepare(db, body.scanlines, body.calibration, body.site_id, body.site_name,
                     body.camera_name)  # fmt: skip
    video = videos_service.register_stream(db, url=body.url, camera_id=setup.camera_id)
    return _queue(db, video, setup, {"stream": {"url": body.url, "duration_s": body.duration_s}})


@dataclass(frozen=True)
class _Setup:
    site_id: uuid.UUID
    camera_id: uuid.UUID
    lines: ScanlinesIn
    calib_obj: Any
    calibration_id: uuid.UUID | None


def _prepare(
    db: DB,
    lines: ScanlinesIn | None,
    calib_obj: Any,
    site_id: uuid.UUID | None,
    site_name: str | None,
    camera_name: str,
) -> _Setup:
    """Site, camera, scanlines (given, or the camera's stored ones) and calibration of a job."""
    calib = _validated(CalibrationIn, calib_obj, "calibration") if calib_obj is not None else None

    if site_id is not None:
        site = sites_service.get_site(db, site_id)
    elif site_name:
        site = sites_service.get_or_create_site(
            db, name=site_name, crs=calib.crs if calib else None
        )
    else:
        raise BadInput("give site_id or site_name")
    camera = sites_service.get_or_create_camera(db, site=site, name=camera_name)

    if lines is None:
        stored = list(db.execute(select(Scanline).where(Scanline.camera_id == camera.id)).scalars())
        if not stored:
            raise BadInput("scanlines are required: this camera has none stored yet")
        lines = ScanlinesIn(
            scanlines=[
                ScanlineIn(
                    id=s.name, points=list(to_shape(s.pixel_geom).coords), movement=s.movement
                )
                for s in sorted(stored, key=lambda s: s.created_at)
            ]
        )
    else:
        _upsert_scanlines(db, camera.id, lines)

    calibration_id = None
    if calib is not None:
        row = Calibration(camera_id=camera.id, crs=calib.crs, params=calib_obj)
        rep = (calib_obj or {}).get("reprojection") or {}
        row.mean_reprojection_px = rep.get("mean_px") if isinstance(rep, dict) else None
        db.add(row)
        db.flush()
        calibration_id = row.id
    return _Setup(site.id, camera.id, lines, calib_obj, calibration_id)


def _queue(db: DB, video: Any, setup: _Setup, extra: dict[str, Any]) -> UploadOut:
    """Create the job for ``video``, commit, and send it to the workers."""
    params = {"scanlines": setup.lines.model_dump(mode="json"), "calibration": setup.calib_obj,
              **extra}  # fmt: skip
    job = jobs_service.create(
        db,
        video_id=video.id,
        site_id=setup.site_id,
        camera_id=setup.camera_id,
        calibration_id=setup.calibration_id,
        params=params,
    )
    db.commit()  # the worker must see the row before the message arrives
    try:
        enqueue_process_video(job.id)
    except Exception:  # the broker is down: the job stays queued and the reaper re-sends it
        log.exception("could not enqueue job %s; it stays queued", job.id)
    return UploadOut(video=VideoOut.model_validate(video), job=job_out(job, 0))


def _upsert_scanlines(db: DB, camera_id: uuid.UUID, lines: ScanlinesIn) -> None:
    existing = {
        s.name: s
        for s in db.execute(select(Scanline).where(Scanline.camera_id == camera_id)).scalars()
    }
    for line in lines.scanlines:
        wkt = "SRID=0;LINESTRING(" + ",".join(f"{u} {v}" for u, v in line.points) + ")"
        row = existing.get(line.id)
        if row is None:
            db.add(
                Scanline(camera_id=camera_id, name=line.id, movement=line.movement, pixel_geom=wkt)
            )
        else:
            row.pixel_geom = wkt  # type: ignore[assignment]
            row.movement = line.movement
    db.flush()
