"""Settings for every SIMT process (API, worker, CLI), read from ``SIMT_*`` environment variables."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

REPO_ROOT = Path(__file__).resolve().parents[2]


class Settings(BaseSettings):
    """One settings object; the API injects it, the worker and CLI read it at start-up."""

    model_config = SettingsConfigDict(env_prefix="SIMT_", env_file=".env", extra="ignore")

    database_url: str = "postgresql+psycopg://postgres@127.0.0.1:5432/simt"
    broker_url: str = "redis://127.0.0.1:6379/0"
    data_dir: Path = REPO_ROOT / ".simt" / "data"
    frontend_dist: Path = REPO_ROOT / "frontend" / "dist"
    keep_video: bool = Field(
        False, description="Keep raw uploaded video after processing (privacy: off by default)."
    )
    max_upload_mb: int = Field(20_000, ge=1)
    job_stale_after_s: float = Field(
        60.0, gt=0, description="A running job whose heartbeat is older than this is re-queued."
    )
    heartbeat_every_s: float = Field(2.0, gt=0)
    reap_every_s: float = Field(10.0, gt=0)
    visibility_timeout_s: int = Field(6 * 3600, ge=10)
    max_attempts: int = Field(5, ge=1)

    @property
    def upload_dir(self) -> Path:
        return self.data_dir / "uploads"


@lru_cache
def get_settings() -> Settings:
    return Settings()
