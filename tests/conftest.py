"""Session fixtures: real PostGIS, Redis and Celery workers, started for the test run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SIMT_SHARED_DATA", REPO.parent / "shared" / "data"))
sys.path.insert(0, str(Path(__file__).parent))

from services import Postgres, Redis  # noqa: E402


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA} (set SIMT_SHARED_DATA)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def postgres() -> Iterator[Postgres]:
    pg = Postgres.start()
    yield pg
    pg.stop()


@pytest.fixture(scope="session")
def redis_server() -> Iterator[Redis]:
    r = Redis.start()
    yield r
    r.stop()


@pytest.fixture(scope="session")
def platform_env(
    postgres: Postgres, redis_server: Redis, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[dict[str, str]]:
    """SIMT_* settings pointing at the throw-away servers, applied to this process and its children."""
    from simt.commands.platform import migrate

    url = postgres.create_database("simt_test")
    migrate(url)
    env = {
        "SIMT_DATABASE_URL": url,
        "SIMT_BROKER_URL": redis_server.url,
        "SIMT_DATA_DIR": str(tmp_path_factory.mktemp("simt-data")),
        "SIMT_JOB_STALE_AFTER_S": "4",
        "SIMT_HEARTBEAT_EVERY_S": "0.5",
        "SIMT_REAP_EVERY_S": "1",
    }
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    _clear_caches()
    yield env
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    _clear_caches()


def _clear_caches() -> None:
    from simt_api.config import get_settings
    from simt_api.db import get_engine
    from simt_api.queue import producer

    get_settings.cache_clear()
    get_engine.cache_clear()
    producer.cache_clear()


class Worker:
    """A real ``simt worker`` process (Celery, prefork) in its own process group."""

    def __init__(self, env: dict[str, str], log: Path) -> None:
        self.env = {**os.environ, **env}
        self.log = log
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> Worker:
        fh = self.log.open("ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "simt", "worker"],
            env=self.env,
            cwd=REPO,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if b"ready." in self.log.read_bytes():
                return self
            if self.proc.poll() is not None:
                raise RuntimeError(f"worker exited early:\n{self.log.read_text()[-3000:]}")
            time.sleep(0.2)
        raise RuntimeError(f"worker not ready in 60 s:\n{self.log.read_text()[-3000:]}")

    def kill(self) -> None:
        """SIGKILL the worker and its pool processes, as a crash or OOM kill would."""
        assert self.proc is not None
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)


class Workers:
    """Starts real workers on demand and stops them all at the end of the session."""

    def __init__(self, env: dict[str, str], logs: Path) -> None:
        self.env, self.logs = env, logs
        self.started: list[Worker] = []

    def start(self, **extra_env: str) -> Worker:
        w = Worker({**self.env, **extra_env}, self.logs / f"worker-{len(self.started)}.log")
        self.started.append(w)
        return w.start()

    def running(self) -> list[Worker]:
        return [w for w in self.started if w.proc is not None and w.proc.poll() is None]

    def stop_all(self) -> None:
        for w in self.started:
            w.stop()


@pytest.fixture(scope="session")
def workers(
    platform_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Workers]:
    pool = Workers(platform_env, tmp_path_factory.mktemp("worker-logs"))
    yield pool
    pool.stop_all()


@pytest.fixture(scope="session")
def api_client(platform_env: dict[str, str]) -> Iterator[Any]:
    from fastapi.testclient import TestClient

    from simt_api.main import create_app

    with TestClient(create_app()) as client:
        yield client


@pytest.fixture(scope="session")
def demo_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A generated intersection clip with scanlines, truth and camera (``simt synth``)."""
    out = tmp_path_factory.mktemp("scene")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "simt",
            "synth",
            str(out),
            "--seed",
            "11",
            "--seconds",
            "40",
            "--size",
            "960x540",
        ],
        check=True,
        cwd=REPO,
    )
    return out
