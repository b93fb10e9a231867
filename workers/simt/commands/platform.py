"""Platform commands: ``db``, ``serve``, ``worker``, ``submit``, ``reap``, ``demo``, ``stop``."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

# the settings module (pydantic-settings) is imported by the commands that need it, so that the
# server-less commands (`simt process` …) do not pay for it at start-up
REPO_ROOT = Path(__file__).resolve().parents[3]
RUN_DIR = REPO_ROOT / ".simt" / "run"
LOG_DIR = REPO_ROOT / ".simt" / "logs"
DEMO_DIR = REPO_ROOT / ".simt" / "demo"
DEFAULT_URL = "http://127.0.0.1:8000"


def register(sub: Any) -> None:
    p = sub.add_parser("db", help="create the database and run migrations")
    p.add_argument(
        "action",
        choices=["upgrade", "downgrade", "create"],
        help="upgrade: create if missing + migrate to head",
    )
    p.add_argument("--revision", default=None, help="target revision (default head / base)")
    p.set_defaults(handler=cmd_db)

    p = sub.add_parser("serve", help="run the REST API and the built portal")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.set_defaults(handler=cmd_serve)

    p = sub.add_parser("worker", help="run a Celery worker for video jobs")
    p.add_argument(
        "--concurrency",
        type=int,
        default=1,
        help="parallel jobs (one decoder already uses ~2 cores)",
    )
    p.set_defaults(handler=cmd_worker)

    p = sub.add_parser(
        "submit",
        help="upload a video (or have a live stream recorded) on a running SIMT server and "
        "follow its job",
    )
    p.add_argument(
        "video",
        help="video file, or a stream URL (rtsp://, srt://, tcp://, https://, ...) that the "
        "server's worker records for --duration-s",
    )
    p.add_argument(
        "--duration-s",
        type=float,
        default=None,
        help="seconds of the stream to record and process (streams only)",
    )
    p.add_argument("--scanlines", type=Path, required=True, help="SCANLINES.json")
    p.add_argument("--calibration", type=Path, help="CALIB.json")
    p.add_argument("--site", default="default site", help="site name (created if missing)")
    p.add_argument("--camera", default="camera-1")
    p.add_argument("--url", default=DEFAULT_URL)
    p.add_argument("--no-wait", action="store_true", help="return once the job is queued")
    p.set_defaults(handler=cmd_submit)

    p = sub.add_parser("reap", help="re-queue jobs whose worker died or whose message was lost")
    p.set_defaults(handler=cmd_reap)

    p = sub.add_parser(
        "demo",
        help="set up the database, start API + worker + portal, and put a demo video through the pipeline",
    )
    p.add_argument("--url", default=DEFAULT_URL)
    p.add_argument("--seconds", type=int, default=30, help="length of the generated demo video")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--fresh", action="store_true", help="regenerate the demo video")
    p.set_defaults(handler=cmd_demo)

    p = sub.add_parser("stop", help="stop the API and worker started by `simt demo`")
    p.set_defaults(handler=cmd_stop)


# ---------------------------------------------------------------- database


def ensure_database(url: str) -> bool:
    """Create the database named in ``url`` if it does not exist. Returns True if created."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url

    target = make_url(url)
    admin = create_engine(target.set(database="postgres"), isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as conn:
            exists = conn.execute(
                text("SELECT 1 FROM pg_database WHERE datname = :n"), {"n": target.database}
            ).scalar()
            if not exists:
                conn.execute(text(f'CREATE DATABASE "{target.database}"'))
                return True
    finally:
        admin.dispose()
    return False


def alembic_config(url: str | None = None) -> Any:
    from alembic.config import Config

    from simt_api.config import get_settings

    cfg = Config(str(REPO_ROOT / "alembic.ini"))
    cfg.set_main_option("script_location", str(REPO_ROOT / "migrations"))
    cfg.attributes["database_url"] = url or get_settings().database_url
    cfg.attributes["configure_logger"] = False
    return cfg


def migrate(url: str, revision: str = "head", *, down: bool = False) -> None:
    from alembic import command

    cfg = alembic_config(url)
    (command.downgrade if down else command.upgrade)(cfg, revision)


def cmd_db(args: argparse.Namespace) -> int:
    from simt_api.config import get_settings

    url = get_settings().database_url
    try:
        if args.action in ("create", "upgrade"):
            if ensure_database(url):
                print(f"created database {url.rsplit('/', 1)[-1]}")
        if args.action == "upgrade":
            migrate(url, args.revision or "head")
            print("database at", args.revision or "head")
        elif args.action == "downgrade":
            migrate(url, args.revision or "base", down=True)
            print("database at", args.revision or "base")
    except Exception as exc:
        print(f"simt db: cannot reach or migrate the database at {url}: {exc}", file=sys.stderr)
        return 2
    return 0


# ---------------------------------------------------------------- services


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    uvicorn.run("simt_api.main:app", host=args.host, port=args.port, log_level="info")
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    from jobs.celery_app import app

    app.worker_main(
        [
            "worker",
            "-Q",
            "video",
            "-c",
            str(args.concurrency),
            "--pool",
            "prefork",
            "-l",
            "INFO",
            "-n",
            "simt@%h",
        ]
    )
    return 0


def cmd_reap(_: argparse.Namespace) -> int:
    from jobs.celery_app import reap_once

    ids = reap_once()
    print(f"re-queued {len(ids)} job(s)" + (": " + ", ".join(ids) if ids else ""))
    return 0


# ---------------------------------------------------------------- client


def _client(url: str) -> Any:
    import httpx

    return httpx.Client(base_url=url, timeout=httpx.Timeout(60.0, connect=5.0))


def submit(
    url: str,
    video: Path,
    scanlines: dict[str, Any],
    *,
    calibration: dict[str, Any] | None,
    site: str,
    camera: str,
) -> dict[str, Any]:
    """Upload ``video`` (streamed from disk) and return the API's ``{video, job}``."""
    with _client(url) as http, video.open("rb") as fh:
        data = {"site_name": site, "camera_name": camera, "scanlines": json.dumps(scanlines)}
        if calibration is not None:
            data["calibration"] = json.dumps(calibration)
        r = http.post(
            "/api/v1/videos",
            data=data,
            files={"file": (video.name, fh, "application/octet-stream")},
        )
        return _accepted(r, "upload")


def submit_stream(
    url: str,
    stream_url: str,
    duration_s: float,
    scanlines: dict[str, Any],
    *,
    calibration: dict[str, Any] | None,
    site: str,
    camera: str,
) -> dict[str, Any]:
    """Have the server record ``duration_s`` of a live stream; returns the API's ``{video, job}``."""
    body = {"url": stream_url, "duration_s": duration_s, "scanlines": scanlines,
            "calibration": calibration, "site_name": site, "camera_name": camera}  # fmt: skip
    with _client(url) as http:
        return _accepted(http.post("/api/v1/streams", json=body), "stream")


def _accepted(r: Any, what: str) -> dict[str, Any]:
    """The API's ``{video, job}``, or a RuntimeError with the server's reason."""
    if r.status_code >= 400:
        json_body = r.headers.get("content-type", "").startswith("application/json")
        detail = r.json().get("detail", r.text) if json_body else r.text
        raise RuntimeError(f"{what} refused ({r.status_code}): {detail}")
    return dict(r.json())


def follow(url: str, job_id: str, *, timeout_s: float = 3600) -> tuple[dict[str, Any], list[float]]:
    """Poll a job until it finishes, showing progress; returns the job and the progress values seen.

    On a terminal this draws a progress bar; otherwise it prints one line per change.
    """
    from tqdm import tqdm

    seen: list[float] = []
    last_line = ""
    deadline = time.monotonic() + timeout_s
    tty = sys.stderr.isatty()
    with (
        _client(url) as http,
        tqdm(total=100, unit="%", desc="job", file=sys.stderr, disable=not tty) as bar,
    ):
        while True:
            job = http.get(f"/api/v1/jobs/{job_id}").json()
            p = float(job["progress"])
            if not seen or p != seen[-1]:
                seen.append(p)
            line = f"job {job['state']:>9} · {job['stage'] or '':<12} {100 * p:5.1f} %"
            if tty:
                bar.n = round(100 * p, 1)
                bar.set_postfix_str(f"{job['state']} · {job['stage']}")
                bar.refresh()
            elif line != last_line:
                print(line, file=sys.stderr, flush=True)
                last_line = line
            if job["state"] in ("succeeded", "failed"):
                return job, seen
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job_id} still {job['state']} after {timeout_s:.0f} s")
            time.sleep(0.25)


def cmd_submit(args: argparse.Namespace) -> int:
    import httpx

    try:
        scan = json.loads(args.scanlines.read_text())
        calib = json.loads(args.calibration.read_text()) if args.calibration else None
        if "://" in args.video:
            if args.duration_s is None or not args.duration_s > 0:
                raise ValueError("a stream needs --duration-s (seconds to record)")
            out = submit_stream(args.url, args.video, args.duration_s, scan,
                                calibration=calib, site=args.site, camera=args.camera)  # fmt: skip
        else:
            video = Path(args.video)
            if not video.is_file():
                raise FileNotFoundError(f"no such video: {video}")
            out = submit(
                args.url, video, scan, calibration=calib, site=args.site, camera=args.camera
            )
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"simt submit: {exc}", file=sys.stderr)
        return 2
    except httpx.HTTPError as exc:
        print(f"simt submit: cannot reach the SIMT server at {args.url}: {exc}", file=sys.stderr)
        return 2
    job_id = out["job"]["id"]
    print(f"job {job_id} queued")
    if args.no_wait:
        return 0
    # a stream job takes at least its duration
    job, _ = follow(args.url, job_id, timeout_s=3600 + 2 * (args.duration_s or 0.0))
    print(
        f"job {job_id} {job['state']}: {job['track_count']} tracks"
        + (f" — {job['error']}" if job["error"] else "")
    )
    return 0 if job["state"] == "succeeded" else 1


# ---------------------------------------------------------------- demo


def _healthy(url: str) -> bool:
    try:
        with _client(url) as http:
            return bool(http.get("/api/v1/health", timeout=2).json().get("db"))
    except Exception:
        return False


def _spawn(name: str, argv: list[str]) -> int:
    RUN_DIR.mkdir(parents=True, exist_ok=True)
    LOG_DIR.mkdir(parents=True, exist_ok=True)
    log = (LOG_DIR / f"{name}.log").open("ab")
    proc = subprocess.Popen(
        argv,
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
        cwd=REPO_ROOT,
    )
    (RUN_DIR / f"{name}.pid").write_text(str(proc.pid))
    return proc.pid


def _alive(name: str) -> bool:
    pidfile = RUN_DIR / f"{name}.pid"
    if not pidfile.exists():
        return False
    try:
        os.kill(int(pidfile.read_text()), 0)
        return True
    except (OSError, ValueError):
        return False


def cmd_stop(_: argparse.Namespace) -> int:
    for name in ("api", "worker"):
        pidfile = RUN_DIR / f"{name}.pid"
        if _alive(name):
            pid = int(pidfile.read_text())
            os.killpg(pid, signal.SIGTERM)
            print(f"stopped {name} (pid {pid})")
        pidfile.unlink(missing_ok=True)
    return 0


def _site_lonlat(calib: dict[str, Any]) -> tuple[float, float]:
    from pyproj import Transformer

    x, y = calib["origin"][0], calib["origin"][1]
    lon, lat = Transformer.from_crs(calib["crs"], "EPSG:4326", always_xy=True).transform(x, y)
    return float(lon), float(lat)


def cmd_demo(args: argparse.Namespace) -> int:
    from simt_api.config import get_settings

    settings = get_settings()
    simt = [sys.executable, "-m", "simt"]
    step = lambda msg: print(f"==> {msg}", flush=True)  # noqa: E731

    step(f"database {settings.database_url}")
    if cmd_db(argparse.Namespace(action="upgrade", revision=None)) != 0:
        return 2

    video = DEMO_DIR / "video.mp4"
    if args.fresh or not video.exists():
        step(
            f"generating a {args.seconds} s synthetic intersection video (seed {args.seed}) in {DEMO_DIR}"
        )
        gen = subprocess.run(
            [
                *simt,
                "synth",
                str(DEMO_DIR),
                "--seed",
                str(args.seed),
                "--seconds",
                str(args.seconds),
                "--size",
                "960x540",
            ],
            check=False,
        )
        if gen.returncode != 0:
            print("simt demo: the scenario generator failed", file=sys.stderr)
            return 2

    if not _healthy(args.url):
        host, port = args.url.split("//", 1)[1].split(":")
        step(f"starting the API and portal on {args.url} (log: {LOG_DIR / 'api.log'})")
        _spawn("api", [*simt, "serve", "--host", host, "--port", port])
    if not _alive("worker"):
        step(f"starting a Celery worker (log: {LOG_DIR / 'worker.log'})")
        _spawn("worker", [*simt, "worker"])
    for _ in range(120):
        if _healthy(args.url):
            break
        time.sleep(0.5)
    else:
        print(f"simt demo: the API did not come up; see {LOG_DIR / 'api.log'}", file=sys.stderr)
        return 2

    scan = json.loads((DEMO_DIR / "scanlines.json").read_text())
    calib = json.loads((DEMO_DIR / "camera.json").read_text())
    lon, lat = _site_lonlat(calib)
    with _client(args.url) as http:
        http.post(
            "/api/v1/sites",
            json={
                "name": "Demo intersection (synthetic)",
                "lon": lon,
                "lat": lat,
                "crs": calib["crs"],
            },
        )
    step("uploading the demo video as a Celery job")
    out = submit(
        args.url,
        video,
        scan,
        calibration=calib,
        site="Demo intersection (synthetic)",
        camera="demo-camera",
    )
    job, seen = follow(args.url, out["job"]["id"])
    distinct = sorted(set(seen))
    print(f"progress values reported: {', '.join(f'{p:.2f}' for p in distinct)}")
    if job["state"] != "succeeded":
        print(f"simt demo: job {job['id']} {job['state']}: {job['error']}", file=sys.stderr)
        return 1
    print(f"job {job['id']} succeeded: {job['track_count']} vehicle trajectories in PostGIS")
    print(f"portal: {args.url}   (API docs: {args.url}/docs; stop with `.venv/bin/simt stop`)")
    return 0
