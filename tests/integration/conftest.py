from __future__ import annotations

from typing import Any

import pytest

from helpers import finished, upload_scene, wait_job


@pytest.fixture(scope="session")
def worker(workers: Any) -> Any:
    return workers.running()[0] if workers.running() else workers.start()


@pytest.fixture(scope="session")
def finished_job(
    api_client: Any, demo_scene: Any, worker: Any
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The generated scene uploaded through the API and processed by a real worker."""
    out = upload_scene(api_client, demo_scene, site="E2E site")
    return wait_job(api_client, out["job"]["id"], until=finished)
