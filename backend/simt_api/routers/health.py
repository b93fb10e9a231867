from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import text

from simt_api.deps import DB
from simt_api.queue import producer
from simt_api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health, operation_id="health-get")
def health(db: DB) -> Health:
    db_ok = db.execute(text("SELECT 1")).scalar() == 1
    try:
        with producer().connection_for_write() as conn:
            conn.ensure_connection(max_retries=1, timeout=2)
        broker_ok = True
    except Exception:
        broker_ok = False
    return Health(status="ok" if db_ok and broker_ok else "degraded", db=db_ok, broker=broker_ok)
