"""The built portal in Debian's Chromium (Playwright) draws a finished job's trajectories."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from services import free_port, tcp_stream

pytestmark = pytest.mark.integration
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def portal(platform_env, finished_job, tmp_path_factory):
    if not (REPO / "frontend" / "dist" / "index.html").is_file():
        pytest.fail(
            "frontend/dist is not built: run `make build` (npm ci && npm run build in frontend/)"
        )
    port = free_port()
    log = tmp_path_factory.mktemp("api") / "api.log"
    proc = subprocess.Popen(
        [sys.executable, "-m", "simt", "serve", "--port", str(port)],
        env={**os.environ, **platform_env},
        cwd=REPO,
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(100):
        try:
            if httpx.get(f"{url}/api/v1/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.2)
    else:
        proc.kill()
        pytest.fail(f"API did not start: {log.read_text()[-2000:]}")
    yield url
    proc.terminate()
    proc.wait(10)


def test_portal_draws_trajectories_in_chromium(portal, finished_job, tmp_path):
    if shutil.which("node") is None or not Path("/usr/bin/chromium").exists():
        pytest.fail("node and /usr/bin/chromium are needed (installed by .ci/run / make test)")
    job = finished_job[0]
    shot = tmp_path / "portal.png"
    r = subprocess.run(
        ["node", str(REPO / "frontend" / "e2e" / "smoke.mjs")],
        # open the portal on this job (other tests leave newer jobs, some legitimately empty)
        env={
            **os.environ,
            "SIMT_URL": f"{portal}/?site={job['site_id']}&job={job['id']}",
            "SIMT_SCREENSHOT": str(shot),
        },
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert r.returncode == 0, f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    assert shot.is_file() and shot.stat().st_size > 10_000
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["tracks"] == job["track_count"]
    # the info card lists the warnings the worker stored with the job
    assert result["warnings"] == len(job["summary"]["warnings"])
    # ... and marks each listed scanline (those with tracks) that a warning names
    fc = httpx.get(f"{portal}/api/v1/tracks", params={"job": job["id"]}, timeout=30).json()
    listed = {f["properties"]["scanline_id"] for f in fc["features"]}
    named = {w["scanline_id"] for w in job["summary"]["warnings"]}
    assert named & listed, "the demo scene's far approaches are coarse and have tracks"
    assert result["scanlineWarnings"] == len(named & listed)
    # stretches that were bridged or extrapolated are drawn faded, and the legend says so
    inferred = any(m is False for f in fc["features"] for m in f["properties"]["measured"])
    assert inferred, "the demo scene's tracks are extrapolated to their scanline ends"
    assert result["inferredLegend"] == 1
    # the Counts link downloads the job's count table
    assert result["countsHeader"] == "scanline_id,movement,bin_start_s,bin_end_s,vehicles"
    # ... and the Vehicles link the job's vehicle table, one row per track
    assert result["vehicleRows"] == job["track_count"]
    # the speed and traffic maps draw the API's heatmap cells under the dimmed tracks
    cells = httpx.get(f"{portal}/api/v1/heatmap", params={"job": job["id"]}, timeout=30).json()
    assert cells["mode"] == "geo" and cells["features"]
    for metric in ("speed", "traffic"):
        heat = result["heat"][metric]
        assert heat["cells"] == len(cells["features"]), heat
        assert heat["legend"] == 1, heat
        assert heat["changedPixels"] > 5000, heat
    # a coarser cell size from the map's menu: it draws the API's cells of that size
    coarser = result["heat"]["coarser"]
    assert coarser["cell"] == 5
    cells5 = httpx.get(f"{portal}/api/v1/heatmap", params={"job": job["id"], "cell": 5},
                       timeout=30).json()  # fmt: skip
    assert coarser["cells"] == len(cells5["features"]) < len(cells["features"])
    # ... and hiding a scanline takes its points off it
    gone = result["heat"]["hidden"]
    rest = sorted(listed - {gone["scanline"]})
    cells_rest = httpx.get(f"{portal}/api/v1/heatmap",
                           params={"job": job["id"], "cell": 5, "scanline": rest}, timeout=30).json()  # fmt: skip
    assert gone["cells"] == len(cells_rest["features"]) and gone["scanline"] in listed, gone
    # the time-space diagram of a scanline draws each of its tracks (split where inferred)
    tsd = result["tsd"]
    assert tsd is not None
    mine = [f for f in fc["features"] if f["properties"]["scanline_id"] == tsd["scanline"]]
    assert tsd["tracks"] == len(mine) > 0
    assert tsd["paths"] == tsd["svgPaths"] >= len(mine)


def test_simt_submit_has_a_stream_recorded(portal, demo_scene, tmp_path):
    """`simt submit tcp://… --duration-s 8` against the running server: the worker records it."""
    with tcp_stream(demo_scene / "video.mp4") as stream:
        r = subprocess.run(
            [sys.executable, "-m", "simt", "submit", stream, "--duration-s", "8", "--scanlines",
             str(demo_scene / "scanlines.json"), "--site", "Stream CLI", "--url", portal],
            capture_output=True, text=True, timeout=240, check=False,
        )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert "succeeded" in r.stdout
    job_id = r.stdout.split()[1]
    job = httpx.get(f"{portal}/api/v1/jobs/{job_id}", timeout=10).json()
    assert job["summary"]["frames"] == 240 and job["summary"]["stopped"] == "max_frames"
    # a stream without a duration: a clear error, exit 2
    bad = subprocess.run(
        [sys.executable, "-m", "simt", "submit", "rtsp://cam/1", "--scanlines",
         str(demo_scene / "scanlines.json"), "--url", portal],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert bad.returncode == 2 and "--duration-s" in bad.stderr


def test_portal_traffic_map_of_a_job_in_pixels(portal, api_client, worker, demo_scene, tmp_path):
    """A job without a calibration: the traffic map is drawn in image pixels, there is no speed
    map (no speeds), and the time-space diagram still works (it is in pixels anyway)."""
    from helpers import finished, upload_scene, wait_job

    out = upload_scene(api_client, demo_scene, site="Pixel portal", calibrated=False)
    job, _ = wait_job(api_client, out["job"]["id"], until=finished)
    assert job["state"] == "succeeded" and job["track_count"] > 0
    r = subprocess.run(
        ["node", str(REPO / "frontend" / "e2e" / "smoke.mjs")],
        env={
            **os.environ,
            "SIMT_URL": f"{portal}/?site={job['site_id']}&job={job['id']}",
            "SIMT_SCREENSHOT": str(tmp_path / "pixel.png"),
        },
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert r.returncode == 0, f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["mode"] == "pixel" and result["tracks"] == job["track_count"]
    assert result["heat"]["speed"] == {"disabled": True}
    cells = httpx.get(f"{portal}/api/v1/heatmap", params={"job": job["id"]}, timeout=30).json()
    assert cells["mode"] == "pixel" and cells["features"]
    traffic = result["heat"]["traffic"]
    assert traffic["cells"] == len(cells["features"]) and traffic["legend"] == 1, traffic
    assert traffic["changedPixels"] > 2000, traffic
    assert result["tsd"] is not None and result["tsd"]["tracks"] > 0
