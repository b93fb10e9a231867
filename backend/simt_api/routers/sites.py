from __future__ import annotations

from typing import Any

from fastapi import APIRouter, status

from simt_api.deps import DB
from simt_api.schemas import SiteIn, SiteOut
from simt_api.services import sites as sites_service

router = APIRouter(prefix="/sites", tags=["sites"])


@router.get("", response_model=list[SiteOut], operation_id="sites-list")
def list_sites(db: DB) -> list[dict[str, Any]]:
    return sites_service.list_sites(db)


@router.post(
    "", response_model=SiteOut, status_code=status.HTTP_201_CREATED, operation_id="sites-create"
)
def create_site(body: SiteIn, db: DB) -> dict[str, Any]:
    site = sites_service.get_or_create_site(
        db, name=body.name, lon=body.lon, lat=body.lat, crs=body.crs
    )
    return next(s for s in sites_service.list_sites(db) if s["id"] == site.id)
