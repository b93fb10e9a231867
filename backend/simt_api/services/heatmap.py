"""Speed and traffic heatmaps of a finished job: its track points binned in square cells.

Georeferenced jobs are binned on the ground, in cells of ``cell`` metres of a local
equirectangular plane around the job's south-west corner (``x = (lon − lon0)·m_lon``,
``y = (lat − lat0)·m_lat``, with WGS 84's metres per degree at ``lat0``; across an
intersection the plane is exact to millimetres). Jobs without a geometry are binned in image
pixels (``u``, ``v``). Per cell: the vehicles that drove through it, their points
(``samples``) and the vehicle-seconds spent in it (``dwell_s``: samples / fps, where queues
show up), and the mean and 85th-percentile speed (the traffic engineer's design speed) of the
points that have one. All the binning is one PostGIS query.
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Sequence
from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from simt_api.errors import BadInput
from simt_api.services import jobs as jobs_service

#: the most cells one answer may hold (a finer cell over a large job is refused)
MAX_CELLS = 200_000

_GEO_SQL = "SELECT EXISTS (SELECT 1 FROM tracks WHERE job_id = :job AND geom IS NOT NULL)"

_EXTENT_SQL = """
SELECT min(ST_X(p.geom)) AS lon0, min(ST_Y(p.geom)) AS lat0,
       max(ST_X(p.geom)) AS lon1, max(ST_Y(p.geom)) AS lat1,
       min(p.u) AS u0, min(p.v) AS v0, max(p.u) AS u1, max(p.v) AS v1
FROM track_points p JOIN tracks t ON t.id = p.track_id
WHERE p.job_id = :job {where}
"""

_CELLS_SQL = """
WITH pts AS (
  SELECT p.track_id, p.speed_mps,
         floor(({x} - :x0) * :mx / :cell)::bigint AS i,
         floor(({y} - :y0) * :my / :cell)::bigint AS j
  FROM track_points p JOIN tracks t ON t.id = p.track_id
  WHERE p.job_id = :job {where}
)
SELECT i, j, count(*) AS samples, count(DISTINCT track_id) AS vehicles,
       avg(speed_mps) AS mean_speed,
       percentile_cont(0.85) WITHIN GROUP (ORDER BY speed_mps) AS p85_speed
FROM pts GROUP BY i, j ORDER BY j, i
"""


def metres_per_degree(lat: float) -> tuple[float, float]:
    """WGS 84 metres per degree of longitude and of latitude at latitude ``lat`` (degrees)."""
    p = math.radians(lat)
    m_lat = 111132.92 - 559.82 * math.cos(2 * p) + 1.175 * math.cos(4 * p)
    m_lon = 111412.84 * math.cos(p) - 93.5 * math.cos(3 * p)
    return m_lon, m_lat


def job_heatmap(
    db: Session,
    job_id: uuid.UUID,
    *,
    cell: float | None = None,
    scanline: str | Sequence[str] | None = None,
    t0: float | None = None,
    t1: float | None = None,
    measured_only: bool = False,
) -> dict[str, Any]:
    """The job's points binned in square cells, as a GeoJSON FeatureCollection.

    Parameters
    ----------
    cell : float, optional
        Cell size: metres for a georeferenced job (default 2), image pixels otherwise
        (default 8).
    scanline, t0, t1 : optional
        Only this scanline's (or these scanlines') tracks, only points from ``t0`` to ``t1``
        seconds.
    measured_only : bool
        Only points whose front was measured on the STmap (not bridged or extrapolated).

    Returns
    -------
    dict
        ``mode`` ("geo" or "pixel"), ``cell`` and ``cell_units`` ("m" or "px"), ``fps``,
        ``origin`` (the grid's corner: the points' smallest lon, lat or u, v; cell ``i, j``
        spans ``origin + [i, i + 1] · cell`` in the plane), and one feature per non-empty cell: a lon/lat polygon (geo) or ``geometry`` null and
        ``properties.pixel_polygon`` (pixel), with ``i, j, samples, vehicles, dwell_s,
        mean_speed_mps, p85_speed_mps``.

    Raises
    ------
    NotFound, Conflict
        As :func:`simt_api.services.jobs.get_succeeded`.
    BadInput
        ``t0`` after ``t1``, or a cell so small the answer would exceed :data:`MAX_CELLS`.
    """
    job = jobs_service.get_succeeded(db, job_id, "heatmap")
    if t0 is not None and t1 is not None and t0 > t1:
        raise BadInput(f"t0 ({t0}) must not be after t1 ({t1})")
    where: list[str] = []
    params: dict[str, Any] = {"job": job_id}
    if scanline is not None:
        names = [scanline] if isinstance(scanline, str) else list(scanline)
        where.append("t.scanline_name = ANY(:scanlines)")
        params["scanlines"] = names
    if t0 is not None:
        where.append("p.t >= :t0")
        params["t0"] = t0
    if t1 is not None:
        where.append("p.t <= :t1")
        params["t1"] = t1
    if measured_only:
        where.append("p.measured IS TRUE")
    clause = "".join(f" AND {w}" for w in where)
    # the job's mode, whatever the filters keep (an empty answer keeps its units)
    geo = bool(db.execute(text(_GEO_SQL), {"job": job_id}).scalar())
    if geo:
        clause += " AND p.geom IS NOT NULL"
    ext = db.execute(text(_EXTENT_SQL.format(where=clause)), params).mappings().one()
    size = float(cell) if cell is not None else (2.0 if geo else 8.0)
    fps = (job.summary or {}).get("fps")
    fps = float(fps) if isinstance(fps, int | float) and fps > 0 else None
    out: dict[str, Any] = {
        "type": "FeatureCollection",
        "job_id": str(job_id),
        "mode": "geo" if geo else "pixel",
        "cell": size,
        "cell_units": "m" if geo else "px",
        "fps": fps,
        "origin": None,
        "features": [],
    }
    if ext["u0"] is None:  # no points (a job without tracks, or filtered out)
        return out
    if geo:
        x0, y0 = float(ext["lon0"]), float(ext["lat0"])
        mx, my = metres_per_degree(y0)
        span = ((float(ext["lon1"]) - x0) * mx, (float(ext["lat1"]) - y0) * my)
        cols = {"x": "ST_X(p.geom)", "y": "ST_Y(p.geom)"}
    else:
        x0, y0, mx, my = float(ext["u0"]), float(ext["v0"]), 1.0, 1.0
        span = (float(ext["u1"]) - x0, float(ext["v1"]) - y0)
        cols = {"x": "p.u", "y": "p.v"}
    n_cells = (math.floor(span[0] / size) + 1) * (math.floor(span[1] / size) + 1)
    if n_cells > MAX_CELLS:
        raise BadInput(
            f"cell {size:g} {out['cell_units']} is too small for this job: up to {n_cells} "
            f"cells, at most {MAX_CELLS}; use a larger cell"
        )
    out["origin"] = [x0, y0]
    params.update(x0=x0, y0=y0, mx=mx, my=my, cell=size)
    sql = _CELLS_SQL.format(where=clause, **cols)
    for r in db.execute(text(sql), params).mappings():
        i, j = int(r["i"]), int(r["j"])
        ring = [
            [x0 + a * size / mx, y0 + b * size / my]
            for a, b in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1), (i, j))
        ]
        props: dict[str, Any] = {
            "i": i,
            "j": j,
            "samples": int(r["samples"]),
            "vehicles": int(r["vehicles"]),
            "dwell_s": None if fps is None else int(r["samples"]) / fps,
            "mean_speed_mps": None if r["mean_speed"] is None else float(r["mean_speed"]),
            "p85_speed_mps": None if r["p85_speed"] is None else float(r["p85_speed"]),
        }
        feature: dict[str, Any] = {"type": "Feature", "id": f"{i},{j}", "properties": props}
        if geo:
            feature["geometry"] = {"type": "Polygon", "coordinates": [ring]}
        else:
            feature["geometry"] = None
            props["pixel_polygon"] = ring
        out["features"].append(feature)
    return out
