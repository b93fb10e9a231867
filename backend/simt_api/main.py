"""The SIMT REST service: ``create_app()`` builds it; ``simt serve`` runs it with uvicorn."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI, HTTPException
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from simt_api.config import Settings, get_settings
from simt_api.errors import add_exception_handlers
from simt_api.routers import counts, health, heatmap, jobs, sites, tracks, vehicles, videos

API_PREFIX = "/api/v1"


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    app = FastAPI(
        title="SIMT — Smart Intersection Mobility Testbed",
        version="0.1.0",
        description=(
            "Anonymized, georeferenced vehicle trajectories from roadside traffic video, "
            "extracted by the scanline (STmap) method."
        ),
        openapi_url=f"{API_PREFIX}/openapi.json",
        docs_url="/docs",
    )
    add_exception_handlers(app)
    api = APIRouter(prefix=API_PREFIX)
    for module in (health, sites, videos, jobs, tracks, counts, vehicles, heatmap):
        api.include_router(module.router)
    api.include_router(videos.streams_router)
    app.include_router(api)
    _mount_frontend(app, settings.frontend_dist)
    return app


def _mount_frontend(app: FastAPI, dist: Path) -> None:
    index = dist / "index.html"
    if not index.is_file():

        @app.get("/", include_in_schema=False)
        def _no_frontend() -> dict[str, str]:
            return {
                "detail": f"frontend not built ({dist}); the API is at {API_PREFIX}, docs at /docs"
            }

        return
    if (dist / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=dist / "assets"), name="assets")

    @app.get("/{path:path}", include_in_schema=False)
    def _spa(path: str) -> FileResponse:
        if path.startswith("api/"):
            raise HTTPException(status_code=404, detail=f"no such endpoint: /{path}")
        candidate = (dist / path).resolve()
        if path and candidate.is_file() and dist.resolve() in candidate.parents:
            return FileResponse(candidate)
        return FileResponse(index)


app = create_app()
