"""What a router gets from the app: the engine (and, with jobs, the job queue), as
FastAPI dependencies, so a router module never builds or finds one itself."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from backend.service import DesignService


def _service(request: Request) -> DesignService:
    return request.app.state.service


ServiceDep = Annotated[DesignService, Depends(_service)]
"""The app's :class:`~backend.service.DesignService` (``create_app``'s ``service``)."""
