"""Request and response models of the REST API."""

from __future__ import annotations

import itertools
import math
import uuid
from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from simt_api.models import JobState
from simt_api.streams import STREAM_SCHEMES


class CameraOut(BaseModel):
    id: uuid.UUID
    name: str


class SiteIn(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    lon: float | None = Field(None, ge=-180, le=180)
    lat: float | None = Field(None, ge=-90, le=90)
    crs: str | None = Field(None, max_length=64, examples=["EPSG:32618"])


class SiteOut(BaseModel):
    id: uuid.UUID
    name: str
    lon: float | None
    lat: float | None
    crs: str | None
    cameras: list[CameraOut]
    job_count: int


class JobOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: uuid.UUID
    video_id: uuid.UUID
    site_id: uuid.UUID
    camera_id: uuid.UUID
    state: JobState
    stage: str | None
    progress: float
    error: str | None
    attempts: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    track_count: int = 0
    summary: dict[str, Any] | None = None


class VideoOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: uuid.UUID
    camera_id: uuid.UUID
    filename: str
    size_bytes: int
    sha256: str


class UploadOut(BaseModel):
    video: VideoOut
    job: JobOut


class ScanlineIn(BaseModel):
    """One scanline of SCANLINES.json: pixel turning points, first point where traffic enters."""

    id: str = Field(min_length=1, max_length=100)
    points: list[tuple[float, float]] = Field(min_length=2)
    movement: str | None = Field(None, max_length=200)

    @field_validator("points")
    @classmethod
    def _segments(cls, pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for (u0, v0), (u1, v1) in itertools.pairwise(pts):
            if not all(math.isfinite(c) for c in (u0, v0, u1, v1)):
                raise ValueError("scanline points must be finite numbers")
            if round(u0) == round(u1) and round(v0) == round(v1):
                raise ValueError(f"zero-length segment at ({u0}, {v0})")
        if any(u < 0 or v < 0 for u, v in pts):
            raise ValueError("scanline points must be inside the frame (non-negative pixels)")
        return pts


class ScanlinesIn(BaseModel):
    scanlines: list[ScanlineIn] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique(self) -> ScanlinesIn:
        ids = [s.id for s in self.scanlines]
        dup = {i for i in ids if ids.count(i) > 1}
        if dup:
            raise ValueError(f"duplicate scanline ids: {sorted(dup)}")
        return self


class CalibrationIn(BaseModel):
    """The parts of CALIB.json the worker needs (the whole document is stored)."""

    model_config = ConfigDict(extra="allow")
    K: list[list[float]]
    rvec: list[float] | list[list[float]]
    tvec: list[float] | list[list[float]]
    crs: str = Field(min_length=3)
    dist: list[float] | list[list[float]] = Field(default_factory=list)
    origin: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    image_size: tuple[int, int] | None = None

    @field_validator("K")
    @classmethod
    def _k(cls, k: list[list[float]]) -> list[list[float]]:
        if len(k) != 3 or any(len(r) != 3 for r in k):
            raise ValueError("K must be 3×3")
        return k


class Health(BaseModel):
    status: str
    db: bool
    broker: bool


class StreamIn(BaseModel):
    """A live stream to record for ``duration_s`` and process like an uploaded video."""

    url: str = Field(min_length=1, max_length=2000, description="rtsp://, srt://, tcp://, https:// …")
    duration_s: float = Field(gt=0, le=4 * 3600, description="seconds of the stream to process")
    scanlines: ScanlinesIn | None = None
    calibration: dict[str, Any] | None = None
    site_id: uuid.UUID | None = None
    site_name: str | None = Field(default=None, max_length=200)
    camera_name: str = Field(default="camera-1", max_length=200)

    @model_validator(mode="after")
    def _scheme(self) -> StreamIn:
        scheme = self.url.split("://", 1)[0].lower() if "://" in self.url else ""
        if scheme not in STREAM_SCHEMES:
            raise ValueError(f"url must start with one of {', '.join(s + '://' for s in STREAM_SCHEMES)}")
        return self
