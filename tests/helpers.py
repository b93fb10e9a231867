from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any


def upload_scene(
    client: Any, scene: Path, *, site: str = "Test site", calibrated: bool = True
) -> dict[str, Any]:
    data = {
        "site_name": site,
        "camera_name": "cam",
        "scanlines": (scene / "scanlines.json").read_text(),
    }
    if calibrated:
        data["calibration"] = (scene / "camera.json").read_text()
    with (scene / "video.mp4").open("rb") as fh:
        r = client.post("/api/v1/videos", data=data, files={"file": ("video.mp4", fh, "video/mp4")})
    assert r.status_code == 202, r.text
    return dict(r.json())


def wait_job(
    client: Any, job_id: str, *, until: Any, timeout: float = 300, poll: float = 0.1
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Poll until ``until(job)`` is true; returns the job and every distinct observation."""
    seen: list[dict[str, Any]] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/api/v1/jobs/{job_id}").json()
        key = (job["state"], job["stage"], job["progress"], job["attempts"])
        if not seen or key != (
            seen[-1]["state"],
            seen[-1]["stage"],
            seen[-1]["progress"],
            seen[-1]["attempts"],
        ):
            seen.append(job)
        if until(job):
            return job, seen
        time.sleep(poll)
    raise AssertionError(f"timeout; last job state: {json.dumps(seen[-1] if seen else None)}")


def finished(job: dict[str, Any]) -> bool:
    return job["state"] in ("succeeded", "failed")
