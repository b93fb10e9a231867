"""Vehicle counts per scanline and time interval of a finished job (a turning-movement count).

The rule is ``simt process``'s ``counts.csv`` (:mod:`simt_api.counting`): a vehicle counts once,
in the interval holding its last time on the scanline; every scanline of the job gets a row for
every interval, zeros included. Here the grouping runs in PostGIS on the stored tracks.
"""

from __future__ import annotations

import uuid
from dataclasses import asdict
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from simt_api import counting
from simt_api.models import Job, Track
from simt_api.services import jobs as jobs_service


def _scanlines(job: Job, names: list[str]) -> list[tuple[str, str | None]]:
    """The job's scanlines in upload order (from its parameters), then any other track's."""
    doc = (job.params or {}).get("scanlines") or {}
    items = doc.get("scanlines", []) if isinstance(doc, dict) else []
    out: dict[str, str | None] = {}
    for s in items:
        if isinstance(s, dict) and isinstance(s.get("id"), str):
            mv = s.get("movement")
            out.setdefault(s["id"], mv if isinstance(mv, str) else None)
    for n in names:
        out.setdefault(n, None)
    return list(out.items())


def job_counts(db: Session, job_id: uuid.UUID, bin_s: float) -> dict[str, Any]:
    """``{job, bin_s, duration_s, rows: [{scanline_id, movement, bin_start_s, bin_end_s, vehicles}]}``.

    Raises
    ------
    NotFound
        No such job.
    Conflict
        The job has not succeeded (its tracks are not final).
    """
    job = jobs_service.get_succeeded(db, job_id, "counts")
    summary = job.summary or {}
    fps = float(summary.get("fps") or 0.0)
    duration = float(summary.get("frames") or 0) / fps if fps > 0 else 0.0
    n = counting.n_bins(duration, bin_s)  # bin_s is checked by the router
    k = func.least(func.greatest(func.floor(Track.t_end / bin_s), 0), n - 1)
    grouped = db.execute(
        select(Track.scanline_name, k.label("k"), func.count())
        .where(Track.job_id == job_id)
        .group_by(Track.scanline_name, "k")
    ).all()
    counts = {(name, int(b)): int(c) for name, b, c in grouped}
    scanlines = _scanlines(job, sorted({name for name, _ in counts}))
    rows = [asdict(r) for r in counting.count_rows(scanlines, counts, duration, bin_s)]
    return {"job": str(job_id), "bin_s": bin_s, "duration_s": duration, "rows": rows}


def counts_csv(result: dict[str, Any]) -> str:
    """The rows of :func:`job_counts` as ``counts.csv`` text (the columns of ``simt process``)."""
    return counting.counts_csv(counting.CountRow(**r) for r in result["rows"])
