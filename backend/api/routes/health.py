"""``/api/health``: liveness and which optional stages are loaded."""

from __future__ import annotations

import importlib.metadata

from fastapi import APIRouter

from backend.api._deps import ServiceDep
from backend.api._messages import HealthResponse, StageStatus

router = APIRouter(prefix="/api", tags=["health"])


def version() -> str:
    """The installed package's version (``unknown`` from a bare checkout)."""
    try:
        return importlib.metadata.version("morphostudio")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


@router.get("/health", response_model=HealthResponse)
def health(service: ServiceDep) -> HealthResponse:
    """Liveness, and which optional stages are available."""
    return HealthResponse(
        version=version(),
        genome=StageStatus(available=service.genome is not None, detail=service.genome_detail),
        fabrication=StageStatus(
            available=service.build_kit_fn is not None, detail=service.fabrication_detail
        ),
    )
