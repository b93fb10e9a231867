"""Sites and cameras."""

from __future__ import annotations

import uuid
from typing import Any

from geoalchemy2 import WKTElement
from geoalchemy2.shape import to_shape
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from simt_api.errors import NotFound
from simt_api.models import Camera, Job, Site


def get_or_create_site(
    db: Session,
    *,
    name: str,
    lon: float | None = None,
    lat: float | None = None,
    crs: str | None = None,
) -> Site:
    site = db.execute(select(Site).where(Site.name == name)).scalar_one_or_none()
    if site is None:
        site = Site(name=name, crs=crs)
        db.add(site)
    if lon is not None and lat is not None:
        site.geom = WKTElement(f"POINT({lon} {lat})", srid=4326)  # type: ignore[assignment]
    if crs:
        site.crs = crs
    db.flush()
    return site


def get_site(db: Session, site_id: uuid.UUID) -> Site:
    site = db.get(Site, site_id)
    if site is None:
        raise NotFound(f"site {site_id} not found")
    return site


def get_or_create_camera(
    db: Session, *, site: Site, name: str, width: int | None = None, height: int | None = None
) -> Camera:
    cam = db.execute(
        select(Camera).where(Camera.site_id == site.id, Camera.name == name)
    ).scalar_one_or_none()
    if cam is None:
        cam = Camera(
            site_id=site.id, name=name, kind="fixed", image_width=width, image_height=height
        )
        db.add(cam)
        db.flush()
    return cam


def get_camera(db: Session, camera_id: uuid.UUID) -> Camera:
    cam = db.get(Camera, camera_id)
    if cam is None:
        raise NotFound(f"camera {camera_id} not found")
    return cam


def list_sites(db: Session) -> list[dict[str, Any]]:
    counts = dict(db.execute(select(Job.site_id, func.count(Job.id)).group_by(Job.site_id)).all())
    out = []
    for site in db.execute(select(Site).order_by(Site.created_at)).scalars():
        point = to_shape(site.geom) if site.geom is not None else None
        out.append(
            {
                "id": site.id,
                "name": site.name,
                "lon": point.x if point is not None else None,
                "lat": point.y if point is not None else None,
                "crs": site.crs,
                "cameras": [{"id": c.id, "name": c.name} for c in site.cameras],
                "job_count": counts.get(site.id, 0),
            }
        )
    return out
