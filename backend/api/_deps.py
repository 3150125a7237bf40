"""What a router gets from the app: the engine and the job store, as FastAPI
dependencies, so a router module never builds or finds one itself."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Request

from backend.jobs import JobStore
from backend.service import DesignService


def _service(request: Request) -> DesignService:
    return request.app.state.service


def _jobs(request: Request) -> JobStore:
    store = request.app.state.service.jobs
    if store is None:
        raise HTTPException(503, "this server was started without a job store; jobs are off")
    return store


ServiceDep = Annotated[DesignService, Depends(_service)]
"""The app's :class:`~backend.service.DesignService` (``create_app``'s ``service``)."""
JobsDep = Annotated[JobStore, Depends(_jobs)]
"""The engine's job store (503 when it has none)."""
