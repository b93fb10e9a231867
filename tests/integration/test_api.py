"""REST API against a real PostGIS: validation, clear 4xx errors, nothing stored on bad input."""

from __future__ import annotations

import io
import json
import uuid

import pytest
from sqlalchemy import func, select

pytestmark = pytest.mark.integration

SCAN = json.dumps({"scanlines": [{"id": "L1", "points": [[10, 10], [100, 200]]}]})


def _count_videos() -> int:
    from simt_api.db import session_scope
    from simt_api.models import Job, VideoSource

    with session_scope() as db:
        return int(db.execute(select(func.count(VideoSource.id))).scalar_one()) + int(
            db.execute(select(func.count(Job.id))).scalar_one()
        )


def test_health_reports_db_and_broker(api_client):
    r = api_client.get("/api/v1/health")
    assert r.status_code == 200
    assert r.json() == {"status": "ok", "db": True, "broker": True}


def test_openapi_lists_the_contract_paths(api_client):
    paths = api_client.get("/api/v1/openapi.json").json()["paths"]
    for p in ("/api/v1/videos", "/api/v1/jobs/{job_id}", "/api/v1/tracks", "/api/v1/sites"):
        assert p in paths


def test_site_create_and_list(api_client):
    r = api_client.post(
        "/api/v1/sites",
        json={"name": "NB station", "lon": -74.446131, "lat": 40.496326, "crs": "EPSG:3424"},
    )
    assert r.status_code == 201, r.text
    site = r.json()
    assert site["lon"] == pytest.approx(-74.446131) and site["lat"] == pytest.approx(40.496326)
    names = [s["name"] for s in api_client.get("/api/v1/sites").json()]
    assert "NB station" in names
    assert (
        api_client.post("/api/v1/sites", json={"name": "x", "lon": 500, "lat": 0}).status_code
        == 422
    )


@pytest.mark.parametrize(
    ("payload", "scan", "status", "needle"),
    [
        (b"this is not a video at all, just text" * 10, SCAN, 415, "not a video"),
        (b"", SCAN, 422, "empty"),
        (b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 100, "{not json", 422, "not valid JSON"),
        (
            b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 100,
            json.dumps({"scanlines": [{"id": "a", "points": [[1, 1]]}]}),
            422,
            "points",
        ),
        (
            b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 100,
            json.dumps({"scanlines": [{"id": "a", "points": [[1, 1], [1, 1]]}]}),
            422,
            "zero-length",
        ),
        (
            b"\x00\x00\x00\x18ftypmp42" + b"\x00" * 100,
            json.dumps(
                {
                    "scanlines": [
                        {"id": "a", "points": [[1, 1], [5, 5]]},
                        {"id": "a", "points": [[1, 1], [9, 9]]},
                    ]
                }
            ),
            422,
            "duplicate",
        ),
    ],
)
def test_upload_rejects_bad_input_and_stores_nothing(api_client, payload, scan, status, needle):
    before = _count_videos()
    r = api_client.post(
        "/api/v1/videos",
        data={"site_name": "Bad input site", "scanlines": scan},
        files={"file": ("clip.mp4", io.BytesIO(payload), "video/mp4")},
    )
    assert r.status_code == status, r.text
    assert needle in r.json()["detail"]
    assert _count_videos() == before


def test_unknown_ids_are_404(api_client):
    assert api_client.get(f"/api/v1/jobs/{uuid.uuid4()}").status_code == 404
    assert api_client.get(f"/api/v1/tracks?job={uuid.uuid4()}").status_code == 404
    assert api_client.get(f"/api/v1/tracks/{uuid.uuid4()}/points").status_code == 404
    assert api_client.get("/api/v1/jobs/not-a-uuid").status_code == 422
    assert api_client.get("/api/v1/nope").status_code == 404
