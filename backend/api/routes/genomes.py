"""``/api/genomes``: decode, encode and interpolate genomes (points on S³¹)."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api._deps import ServiceDep
from backend.api._messages import (
    DecodeRequest,
    DecodeResponse,
    EncodeRequest,
    EncodeResponse,
    SlerpRequest,
    SlerpResponse,
)

router = APIRouter(prefix="/api/genomes", tags=["genomes"])


@router.post("/decode", response_model=DecodeResponse)
def decode(req: DecodeRequest, service: ServiceDep) -> DecodeResponse:
    """Greedy grammar-masked decode of ``z`` (normalised onto S³¹), with its report."""
    design = service.decode(req.z, geometric_masking=req.geometric_masking)
    return DecodeResponse(design=design, report=service.compile(design).report())


@router.post("/encode", response_model=EncodeResponse)
def encode(req: EncodeRequest, service: ServiceDep) -> EncodeResponse:
    """The genome of a design (a unit vector of 32 numbers)."""
    return EncodeResponse(z=service.encode(req.design).tolist())


@router.post("/slerp", response_model=SlerpResponse)
def slerp(req: SlerpRequest, service: ServiceDep) -> SlerpResponse:
    """The point a fraction ``t`` of the way from ``a`` to ``b`` along the great circle."""
    return SlerpResponse(z=service.slerp(req.a, req.b, req.t).tolist())
