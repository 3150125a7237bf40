"""``/api/gallery``: the shipped designs to start from."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from backend.api._deps import ServiceDep
from backend.api._messages import GalleryEntry, GalleryResponse
from backend.service import DesignService, GalleryItem

router = APIRouter(prefix="/api/gallery", tags=["gallery"])


def _entry(service: DesignService, g: GalleryItem) -> GalleryEntry:
    z = service.encode(g.design).tolist() if service.genome is not None else None
    return GalleryEntry(
        id=g.id, n_appendages=g.design.n_appendages, topology=list(g.design.topology), design=g.design, z=z
    )


@router.get("", response_model=GalleryResponse)
def gallery(service: ServiceDep) -> GalleryResponse:
    """The shipped gallery: valid designs of each appendage count, with their genomes."""
    return GalleryResponse(entries=[_entry(service, g) for g in service.gallery()])


@router.get("/{entry_id}", response_model=GalleryEntry)
def gallery_entry(entry_id: str, service: ServiceDep) -> GalleryEntry:
    """One gallery design by id (e.g. ``a3-0``)."""
    for g in service.gallery():
        if g.id == entry_id:
            return _entry(service, g)
    ids = ", ".join(g.id for g in service.gallery())
    raise HTTPException(404, f"unknown gallery id {entry_id!r}; known ids: {ids}")
