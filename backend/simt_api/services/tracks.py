"""Tracks and track points in PostGIS: the write of a finished job, and the queries apps use."""

from __future__ import annotations

import math
import uuid
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Protocol

from sqlalchemy import delete, insert, select, text
from sqlalchemy.orm import Session

from simt_api.errors import BadInput, NotFound
from simt_api.models import Scanline, Track, TrackPoint


class TrackLike(Protocol):
    """What the worker hands over per vehicle (``jobs.process.TrackResult``)."""

    # 1-D arrays or sequences of equal length (numpy arrays in practice; the API must not need numpy)
    @property
    def track_id(self) -> str: ...
    @property
    def scanline_id(self) -> str: ...
    @property
    def frame(self) -> Any: ...
    @property
    def time_s(self) -> Any: ...
    @property
    def s_px(self) -> Any: ...
    @property
    def u(self) -> Any: ...
    @property
    def v(self) -> Any: ...
    @property
    def world(self) -> Any: ...
    @property
    def measured(self) -> Any: ...  # per frame bool, or None when unknown


#: per-vehicle values stored with each track (``vehicles.csv`` columns; migration 0003)
VEHICLE_FIELDS = (
    "entry_time_s",
    "exit_time_s",
    "travel_time_s",
    "progress_px",
    "measured_frac",
    "distance_m",
    "max_speed_mps",
)


def _f(x: Any) -> float | None:
    x = float(x)
    return None if math.isnan(x) or math.isinf(x) else x


def _opt(x: Any) -> float | None:
    return None if x is None else _f(x)


def _linestring(xs: Iterable[float], ys: Iterable[float], srid: int) -> str | None:
    pts = [(x, y) for x, y in zip(xs, ys, strict=True) if math.isfinite(x) and math.isfinite(y)]
    if len(pts) < 2:
        return None
    return f"SRID={srid};LINESTRING(" + ",".join(f"{x:.9f} {y:.9f}" for x, y in pts) + ")"


def _track_uuid(track_id: str) -> uuid.UUID:
    """The worker's random id if it is a UUID, else a fresh random one (never derived from video)."""
    try:
        return uuid.UUID(hex=str(track_id))
    except ValueError:
        return uuid.uuid4()


def replace_job_tracks(
    db: Session,
    *,
    job_id: uuid.UUID,
    camera_id: uuid.UUID,
    tracks: Sequence[TrackLike],
    movements: dict[str, str | None],
    vehicles: Mapping[str, Mapping[str, Any]] | None = None,
) -> int:
    """Delete whatever a previous attempt of this job wrote, then insert ``tracks``.

    ``vehicles`` maps a track id to its vehicle summary (the worker's ``pipeline.vehicles``
    rows: :data:`VEHICLE_FIELDS` are stored with the track).

    Runs inside the caller's transaction together with the job's state change, so readers see
    either no results or all of them, never a half-written set.
    """
    db.execute(delete(Track).where(Track.job_id == job_id))
    scanline_ids = dict(
        db.execute(select(Scanline.name, Scanline.id).where(Scanline.camera_id == camera_id)).all()
    )
    track_rows: list[dict[str, Any]] = []
    point_rows: list[dict[str, Any]] = []
    for tr in tracks:
        n = len(tr.frame)
        if n < 2:
            continue
        tid = _track_uuid(tr.track_id)
        world = tr.world
        lon = list(world["lon"]) if world else None
        lat = list(world["lat"]) if world else None
        speed = [_f(s) for s in world["speed_mps"]] if world else None
        accel = [_f(a) for a in world["accel_mps2"]] if world else None
        meas = [bool(m) for m in tr.measured] if tr.measured is not None else None
        finite_speeds = [s for s in speed or [] if s is not None]
        track_rows.append(
            {
                "id": tid,
                "job_id": job_id,
                "scanline_id": scanline_ids.get(tr.scanline_id),
                "scanline_name": tr.scanline_id,
                "movement": movements.get(tr.scanline_id),
                "t_start": float(tr.time_s[0]),
                "t_end": float(tr.time_s[-1]),
                "n_points": n,
                "mean_speed_mps": (sum(finite_speeds) / len(finite_speeds))
                if finite_speeds
                else None,
                "geom": _linestring(lon, lat, 4326) if lon and lat else None,
                "pixel_geom": _linestring(map(float, tr.u), map(float, tr.v), 0),
                **{k: _opt((vehicles or {}).get(tr.track_id, {}).get(k)) for k in VEHICLE_FIELDS},
            }
        )
        for i in range(n):
            geom = None
            if lon is not None and lat is not None:
                x, y = float(lon[i]), float(lat[i])
                if math.isfinite(x) and math.isfinite(y):
                    geom = f"SRID=4326;POINT({x:.9f} {y:.9f})"
            point_rows.append(
                {
                    "track_id": tid,
                    "job_id": job_id,
                    "frame": int(tr.frame[i]),
                    "t": float(tr.time_s[i]),
                    "s_px": float(tr.s_px[i]),
                    "u": float(tr.u[i]),
                    "v": float(tr.v[i]),
                    "geom": geom,
                    "speed_mps": speed[i] if speed else None,
                    "accel_mps2": accel[i] if accel else None,
                    "measured": meas[i] if meas else None,
                }
            )
    if track_rows:
        db.execute(insert(Track), track_rows)
    for start in range(0, len(point_rows), 20_000):
        db.execute(insert(TrackPoint), point_rows[start : start + 20_000])
    return len(track_rows)


def parse_bbox(bbox: str | None) -> tuple[float, float, float, float] | None:
    if bbox is None:
        return None
    try:
        parts = [float(p) for p in bbox.split(",")]
    except ValueError as exc:
        raise BadInput("bbox must be four numbers: minlon,minlat,maxlon,maxlat") from exc
    if len(parts) != 4 or parts[0] > parts[2] or parts[1] > parts[3]:
        raise BadInput("bbox must be four numbers: minlon,minlat,maxlon,maxlat with min <= max")
    return parts[0], parts[1], parts[2], parts[3]


_TRACKS_SQL = """
SELECT t.id, t.job_id, t.scanline_name, t.movement, t.t_start, t.t_end, t.n_points,
       t.mean_speed_mps, t.entry_time_s, t.exit_time_s, t.travel_time_s,
       t.geom IS NOT NULL AS geo,
       array_agg(p.t ORDER BY p.frame) AS times,
       array_agg(p.speed_mps ORDER BY p.frame) AS speeds,
       array_agg(p.measured ORDER BY p.frame) AS measured,
       array_agg(p.s_px ORDER BY p.frame) AS ss,
       array_agg(p.u ORDER BY p.frame) AS us,
       array_agg(p.v ORDER BY p.frame) AS vs,
       array_agg(ST_X(p.geom) ORDER BY p.frame) AS lons,
       array_agg(ST_Y(p.geom) ORDER BY p.frame) AS lats
FROM tracks t JOIN track_points p ON p.track_id = t.id
WHERE t.job_id = :job {where}
GROUP BY t.id
ORDER BY t.t_start, t.id
LIMIT :limit
"""


def tracks_geojson(
    db: Session,
    *,
    job_id: uuid.UUID,
    bbox: tuple[float, float, float, float] | None = None,
    t0: float | None = None,
    t1: float | None = None,
    scanline: str | None = None,
    limit: int = 10_000,
) -> dict[str, Any]:
    where = []
    params: dict[str, Any] = {"job": job_id, "limit": limit}
    if bbox is not None:
        where.append("t.geom && ST_MakeEnvelope(:x0, :y0, :x1, :y1, 4326)")
        params.update(x0=bbox[0], y0=bbox[1], x1=bbox[2], y1=bbox[3])
    if t0 is not None:
        where.append("t.t_end >= :t0 AND p.t >= :t0")
        params["t0"] = t0
    if t1 is not None:
        where.append("t.t_start <= :t1 AND p.t <= :t1")
        params["t1"] = t1
    if scanline is not None:
        where.append("t.scanline_name = :scanline")
        params["scanline"] = scanline
    sql = _TRACKS_SQL.format(where="".join(f" AND {w}" for w in where))
    features = []
    for r in db.execute(text(sql), params).mappings():
        times, speeds, us, vs, ss = r["times"], r["speeds"], r["us"], r["vs"], r["ss"]
        measured = r["measured"]
        geometry = None
        if r["geo"]:
            # keep every per-vertex array the same length as the coordinates (TripsLayer needs it)
            keep = [i for i, x in enumerate(r["lons"]) if x is not None]
            times, speeds = [times[i] for i in keep], [speeds[i] for i in keep]
            measured = [measured[i] for i in keep]
            us, vs, ss = [us[i] for i in keep], [vs[i] for i in keep], [ss[i] for i in keep]
            coords = [[r["lons"][i], r["lats"][i]] for i in keep]
            if len(coords) >= 2:
                geometry = {"type": "LineString", "coordinates": coords}
        features.append(
            {
                "type": "Feature",
                "id": str(r["id"]),
                "geometry": geometry,
                "properties": {
                    "track_id": str(r["id"]),
                    "job_id": str(r["job_id"]),
                    "scanline_id": r["scanline_name"],
                    "movement": r["movement"],
                    "t_start": r["t_start"],
                    "t_end": r["t_end"],
                    "n_points": r["n_points"],
                    "mean_speed_mps": r["mean_speed_mps"],
                    # when the front reached the scanline's first / last point (None: not in
                    # the clip, lost, or stored before migration 0003)
                    "entry_time_s": r["entry_time_s"],
                    "exit_time_s": r["exit_time_s"],
                    "travel_time_s": r["travel_time_s"],
                    "times": times,
                    "speeds": speeds,
                    # per vertex: the front was measured on the STmap (False: bridged through
                    # an occlusion or extrapolated to an end point; None: not recorded)
                    "measured": measured,
                    "pixel_path": [[u, v] for u, v in zip(us, vs, strict=True)],
                    # per vertex: the front's distance along the scanline from its first
                    # point, in pixels (the STmap's row; a time-space diagram's ordinate)
                    "s_px": ss,
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def track_points(db: Session, track_id: uuid.UUID) -> list[dict[str, Any]]:
    if db.get(Track, track_id) is None:
        raise NotFound(f"track {track_id} not found")
    rows = db.execute(
        select(
            TrackPoint.frame,
            TrackPoint.t,
            TrackPoint.s_px,
            TrackPoint.u,
            TrackPoint.v,
            TrackPoint.geom.ST_X().label("lon"),
            TrackPoint.geom.ST_Y().label("lat"),
            TrackPoint.speed_mps,
            TrackPoint.accel_mps2,
            TrackPoint.measured,
        )
        .where(TrackPoint.track_id == track_id)
        .order_by(TrackPoint.frame)
    ).mappings()
    return [
        {
            "frame": r["frame"],
            "time_s": r["t"],
            "s_px": r["s_px"],
            "u": r["u"],
            "v": r["v"],
            "lon": r["lon"],
            "lat": r["lat"],
            "speed_mps": r["speed_mps"],
            "accel_mps2": r["accel_mps2"],
            "measured": r["measured"],
        }
        for r in rows
    ]


CSV_COLUMNS = (
    "track_id", "scanline_id", "frame", "time_s", "s_px", "u", "v", "lon", "lat", "speed_mps", "accel_mps2",
    "measured",
)  # fmt: skip


def csv_cell(x: Any) -> str:
    """A CSV cell of an export: empty for None and non-finite numbers, floats to 9 digits."""
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.9g}" if math.isfinite(x) else ""
    return str(x)


def iter_points_csv(db: Session, job_id: uuid.UUID, *, batch: int = 5000) -> Iterable[str]:
    """A job's trajectories as CSV, one row per vehicle per frame (the `simt process` columns).

    Streams from a server-side cursor, so an export never holds the whole job in memory.
    """
    yield ",".join(CSV_COLUMNS) + "\n"
    rows = db.execute(
        text(
            "SELECT p.track_id, t.scanline_name, p.frame, p.t, p.s_px, p.u, p.v, ST_X(p.geom), ST_Y(p.geom), "
            "p.speed_mps, p.accel_mps2, CASE WHEN p.measured THEN 1 WHEN NOT p.measured THEN 0 END "
            "FROM track_points p JOIN tracks t ON t.id = p.track_id "
            "WHERE p.job_id = :job ORDER BY t.t_start, p.track_id, p.frame"
        ).execution_options(yield_per=batch),
        {"job": job_id},
    )
    out: list[str] = []
    for r in rows:
        out.append(",".join(csv_cell(x) for x in r) + "\n")
        if len(out) >= batch:
            yield "".join(out)
            out.clear()
    if out:
        yield "".join(out)
