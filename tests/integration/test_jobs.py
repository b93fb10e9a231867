"""Jobs end to end with a real Celery worker over a real Redis, results in a real PostGIS."""

from __future__ import annotations

import itertools

import pytest
from sqlalchemy import func, select, text

from helpers import finished, upload_scene, wait_job

pytestmark = pytest.mark.integration


def _db_counts(job_id: str) -> tuple[int, int]:
    from simt_api.db import session_scope
    from simt_api.models import Track, TrackPoint

    with session_scope() as db:
        n_tracks = db.execute(
            select(func.count(Track.id)).where(Track.job_id == job_id)
        ).scalar_one()
        n_points = db.execute(
            select(func.count(TrackPoint.id)).where(TrackPoint.job_id == job_id)
        ).scalar_one()
    return int(n_tracks), int(n_points)


def test_job_runs_to_success_with_progress(finished_job):
    job, seen = finished_job
    assert job["state"] == "succeeded", job["error"]
    assert job["progress"] == 1.0 and job["stage"] == "done"
    assert job["track_count"] > 0
    progress = {s["progress"] for s in seen}
    assert len(progress) >= 3, seen
    assert job["started_at"] and job["finished_at"]
    # calibrated: the ground resolution at each scanline's ends, and a warning for each
    # scanline whose first point is coarse
    summary = job["summary"]
    res = summary["resolution"]
    assert res and all(0 < r["entry_m_per_px"] < 5 and 0 < r["exit_m_per_px"] < 5 for r in res.values())
    coarse = {w["scanline_id"] for w in summary["warnings"] if w["code"] == "coarse_entry"}
    assert coarse == {sid for sid, r in res.items() if r["entry_m_per_px"] >= 0.3}


def test_tracks_are_georeferenced_geojson_in_postgis(api_client, finished_job, demo_scene):
    job, _ = finished_job
    fc = api_client.get(f"/api/v1/tracks?job={job['id']}").json()
    assert fc["type"] == "FeatureCollection"
    feats = fc["features"]
    assert len(feats) == job["track_count"]
    import json

    calib = json.loads((demo_scene / "camera.json").read_text())
    from pyproj import Transformer

    lon0, lat0 = Transformer.from_crs(calib["crs"], "EPSG:4326", always_xy=True).transform(
        *calib["origin"][:2]
    )
    for f in feats:
        coords = f["geometry"]["coordinates"]
        assert len(coords) == len(f["properties"]["times"]) == len(f["properties"]["pixel_path"])
        measured = f["properties"]["measured"]
        assert len(measured) == len(coords) and all(isinstance(m, bool) for m in measured)
        # the distance along the scanline per vertex, never going back
        s_px = f["properties"]["s_px"]
        assert len(s_px) == len(coords) and all(b >= a - 1e-6 for a, b in itertools.pairwise(s_px))
        # every vehicle is within a few hundred metres of the site origin
        for lon, lat in coords[:: max(1, len(coords) // 5)]:
            assert abs(lon - lon0) < 0.005 and abs(lat - lat0) < 0.005
        times = f["properties"]["times"]
        assert times == sorted(times)

    # the bbox filter is a PostGIS query: an empty box far away finds nothing, the site's box finds all
    assert api_client.get(f"/api/v1/tracks?job={job['id']}&bbox=0,0,1,1").json()["features"] == []
    box = f"{lon0 - 0.01},{lat0 - 0.01},{lon0 + 0.01},{lat0 + 0.01}"
    assert len(
        api_client.get(f"/api/v1/tracks?job={job['id']}&bbox={box}").json()["features"]
    ) == len(feats)
    assert api_client.get(f"/api/v1/tracks?job={job['id']}&bbox=1,2,3").status_code == 422

    pts = api_client.get(f"/api/v1/tracks/{feats[0]['id']}/points").json()
    assert len(pts) == feats[0]["properties"]["n_points"]
    assert all(isinstance(p["measured"], bool) for p in pts)
    assert all(p["lon"] is not None and p["speed_mps"] is not None for p in pts)
    # the map's per-vertex flags are the stored points' own
    assert [p["measured"] for p in pts] == feats[0]["properties"]["measured"]


def test_counts_per_scanline_and_interval(api_client, finished_job, demo_scene):
    import json
    import math

    job, _ = finished_job
    bin_s = 10.0
    res = api_client.get(f"/api/v1/counts?job={job['id']}&bin_s={bin_s}")
    assert res.status_code == 200, res.text
    body = res.json()
    duration = job["summary"]["frames"] / job["summary"]["fps"]
    assert body["duration_s"] == pytest.approx(duration)
    n_bins = math.ceil(duration / bin_s)
    rows = body["rows"]
    # every scanline of the upload, in its order, zeros included
    ids = [s["id"] for s in json.loads((demo_scene / "scanlines.json").read_text())["scanlines"]]
    assert [r["scanline_id"] for r in rows[::n_bins]] == ids
    assert len(rows) == len(ids) * n_bins
    # each stored track once, in the interval holding its last time on the scanline
    feats = api_client.get(f"/api/v1/tracks?job={job['id']}").json()["features"]
    expect: dict[tuple[str, int], int] = {}
    for f in feats:
        k = min(n_bins - 1, math.floor(f["properties"]["t_end"] / bin_s))
        key = (f["properties"]["scanline_id"], k)
        expect[key] = expect.get(key, 0) + 1
    got = {(r["scanline_id"], round(r["bin_start_s"] / bin_s)): r["vehicles"] for r in rows}
    assert {k: v for k, v in got.items() if v} == expect
    assert sum(got.values()) == job["track_count"]
    assert rows[n_bins - 1]["bin_end_s"] == pytest.approx(duration)
    # the same as CSV, with simt process's columns
    csv_res = api_client.get(f"/api/v1/counts.csv?job={job['id']}&bin_s={bin_s}")
    assert csv_res.status_code == 200 and csv_res.headers["content-type"].startswith("text/csv")
    lines = csv_res.text.strip().splitlines()
    assert lines[0] == "scanline_id,movement,bin_start_s,bin_end_s,vehicles"
    assert [int(x.rsplit(",", 1)[1]) for x in lines[1:]] == [r["vehicles"] for r in rows]
    # default: 15-minute intervals, one per scanline for a 40 s clip
    whole = api_client.get(f"/api/v1/counts?job={job['id']}").json()
    assert [r["vehicles"] for r in whole["rows"]] == [
        sum(r["vehicles"] for r in rows if r["scanline_id"] == i) for i in ids
    ]
    # bad input: a clear 4xx
    assert api_client.get(f"/api/v1/counts?job={job['id']}&bin_s=0").status_code == 422
    assert api_client.get(f"/api/v1/counts?job={job['id']}&bin_s=abc").status_code == 422
    missing = api_client.get("/api/v1/counts?job=00000000-0000-4000-8000-000000000000")
    assert missing.status_code == 404


def test_a_live_stream_is_recorded_and_processed(api_client, worker, demo_scene):
    """A worker reads duration_s of a TCP stream (ffmpeg serving the demo clip) and processes it."""
    import json

    from services import tcp_stream
    from simt_api.db import session_scope
    from simt_api.models import Job, VideoSource

    with tcp_stream(demo_scene / "video.mp4") as stream:
        body = {
            "url": stream.replace("tcp://", "tcp://viewer:secret@"),
            "duration_s": 20,
            "site_name": "Stream site",
            "camera_name": "live",
            "scanlines": json.loads((demo_scene / "scanlines.json").read_text()),
            "calibration": json.loads((demo_scene / "camera.json").read_text()),
        }
        r = api_client.post("/api/v1/streams", json=body)
        assert r.status_code == 202, r.text
        out = r.json()
        assert out["video"]["filename"] == stream  # no credentials shown
        job, _ = wait_job(api_client, out["job"]["id"], until=finished, timeout=180)
    assert job["state"] == "succeeded", job["error"]
    assert job["summary"]["stopped"] == "max_frames" and job["summary"]["frames"] == 600
    assert job["track_count"] > 0
    n_tracks, n_points = _db_counts(job["id"])
    assert n_tracks == job["track_count"] and n_points > 0
    with session_scope() as db:
        row = db.get(Job, job["id"])
        assert row is not None and "secret" not in json.dumps(row.params)
        video = db.get(VideoSource, job["video_id"])
        assert video is not None and video.storage_key is None and video.frames == 600


def test_stream_requests_are_checked(api_client, demo_scene):
    import json

    base = {"duration_s": 10, "site_name": "Stream site",
            "scanlines": json.loads((demo_scene / "scanlines.json").read_text())}  # fmt: skip
    for url in ("file:///etc/passwd", "/data/video.mp4", "-", "pipe:0", "concat:a|b"):
        r = api_client.post("/api/v1/streams", json={**base, "url": url})
        assert r.status_code == 422, (url, r.text)
        assert "url must start with" in r.text
    for d in (0, -5, 10 * 3600):
        r = api_client.post("/api/v1/streams", json={**base, "url": "rtsp://cam/1", "duration_s": d})
        assert r.status_code == 422


def test_an_unreachable_stream_fails_with_the_reason(api_client, worker, demo_scene):
    import json

    from services import free_port

    body = {"url": f"tcp://127.0.0.1:{free_port()}", "duration_s": 5, "site_name": "Stream site",
            "scanlines": json.loads((demo_scene / "scanlines.json").read_text())}  # fmt: skip
    r = api_client.post("/api/v1/streams", json=body)
    assert r.status_code == 202, r.text
    job, _ = wait_job(api_client, r.json()["job"]["id"], until=finished, timeout=120)
    assert job["state"] == "failed" and "cannot open stream" in (job["error"] or "")

    # with credentials: they are in no message and no stored parameter
    body["url"] = f"tcp://viewer:secret@127.0.0.1:{free_port()}"
    r = api_client.post("/api/v1/streams", json=body)
    job, _ = wait_job(api_client, r.json()["job"]["id"], until=finished, timeout=120)
    assert job["state"] == "failed" and "secret" not in (job["error"] or "")
    from simt_api.db import session_scope
    from simt_api.models import Job

    with session_scope() as db:
        row = db.get(Job, job["id"])
        assert row is not None and "secret" not in json.dumps(row.params)


def test_raw_video_is_purged_after_processing(finished_job):
    from simt_api.db import session_scope
    from simt_api.models import VideoSource

    job, _ = finished_job
    with session_scope() as db:
        video = db.get(VideoSource, job["video_id"])
        assert video is not None and video.storage_key is None and video.purged_at is not None
        assert video.frames and video.fps


def test_bad_video_fails_with_a_clear_reason(api_client, worker, tmp_path):
    junk = tmp_path / "video.mp4"
    junk.write_bytes(
        b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 40
    )  # an MP4 header, then garbage
    scene = tmp_path
    (scene / "scanlines.json").write_text(
        '{"scanlines": [{"id": "a", "points": [[1, 1], [50, 50]]}]}'
    )
    out = upload_scene(api_client, scene, site="Junk site", calibrated=False)
    job, _ = wait_job(api_client, out["job"]["id"], until=finished, timeout=120)
    assert job["state"] == "failed"
    assert job["error"] and "video" in job["error"].lower()
    assert job["track_count"] == 0
    # no counts for a job that did not succeed: 409 with the reason
    res = api_client.get(f"/api/v1/counts?job={job['id']}")
    assert res.status_code == 409 and "failed" in res.text


def test_killed_worker_job_is_retried_to_success_without_duplicates(
    api_client, demo_scene, workers, finished_job
):
    """SIGKILL the worker (main process and pool) mid-job; a new worker finishes it, once."""
    reference, _ = finished_job
    out = upload_scene(api_client, demo_scene, site="Crash site")
    job_id = out["job"]["id"]
    running, _ = wait_job(
        api_client,
        job_id,
        until=lambda j: j["state"] == "running" and 0 < j["progress"] < 0.8,
        poll=0.05,
    )
    worker_killed = running["attempts"]
    for w in workers.running():  # SIGKILL every worker: no graceful hand-back of the message
        w.kill()
    mid = api_client.get(f"/api/v1/jobs/{job_id}").json()
    assert (
        mid["state"] == "running" and mid["track_count"] == 0
    )  # nothing half-written shows as done
    assert _db_counts(job_id) == (0, 0)

    workers.start()  # a fresh worker: its reaper sees the stale heartbeat and re-queues the job
    job, seen = wait_job(api_client, job_id, until=finished, timeout=300)
    assert job["state"] == "succeeded", job["error"]
    assert job["attempts"] == worker_killed + 1
    # it went back to the queue: seen queued, or (the fresh worker may take it between two
    # polls) running again with the reaper's note, which stays until the attempt succeeds
    assert any(
        s["state"] == "queued" or "re-queued" in (s.get("error") or "") for s in seen
    ), seen
    n_tracks, n_points = _db_counts(job_id)
    assert n_tracks == job["track_count"] == reference["track_count"]
    ref_tracks, ref_points = _db_counts(reference["id"])
    assert (n_tracks, n_points) == (ref_tracks, ref_points)
    from simt_api.db import session_scope

    with session_scope() as db:
        dup = db.execute(
            text(
                "SELECT count(*) FROM (SELECT track_id, frame FROM track_points WHERE job_id = :j "
                "GROUP BY track_id, frame HAVING count(*) > 1) d"
            ),
            {"j": job_id},
        ).scalar_one()
    assert dup == 0


def test_killed_pool_process_is_redelivered_and_taken_over(api_client, demo_scene, workers, finished_job):
    """SIGKILL only the pool process running the task: Celery re-delivers it to a new one at once."""
    import os
    import signal

    import psutil

    reference, _ = finished_job
    if not workers.running():
        workers.start()
    out = upload_scene(api_client, demo_scene, site="Pool crash site")
    job_id = out["job"]["id"]
    running, _ = wait_job(
        api_client, job_id, until=lambda j: j["state"] == "running" and 0 < j["progress"] < 0.8, poll=0.05
    )
    children = [c for w in workers.running() for c in psutil.Process(w.proc.pid).children(recursive=True)]
    assert children, "no pool processes found"
    for c in children:
        os.kill(c.pid, signal.SIGKILL)
    job, _ = wait_job(api_client, job_id, until=finished, timeout=300)
    assert job["state"] == "succeeded", job["error"]
    assert job["attempts"] == running["attempts"] + 1
    assert _db_counts(job_id) == _db_counts(reference["id"])


def test_trajectories_download_as_csv(api_client, finished_job):
    import csv
    import io

    job, _ = finished_job
    r = api_client.get(f"/api/v1/tracks.csv?job={job['id']}")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(r.text)))
    n_tracks, n_points = _db_counts(job["id"])
    assert len(rows) == n_points
    assert len({row["track_id"] for row in rows}) == n_tracks
    assert {"track_id", "scanline_id", "frame", "time_s", "s_px", "u", "v", "lon", "lat", "speed_mps"} <= set(rows[0])
    assert all(row["lon"] and row["lat"] for row in rows)
    # measured: 1 where the front was seen on the STmap, 0 where extrapolated or bridged
    assert {row["measured"] for row in rows} <= {"0", "1"}
    assert sum(row["measured"] == "1" for row in rows) >= 0.5 * len(rows)


def test_vehicles_are_the_clis_vehicle_table(api_client, finished_job, demo_scene, tmp_path):
    """GET /api/v1/vehicles serves what `simt process` writes to vehicles.csv for the same clip."""
    import csv
    import subprocess
    import sys

    job, _ = finished_job
    rows = api_client.get(f"/api/v1/vehicles?job={job['id']}").json()
    assert len(rows) == job["track_count"]
    assert rows == sorted(rows, key=lambda r: (r["first_time_s"], r["track_id"]))
    out = tmp_path / "cli"
    subprocess.run(
        [sys.executable, "-m", "simt", "process", str(demo_scene / "video.mp4"), "--scanlines",
         str(demo_scene / "scanlines.json"), "--calibration", str(demo_scene / "camera.json"),
         "--out", str(out), "--no-stmaps", "--quiet"],
        check=True, capture_output=True,
    )  # fmt: skip
    with (out / "vehicles.csv").open(newline="") as fh:
        cli = list(csv.DictReader(fh))

    cols = ("first_time_s", "entry_time_s", "exit_time_s", "travel_time_s", "max_speed_mps")

    def values(r: dict) -> tuple:
        return (r["scanline_id"], *(None if r[k] in (None, "") else float(r[k]) for k in cols))

    def order(v: tuple) -> tuple:  # to a tenth of a second (the CLI rounds), ties by the rest
        return (v[0], *(-1.0 if x is None else round(x, 1) for x in v[1:]))

    api_v, cli_v = sorted(map(values, rows), key=order), sorted(map(values, cli), key=order)
    assert len(api_v) == len(cli_v)
    for a, c in zip(api_v, cli_v, strict=True):  # the CLI's file rounds to a few decimals
        assert a[0] == c[0] and all(
            (x is None and y is None) or (x is not None and y is not None and abs(x - y) < 0.02)
            for x, y in zip(a[1:], c[1:], strict=True)
        ), (a, c)
    # the demo has whole passages, and speeds (it is georeferenced)
    full = [r for r in rows if r["travel_time_s"] is not None]
    assert full and all(abs(r["exit_time_s"] - r["entry_time_s"] - r["travel_time_s"]) < 1e-6 for r in full)
    assert all(r["distance_m"] is not None and r["max_speed_mps"] >= r["mean_speed_mps"] for r in full)
    # the map's GeoJSON carries each track's entry, exit and travel time
    fc = api_client.get(f"/api/v1/tracks?job={job['id']}").json()
    by_id = {r["track_id"]: r for r in rows}
    for f in fc["features"]:
        p = f["properties"]
        v = by_id[p["track_id"]]
        assert (p["entry_time_s"], p["exit_time_s"], p["travel_time_s"]) == (
            v["entry_time_s"], v["exit_time_s"], v["travel_time_s"])  # fmt: skip
    # one scanline; the CSV has the same rows
    sid = rows[0]["scanline_id"]
    one = api_client.get(f"/api/v1/vehicles?job={job['id']}&scanline={sid}").json()
    assert one == [r for r in rows if r["scanline_id"] == sid]
    res = api_client.get(f"/api/v1/vehicles.csv?job={job['id']}")
    assert res.status_code == 200 and res.headers["content-type"].startswith("text/csv")
    table = list(csv.DictReader(res.text.splitlines()))
    assert [r["track_id"] for r in table] == [r["track_id"] for r in rows]
    assert set(table[0]) >= {"entry_time_s", "exit_time_s", "travel_time_s", "measured_frac"}


def test_vehicles_of_an_unfinished_or_unknown_job(api_client):
    import uuid

    assert api_client.get(f"/api/v1/vehicles?job={uuid.uuid4()}").status_code == 404
    assert api_client.get("/api/v1/vehicles?job=nope").status_code == 422


def test_heatmap_bins_the_stored_points(api_client, finished_job):
    """GET /api/v1/heatmap: each cell's vehicles, samples and speeds are those of the job's
    points that fall in it (recomputed here from the tracks' GeoJSON, full precision)."""
    import math
    from collections import defaultdict

    from simt_api.services.heatmap import metres_per_degree

    job, _ = finished_job
    res = api_client.get(f"/api/v1/heatmap?job={job['id']}&cell=3")
    assert res.status_code == 200, res.text
    fc = res.json()
    assert fc["mode"] == "geo" and fc["cell"] == 3.0 and fc["cell_units"] == "m"
    assert fc["fps"] == pytest.approx(job["summary"]["fps"])
    rows = [
        {"track_id": f["id"], "scanline_id": f["properties"]["scanline_id"], "lon": c[0],
         "lat": c[1], "speed_mps": v, "time_s": t, "measured": m}
        for f in api_client.get(f"/api/v1/tracks?job={job['id']}").json()["features"]
        for c, v, t, m in zip(f["geometry"]["coordinates"], f["properties"]["speeds"],
                              f["properties"]["times"], f["properties"]["measured"], strict=True)
    ]  # fmt: skip
    lon0, lat0 = fc["origin"]  # the smallest lon and lat of the points
    assert (lon0, lat0) == (min(r["lon"] for r in rows), min(r["lat"] for r in rows))
    mx, my = metres_per_degree(lat0)
    cells: dict[tuple[int, int], list[tuple[str, float]]] = defaultdict(list)
    for r in rows:
        i = math.floor((r["lon"] - lon0) * mx / 3.0)
        j = math.floor((r["lat"] - lat0) * my / 3.0)
        cells[(i, j)].append((r["track_id"], r["speed_mps"]))
    got = {(f["properties"]["i"], f["properties"]["j"]): f for f in fc["features"]}
    assert sum(f["properties"]["samples"] for f in got.values()) == len(rows)
    # the same cells, up to a point within floating-point rounding of a cell's edge
    assert abs(len(got) - len(cells)) <= 0.02 * len(cells)
    same = [k for k in cells if k in got and got[k]["properties"]["samples"] == len(cells[k])]
    assert len(same) >= 0.97 * len(cells)
    for k in same:
        p, pts = got[k]["properties"], cells[k]
        assert p["vehicles"] == len({t for t, _ in pts})
        assert p["mean_speed_mps"] == pytest.approx(sum(s for _, s in pts) / len(pts), abs=1e-3)
        speeds = sorted(s for _, s in pts)
        # PostgreSQL's percentile_cont: linear between the closest ranks
        pos = 0.85 * (len(speeds) - 1)
        lo = math.floor(pos)
        p85 = speeds[lo] + (speeds[min(lo + 1, len(speeds) - 1)] - speeds[lo]) * (pos - lo)
        assert p["p85_speed_mps"] == pytest.approx(p85, abs=1e-3)
        assert p["dwell_s"] == pytest.approx(len(pts) / fc["fps"])
        # the polygon is the cell: 3 m on a side on the ground
        ring = got[k]["geometry"]["coordinates"][0]
        assert len(ring) == 5 and ring[0] == ring[-1]
        assert (ring[1][0] - ring[0][0]) * mx == pytest.approx(3.0, rel=1e-6)
        assert (ring[2][1] - ring[1][1]) * my == pytest.approx(3.0, rel=1e-6)
    # the busiest cell holds many vehicles: the lanes show
    assert max(f["properties"]["vehicles"] for f in fc["features"]) >= 3
    # filters: one scanline, a time window, measured points only
    sid = rows[0]["scanline_id"]
    one = api_client.get(f"/api/v1/heatmap?job={job['id']}&cell=3&scanline={sid}").json()
    assert sum(f["properties"]["samples"] for f in one["features"]) == sum(
        r["scanline_id"] == sid for r in rows)  # fmt: skip
    ids = sorted({r["scanline_id"] for r in rows})[:2]
    two = api_client.get(f"/api/v1/heatmap?job={job['id']}&scanline={ids[0]}&scanline={ids[1]}").json()
    assert sum(f["properties"]["samples"] for f in two["features"]) == sum(
        r["scanline_id"] in ids for r in rows)  # fmt: skip
    none = api_client.get(f"/api/v1/heatmap?job={job['id']}&scanline=no-such-scanline").json()
    assert none["features"] == [] and none["mode"] == "geo" and none["cell_units"] == "m"
    win = api_client.get(f"/api/v1/heatmap?job={job['id']}&t0=5&t1=10").json()
    assert sum(f["properties"]["samples"] for f in win["features"]) == sum(
        5 <= r["time_s"] <= 10 for r in rows)  # fmt: skip
    meas = api_client.get(f"/api/v1/heatmap?job={job['id']}&measured_only=true").json()
    assert sum(f["properties"]["samples"] for f in meas["features"]) == sum(
        r["measured"] is True for r in rows)  # fmt: skip
    # bad input: a clear 4xx, nothing else
    assert api_client.get(f"/api/v1/heatmap?job={job['id']}&cell=0").status_code == 422
    assert api_client.get(f"/api/v1/heatmap?job={job['id']}&t0=9&t1=1").status_code == 422
    tiny = api_client.get(f"/api/v1/heatmap?job={job['id']}&cell=0.001")
    assert tiny.status_code == 422 and "too small" in tiny.json()["detail"]
    import uuid

    assert api_client.get(f"/api/v1/heatmap?job={uuid.uuid4()}").status_code == 404


def test_heatmap_of_a_job_without_calibration_is_in_pixels(api_client, worker, demo_scene):
    import math
    from collections import Counter

    out = upload_scene(api_client, demo_scene, site="Pixel site", calibrated=False)
    job, _ = wait_job(api_client, out["job"]["id"], until=finished)
    assert job["state"] == "succeeded"
    fc = api_client.get(f"/api/v1/heatmap?job={job['id']}&cell=10").json()
    assert fc["mode"] == "pixel" and fc["cell_units"] == "px" and fc["cell"] == 10.0
    u0, v0 = fc["origin"]
    local = Counter(
        (math.floor((u - u0) / 10.0), math.floor((v - v0) / 10.0))
        for f in api_client.get(f"/api/v1/tracks?job={job['id']}").json()["features"]
        for u, v in f["properties"]["pixel_path"]
    )
    got = {(f["properties"]["i"], f["properties"]["j"]): f for f in fc["features"]}
    assert {k: f["properties"]["samples"] for k, f in got.items()} == dict(local)
    for f in fc["features"]:
        p = f["properties"]
        assert f["geometry"] is None and p["mean_speed_mps"] is None
        (a, b), (c, d) = p["pixel_polygon"][0], p["pixel_polygon"][2]
        assert (c - a, d - b) == (10.0, 10.0)
        assert a == u0 + 10.0 * p["i"] and b == v0 + 10.0 * p["j"]
    # the default cell in pixels
    assert api_client.get(f"/api/v1/heatmap?job={job['id']}").json()["cell"] == 8.0
