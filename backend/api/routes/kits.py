"""``/api/kits``: kit builds in the background, polled, then downloaded."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from fastapi.responses import Response

from backend.api._deps import ServiceDep
from backend.api._messages import KitJobMsg, KitRequest
from backend.api.routes.designs import rejected, zip_response
from backend.compiler import Reason
from backend.service import DesignService, KitJob

router = APIRouter(prefix="/api/kits", tags=["kits"])


def _reason(r: object) -> Reason:
    # Until fabrication's reasons are compiler Reasons (FAB, /tmp/coord/kit.md): its joint is a part name.
    if isinstance(r, Reason):
        return r
    joint = str(getattr(r, "joint", ""))
    return Reason(str(getattr(r, "code", "")), str(getattr(r, "message", "")), (joint,) if joint else ())


def _msg(job: KitJob) -> KitJobMsg:
    reasons = [_reason(r) for r in job.kit.reasons] if job.state == "rejected" and job.kit is not None else []
    return KitJobMsg(
        id=job.id,
        state=job.state,
        stage=job.stage,
        fraction=job.fraction,
        reasons=reasons,
        error=job.error,
        zip_url=f"/api/kits/{job.id}/zip" if job.state == "done" else None,
    )


def _job(service: DesignService, job_id: str) -> KitJob:
    job = service.kit_job(job_id)
    if job is None:
        raise HTTPException(404, f"unknown kit job id {job_id!r}")
    return job


@router.post("", response_model=KitJobMsg, status_code=202)
def start_kit(req: KitRequest, service: ServiceDep) -> KitJobMsg:
    """Start a kit build in the background; poll ``GET /api/kits/{id}`` for progress."""
    return _msg(service.start_kit_job(req.design))


@router.get("/{job_id}", response_model=KitJobMsg)
def kit_status(job_id: str, service: ServiceDep) -> KitJobMsg:
    """State and progress of a kit build."""
    return _msg(_job(service, job_id))


@router.get(
    "/{job_id}/zip",
    response_class=Response,
    responses={200: {"content": {"application/zip": {}}, "description": "the kit zip"}, 409: {}},
)
def kit_job_zip(job_id: str, service: ServiceDep) -> Response:
    """The finished kit's zip (409 while it builds, 422 if the design was rejected)."""
    job = _job(service, job_id)
    if job.state in ("queued", "running"):
        raise HTTPException(409, f"kit job {job_id} is {job.state} ({job.stage or 'waiting'})")
    if job.state == "failed" or job.kit is None:
        raise HTTPException(422, f"kit job {job_id} failed: {job.error}")
    if job.state == "rejected":
        raise rejected(job.kit.reasons)
    return zip_response(job.kit.to_zip_bytes())
