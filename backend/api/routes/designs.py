"""``/api/designs``: compile reports, display meshes and direct kit downloads."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from fastapi.responses import Response

from backend.api._deps import ServiceDep
from backend.api._messages import (
    CompileRequest,
    CompileResponse,
    DesignRequest,
    KinematicGraphMsg,
    KitRequest,
)
from backend.compiler import Reason, compile_design
from backend.service import view_glb

router = APIRouter(prefix="/api/designs", tags=["designs"])


def zip_response(data: bytes) -> Response:
    """A kit zip as a download."""
    return Response(
        data, media_type="application/zip", headers={"Content-Disposition": 'attachment; filename="kit.zip"'}
    )


def rejected(reasons: tuple[Reason, ...] | list[Reason]) -> HTTPException:
    """The 422 of a design the fabrication stage cannot build, naming every reason."""
    return HTTPException(
        422, "the design cannot be built: " + "; ".join(f"{r.code}: {r.message}" for r in reasons)
    )


@router.post("/compile", response_model=CompileResponse)
def compile_route(req: CompileRequest, service: ServiceDep) -> CompileResponse:
    """The compiler's report and kinematic graph."""
    if req.resolution == service.config.resolution:
        cd = service.compile(req.design)
    else:
        cd = compile_design(req.design, resolution=req.resolution)
    return CompileResponse(report=cd.report(), graph=KinematicGraphMsg(**cd.graph.to_dict()))


@router.post(
    "/mesh",
    response_class=Response,
    responses={200: {"content": {"model/gltf-binary": {}}, "description": "display meshes (GLB)"}},
)
def mesh_route(req: DesignRequest, service: ServiceDep) -> Response:
    """The studio's display meshes of a design as one binary glTF: a node per part
    (``root``, ``a{appendage}_s{segment}``), metres, world frame, +z up."""
    return Response(view_glb(service.view(req.design)), media_type="model/gltf-binary")


@router.post(
    "/kit",
    response_class=Response,
    responses={200: {"content": {"application/zip": {}}, "description": "the kit zip"}},
)
def kit_route(req: KitRequest, service: ServiceDep) -> Response:
    """The kit zip of a design: the same bytes as ``morpho kit DESIGN.json --out kit.zip``.
    Built as a ``kit.build`` job when the server has a job store (one CPU job at a time,
    with every other build), waiting for it; a kit built before is answered at once."""
    kit = service.kit(req.design) if service.jobs is None else service.kit_via_job(req.design)
    if kit.rejected:
        raise rejected(kit.reasons)
    return zip_response(kit.to_zip_bytes())
