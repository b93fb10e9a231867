"""One row per vehicle of a finished job: the ``vehicles.csv`` of ``simt process`` from PostGIS.

The worker computes each track's vehicle summary with ``pipeline.vehicles`` (the rule of
``simt evaluate`` for entry and exit times) and stores it with the track (migration 0003); this
module only reads it back, in the order and columns of ``vehicles.csv``.
"""

from __future__ import annotations

import csv
import io
import uuid
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from simt_api.models import Track
from simt_api.services import jobs as jobs_service
from simt_api.services.tracks import csv_cell

#: the columns of ``vehicles.csv``; the world ones are filled only for georeferenced jobs
COLUMNS = (
    "track_id", "scanline_id", "movement", "first_time_s", "last_time_s", "entry_time_s",
    "exit_time_s", "travel_time_s", "progress_px", "measured_frac", "distance_m",
    "mean_speed_mps", "max_speed_mps",
)  # fmt: skip


def job_vehicles(
    db: Session, job_id: uuid.UUID, scanline: str | None = None
) -> list[dict[str, Any]]:
    """The job's vehicles, ordered by first time (then id), as :data:`COLUMNS` dicts
    (``NotFound`` / ``Conflict`` as :func:`simt_api.services.jobs.get_succeeded`)."""
    jobs_service.get_succeeded(db, job_id, "vehicles")
    q = select(Track).where(Track.job_id == job_id)
    if scanline is not None:
        q = q.where(Track.scanline_name == scanline)
    rows = db.execute(q.order_by(Track.t_start, Track.id)).scalars()
    return [
        {
            "track_id": str(t.id),
            "scanline_id": t.scanline_name,
            "movement": t.movement,
            "first_time_s": t.t_start,
            "last_time_s": t.t_end,
            "entry_time_s": t.entry_time_s,
            "exit_time_s": t.exit_time_s,
            "travel_time_s": t.travel_time_s,
            "progress_px": t.progress_px,
            "measured_frac": t.measured_frac,
            "distance_m": t.distance_m,
            "mean_speed_mps": t.mean_speed_mps,
            "max_speed_mps": t.max_speed_mps,
        }
        for t in rows
    ]


def vehicles_csv(rows: list[dict[str, Any]]) -> str:
    """Rows of :func:`job_vehicles` as CSV text (header :data:`COLUMNS`; numbers as in the
    trajectories export, :func:`simt_api.services.tracks.csv_cell`)."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(COLUMNS)
    wr.writerows([csv_cell(r[k]) for k in COLUMNS] for r in rows)
    return buf.getvalue()
