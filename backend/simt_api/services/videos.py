"""Uploaded video storage: streamed to disk in chunks, checked, never held whole in memory.

Live streams are registered too (a row without stored bytes; the worker reads the stream).
"""

from __future__ import annotations

import hashlib
import re
import shutil
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import BinaryIO

from sqlalchemy.orm import Session

from simt_api.config import Settings
from simt_api.errors import BadInput, TooLarge, UnsupportedMedia
from simt_api.models import VideoSource
from simt_api.streams import public_url

CHUNK = 1 << 20


def looks_like_video(head: bytes) -> bool:
    """Container magic numbers: MP4/MOV (ftyp), AVI (RIFF..AVI), Matroska/WebM, MPEG-TS/PS, FLV."""
    if len(head) >= 12 and head[4:8] in (b"ftyp", b"moov", b"mdat", b"wide", b"free"):
        return True
    if head[:4] == b"RIFF" and head[8:12] == b"AVI ":
        return True
    if head[:4] == b"\x1a\x45\xdf\xa3" or head[:3] == b"FLV":
        return True
    if head[:4] in (b"\x00\x00\x01\xba", b"\x00\x00\x01\xb3"):
        return True
    return len(head) >= 189 and head[0] == 0x47 and head[188] == 0x47


def _safe_name(filename: str) -> str:
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(filename or "video").name).strip("._")
    return name[:120] or "video"


def store_upload(
    db: Session, *, stream: BinaryIO, filename: str, camera_id: uuid.UUID, settings: Settings
) -> VideoSource:
    """Copy ``stream`` to the upload area in 1 MiB chunks, hashing as it goes.

    Raises
    ------
    UnsupportedMedia
        The first bytes are not a known video container.
    TooLarge
        More than ``settings.max_upload_mb`` bytes arrived.
    """
    video_id = uuid.uuid4()
    folder = settings.upload_dir / str(video_id)
    folder.mkdir(parents=True, exist_ok=False)
    dest = folder / _safe_name(filename)
    limit = settings.max_upload_mb * 1024 * 1024
    sha = hashlib.sha256()
    size = 0
    try:
        head = stream.read(CHUNK)
        if not head:
            raise BadInput("the uploaded file is empty")
        if not looks_like_video(head):
            raise UnsupportedMedia(
                "not a video container (expected MP4/MOV, AVI, MKV/WebM, MPEG-TS or FLV)"
            )
        with dest.open("wb") as out:
            chunk = head
            while chunk:
                size += len(chunk)
                if size > limit:
                    raise TooLarge(f"upload exceeds {settings.max_upload_mb} MB")
                sha.update(chunk)
                out.write(chunk)
                chunk = stream.read(CHUNK)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    video = VideoSource(
        id=video_id,
        camera_id=camera_id,
        filename=Path(filename or "video").name[:500],
        storage_key=str(dest.relative_to(settings.data_dir)),
        size_bytes=size,
        sha256=sha.hexdigest(),
    )
    db.add(video)
    db.flush()
    return video


def register_stream(db: Session, *, url: str, camera_id: uuid.UUID) -> VideoSource:
    """A video source for a live stream: nothing is stored, the name is the public URL."""
    video = VideoSource(
        camera_id=camera_id,
        filename=public_url(url)[:500],
        storage_key=None,
        size_bytes=0,
        sha256="",
    )
    db.add(video)
    db.flush()
    return video


def video_path(video: VideoSource, settings: Settings) -> Path | None:
    return settings.data_dir / video.storage_key if video.storage_key else None


def purge(db: Session, video: VideoSource, settings: Settings) -> None:
    """Delete the raw video file (privacy by design); keep its metadata row."""
    path = video_path(video, settings)
    if path is not None:
        shutil.rmtree(path.parent, ignore_errors=True)
    video.storage_key = None
    video.purged_at = datetime.now(UTC)
