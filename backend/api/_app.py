"""The HTTP API (FastAPI): an adapter over the engine (:mod:`backend.service`).

Every route takes and returns the typed messages of :mod:`backend.api._messages`; the
routes of each resource live in their own module under :mod:`backend.api.routes`, and
:data:`ROUTERS` lists them. Bad input gets a 4xx whose ``detail`` is one line naming the
field and the problem: 422 for a malformed body (bad JSON, not UTF-8, nested too deeply,
wrong types) or an invalid design or genome, 404 for an unknown id, 409 for an action the
resource's state forbids, 413 for a body over :data:`MAX_REQUEST_BYTES`, 401 for a missing
or wrong token. A missing optional stage (no genome model, no fabrication) gets a 503 that
says so. Heavy routes are plain ``def`` functions, so FastAPI runs them in its thread
pool, off the event loop.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.security import APIKeyHeader

from backend.api._docs import mount_docs
from backend.api._errors import one_line
from backend.api._guard import TOKEN_HEADER, Guard
from backend.api._messages import MAX_REQUEST_BYTES, ErrorResponse
from backend.api.routes import designs, gallery, genomes, health, jobs, kits, runs
from backend.jobs import InvalidJobId, JobConflict, UnknownJob
from backend.service import DesignService, FabricationUnavailableError, GenomeUnavailableError

ROUTERS: tuple[APIRouter, ...] = (
    health.router,
    genomes.router,
    designs.router,
    kits.router,
    jobs.router,
    runs.router,
    gallery.router,
)
"""Every resource's router, mounted in this order (add a new resource's module here)."""

_ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorResponse} for code in (401, 404, 409, 413, 422, 503)
}


def create_app(
    service: DesignService, *, token: str | None = None, max_body_bytes: int = MAX_REQUEST_BYTES
) -> FastAPI:
    """The API over ``service``; with ``token``, every ``/api`` call must present it."""
    # The guard middleware checks the token; this dependency only declares it in the
    # OpenAPI schema, so that /docs offers an "Authorize" box for it.
    deps = [Depends(APIKeyHeader(name=TOKEN_HEADER, auto_error=False))] if token is not None else []
    app = FastAPI(
        title="Morphostudio API",
        version=health.version(),
        summary="Decode genomes, compile designs and download robot kits.",
        responses=_ERRORS,
        dependencies=deps,
        docs_url=None,  # served by mount_docs from local files (no CDN)
        redoc_url=None,
    )
    mount_docs(app)
    app.state.service = service
    app.add_middleware(Guard, token=token, max_body=max_body_bytes)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": "; ".join(one_line(e) for e in exc.errors())}, status_code=422)

    @app.exception_handler(GenomeUnavailableError)
    @app.exception_handler(FabricationUnavailableError)
    async def _unavailable(_: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=503)

    @app.exception_handler(InvalidJobId)
    async def _bad_id(_: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    @app.exception_handler(UnknownJob)
    async def _unknown(request: Request, _: Exception) -> JSONResponse:
        return JSONResponse(
            {"detail": f"unknown job id {request.path_params.get('job_id')!r}"}, status_code=404
        )

    @app.exception_handler(JobConflict)
    async def _conflict(_: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=409)

    for router in ROUTERS:
        app.include_router(router)
    return app
