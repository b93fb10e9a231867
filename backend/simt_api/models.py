"""SQLAlchemy 2 / GeoAlchemy2 models: the PostGIS schema of SIMT.

Pixel geometries use SRID 0 (image plane, v down); world geometries use SRID 4326.
"""

from __future__ import annotations

import enum
import uuid
from datetime import datetime
from typing import Any, ClassVar

from geoalchemy2 import Geometry, WKBElement
from sqlalchemy import (
    BigInteger,
    Boolean,
    DateTime,
    Enum,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    SmallInteger,
    String,
    Text,
    UniqueConstraint,
    func,
)
from sqlalchemy.dialects.postgresql import JSONB, UUID
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)
    type_annotation_map: ClassVar[dict[Any, Any]] = {dict[str, Any]: JSONB}


def _uuid() -> uuid.UUID:
    return uuid.uuid4()


def _id() -> Mapped[uuid.UUID]:
    return mapped_column(UUID(as_uuid=True), primary_key=True, default=_uuid)


def _created() -> Mapped[datetime]:
    return mapped_column(DateTime(timezone=True), server_default=func.now(), nullable=False)


class JobState(enum.StrEnum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"


class Site(Base):
    __tablename__ = "sites"
    id: Mapped[uuid.UUID] = _id()
    name: Mapped[str] = mapped_column(String(200), unique=True)
    crs: Mapped[str | None] = mapped_column(String(64))
    geom: Mapped[WKBElement | None] = mapped_column(Geometry("POINT", srid=4326))
    created_at: Mapped[datetime] = _created()
    cameras: Mapped[list[Camera]] = relationship(
        back_populates="site", cascade="all, delete-orphan"
    )


class Camera(Base):
    __tablename__ = "cameras"
    id: Mapped[uuid.UUID] = _id()
    site_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("sites.id", ondelete="CASCADE"), index=True
    )
    name: Mapped[str] = mapped_column(String(200))
    kind: Mapped[str] = mapped_column(String(16), default="fixed")  # fixed | ptz
    image_width: Mapped[int | None] = mapped_column(Integer)
    image_height: Mapped[int | None] = mapped_column(Integer)
    created_at: Mapped[datetime] = _created()
    site: Mapped[Site] = relationship(back_populates="cameras")
    __table_args__ = (UniqueConstraint("site_id", "name"),)


class Calibration(Base):
    __tablename__ = "calibrations"
    id: Mapped[uuid.UUID] = _id()
    camera_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("cameras.id", ondelete="CASCADE"), index=True
    )
    crs: Mapped[str | None] = mapped_column(String(64))
    params: Mapped[dict[str, Any]] = mapped_column(JSONB)  # CALIB.json
    mean_reprojection_px: Mapped[float | None] = mapped_column(Float)
    camera_geom: Mapped[WKBElement | None] = mapped_column(Geometry("POINTZ", srid=4326))
    created_at: Mapped[datetime] = _created()


class Scanline(Base):
    __tablename__ = "scanlines"
    id: Mapped[uuid.UUID] = _id()
    camera_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("cameras.id", ondelete="CASCADE"), index=True
    )
    name: Mapped[str] = mapped_column(String(100))  # the user's id, e.g. "SB-left"
    movement: Mapped[str | None] = mapped_column(String(200))
    pixel_geom: Mapped[WKBElement] = mapped_column(Geometry("LINESTRING", srid=0))
    world_geom: Mapped[WKBElement | None] = mapped_column(Geometry("LINESTRING", srid=4326))
    created_at: Mapped[datetime] = _created()
    __table_args__ = (UniqueConstraint("camera_id", "name"),)


class VideoSource(Base):
    __tablename__ = "video_sources"
    id: Mapped[uuid.UUID] = _id()
    camera_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("cameras.id", ondelete="CASCADE"), index=True
    )
    filename: Mapped[str] = mapped_column(String(500))
    storage_key: Mapped[str | None] = mapped_column(Text)  # path under data_dir; NULL once purged
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    sha256: Mapped[str] = mapped_column(String(64))
    fps: Mapped[float | None] = mapped_column(Float)
    frames: Mapped[int | None] = mapped_column(Integer)
    width: Mapped[int | None] = mapped_column(Integer)
    height: Mapped[int | None] = mapped_column(Integer)
    purged_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    created_at: Mapped[datetime] = _created()


class Job(Base):
    __tablename__ = "jobs"
    id: Mapped[uuid.UUID] = _id()
    video_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("video_sources.id", ondelete="CASCADE"), index=True
    )
    site_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("sites.id", ondelete="CASCADE"), index=True
    )
    camera_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("cameras.id", ondelete="CASCADE"))
    calibration_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("calibrations.id", ondelete="SET NULL")
    )
    state: Mapped[JobState] = mapped_column(
        Enum(JobState, name="job_state", native_enum=True), default=JobState.queued, index=True
    )
    stage: Mapped[str | None] = mapped_column(String(32))
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    error: Mapped[str | None] = mapped_column(Text)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    lease: Mapped[uuid.UUID | None] = mapped_column(UUID(as_uuid=True))
    celery_task_id: Mapped[str | None] = mapped_column(String(64))
    params: Mapped[dict[str, Any]] = mapped_column(JSONB, default=dict)
    summary: Mapped[dict[str, Any] | None] = mapped_column(JSONB)
    created_at: Mapped[datetime] = _created()
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    heartbeat_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    finished_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))


class Track(Base):
    """One vehicle along one scanline. Ids are random: nothing links a track to a plate or face."""

    __tablename__ = "tracks"
    id: Mapped[uuid.UUID] = _id()
    job_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    scanline_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("scanlines.id", ondelete="SET NULL")
    )
    scanline_name: Mapped[str] = mapped_column(String(100))
    movement: Mapped[str | None] = mapped_column(String(200))
    t_start: Mapped[float] = mapped_column(Float)
    t_end: Mapped[float] = mapped_column(Float)
    n_points: Mapped[int] = mapped_column(Integer)
    mean_speed_mps: Mapped[float | None] = mapped_column(Float)
    #: the vehicle summary (``pipeline.vehicles``, as in ``vehicles.csv``; migration 0003): when
    #: the front reached the scanline's first and last point (None: not inside the clip, or
    #: lost), their difference, the progress along the scanline, the share of measured points,
    #: and when georeferenced the distance driven and the largest speed
    entry_time_s: Mapped[float | None] = mapped_column(Float)
    exit_time_s: Mapped[float | None] = mapped_column(Float)
    travel_time_s: Mapped[float | None] = mapped_column(Float)
    progress_px: Mapped[float | None] = mapped_column(Float)
    measured_frac: Mapped[float | None] = mapped_column(Float)
    distance_m: Mapped[float | None] = mapped_column(Float)
    max_speed_mps: Mapped[float | None] = mapped_column(Float)
    geom: Mapped[WKBElement | None] = mapped_column(Geometry("LINESTRING", srid=4326))
    pixel_geom: Mapped[WKBElement] = mapped_column(Geometry("LINESTRING", srid=0))


class TrackPoint(Base):
    __tablename__ = "track_points"
    id: Mapped[int] = mapped_column(BigInteger, primary_key=True, autoincrement=True)
    track_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("tracks.id", ondelete="CASCADE"))
    job_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"))
    frame: Mapped[int] = mapped_column(Integer)
    t: Mapped[float] = mapped_column(Float)  # seconds from the start of the video
    s_px: Mapped[float] = mapped_column(Float)
    u: Mapped[float] = mapped_column(Float)
    v: Mapped[float] = mapped_column(Float)
    geom: Mapped[WKBElement | None] = mapped_column(
        Geometry("POINT", srid=4326, spatial_index=False)
    )
    speed_mps: Mapped[float | None] = mapped_column(Float)
    accel_mps2: Mapped[float | None] = mapped_column(Float)
    #: the front was measured on the STmap in this frame (False: extrapolated or bridged;
    #: None: written before this was recorded)
    measured: Mapped[bool | None] = mapped_column(Boolean)
    __table_args__ = (
        Index("ix_track_points_track_frame", "track_id", "frame"),
        Index("ix_track_points_job_t", "job_id", "t"),
        Index("ix_track_points_geom", "geom", postgresql_using="gist"),
    )


class RoadSegment(Base):
    __tablename__ = "road_segments"
    id: Mapped[uuid.UUID] = _id()
    site_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("sites.id", ondelete="CASCADE"), index=True
    )
    name: Mapped[str] = mapped_column(String(200))
    geom: Mapped[WKBElement] = mapped_column(Geometry("POLYGON", srid=4326))
    __table_args__ = (UniqueConstraint("site_id", "name"),)


class SegmentRisk(Base):
    """Fuzzy-logic risk of one road segment in one second of one job (0–100, five levels)."""

    __tablename__ = "segment_risk"
    id: Mapped[int] = mapped_column(BigInteger, primary_key=True, autoincrement=True)
    segment_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("road_segments.id", ondelete="CASCADE")
    )
    job_id: Mapped[uuid.UUID] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    t_s: Mapped[int] = mapped_column(Integer)
    risk: Mapped[float] = mapped_column(Float)
    level: Mapped[int] = mapped_column(SmallInteger)
    __table_args__ = (UniqueConstraint("segment_id", "job_id", "t_s"),)
