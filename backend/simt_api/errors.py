"""Typed domain errors and their one mapping to HTTP status codes."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse


class SimtApiError(Exception):
    """Base of errors a service raises for a client to see."""

    status_code = 400


class NotFound(SimtApiError):
    status_code = 404


class Conflict(SimtApiError):
    status_code = 409


class BadInput(SimtApiError):
    status_code = 422


class UnsupportedMedia(SimtApiError):
    status_code = 415


class TooLarge(SimtApiError):
    status_code = 413


def add_exception_handlers(app: FastAPI) -> None:
    @app.exception_handler(SimtApiError)
    async def _handle(_: Request, exc: SimtApiError) -> JSONResponse:
        return JSONResponse(status_code=exc.status_code, content={"detail": str(exc)})
