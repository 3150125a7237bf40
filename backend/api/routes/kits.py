"""``/api/kits``: kit builds as jobs of the job queue (kind ``kit.build``), polled, then
downloaded. ``GET /api/jobs/{id}`` and its events show the same build."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from fastapi.responses import Response

from backend.api._deps import ServiceDep
from backend.api._messages import KitJobMsg, KitRequest
from backend.api.routes.designs import rejected, zip_response
from backend.jobs import Job
from backend.service import KIT_BUILD, DesignService, job_reasons, job_rejected

router = APIRouter(prefix="/api/kits", tags=["kits"])


def _msg(job: Job) -> KitJobMsg:
    is_rejected = job_rejected(job)
    return KitJobMsg(
        id=job.id,
        state="rejected" if is_rejected else job.state,
        stage=job.progress.stage if job.progress else "",
        fraction=job.progress.fraction if job.progress else 0.0,
        reasons=list(job_reasons(job)) if is_rejected else [],
        error=job.error or "",
        zip_url=f"/api/kits/{job.id}/zip" if job.state == "done" and not is_rejected else None,
    )


def _job(service: DesignService, job_id: str) -> Job:
    job = service.job(job_id)
    if job.kind != KIT_BUILD:
        raise HTTPException(404, f"job {job.id} is a {job.kind} job, not a kit build")
    return job


@router.post("", response_model=KitJobMsg, status_code=202)
def start_kit(req: KitRequest, service: ServiceDep) -> KitJobMsg:
    """Queue a kit build; poll ``GET /api/kits/{id}`` (or follow ``/api/jobs/{id}/events``)."""
    return _msg(service.submit_kit_job(req.design))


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
    """The finished kit's zip (409 while it builds or once cancelled, 422 if the design
    was rejected or the build failed)."""
    job = _job(service, job_id)
    if job.state in ("queued", "running"):
        stage = job.progress.stage if job.progress else "waiting"
        raise HTTPException(409, f"kit job {job.id} is {job.state} ({stage})")
    if job.state == "cancelled":
        raise HTTPException(409, f"kit job {job.id} was cancelled")
    if job.state == "failed":
        raise HTTPException(422, f"kit job {job.id} failed: {job.error}")
    if job_rejected(job):
        raise rejected(job_reasons(job))
    data = service.kit_job_zip(job)
    if data is None:
        raise HTTPException(404, f"kit job {job.id} is done but its zip is gone from {job.run_dir}")
    return zip_response(data)
