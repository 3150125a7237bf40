"""``/api/jobs``: every long task of the one job queue: list, follow live, cancel, retry.

Events are server-sent events: ``id:`` is the event's store-wide id, ``event:`` its type
(``state``, ``progress``, ``log``, ``metric``), ``data:`` its JSON. A client that
reconnects with ``Last-Event-ID`` gets every event after that one, none twice. The stream
ends (``event: end``) once the job is finished and all its events are sent.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Annotated

from fastapi import APIRouter, Header, HTTPException, Query
from fastapi.responses import StreamingResponse

from backend.api._deps import JobsDep
from backend.api._messages import JobListResponse, JobMsg
from backend.jobs import JobEvent, JobState, JobStore, check_job_id

router = APIRouter(prefix="/api/jobs", tags=["jobs"])

KEEPALIVE_S = 5.0
"""Longest quiet spell on an event stream before a comment line keeps proxies from
closing it (and lets the server notice a client that left)."""
POLL_S = 1.0
"""Longest wait for a new event before the job's state is read again."""
RETRY_MS = 1000
"""How soon a browser's EventSource reconnects after a dropped stream."""


@router.get("", response_model=JobListResponse)
def list_jobs(
    jobs: JobsDep,
    state: JobState | None = None,
    kind: Annotated[str | None, Query(max_length=100)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> JobListResponse:
    """Jobs, newest first (optionally of one state or kind), and the count per state."""
    listed = jobs.list(state=state, kind=kind, limit=limit)
    counts = {str(state): n for state, n in jobs.counts().items()}
    return JobListResponse(jobs=[JobMsg.of(j) for j in listed], counts=counts)


@router.get("/{job_id}", response_model=JobMsg)
def get_job(job_id: str, jobs: JobsDep) -> JobMsg:
    """One job: state, progress, result or error."""
    return JobMsg.of(jobs.get(check_job_id(job_id)))


@router.post("/{job_id}/cancel", response_model=JobMsg)
def cancel_job(job_id: str, jobs: JobsDep) -> JobMsg:
    """Cancel: a queued job at once, a running one at its next checkpoint (409 if finished)."""
    return JobMsg.of(jobs.cancel(check_job_id(job_id)))


@router.post("/{job_id}/retry", response_model=JobMsg)
def retry_job(job_id: str, jobs: JobsDep) -> JobMsg:
    """Queue a failed or cancelled job again; it resumes from its run directory (else 409)."""
    return JobMsg.of(jobs.retry(check_job_id(job_id)))


def _last_event_id(raw: str | None) -> int:
    if raw is None or raw == "":
        return 0
    if not raw.isascii() or not raw.isdigit() or len(raw) > 18:
        raise HTTPException(
            422, f"Last-Event-ID must be an event id (a non-negative integer), got {raw[:40]!r}"
        )
    return int(raw)


def _frame(ev: JobEvent) -> str:
    return f"id: {ev.id}\nevent: {ev.type}\ndata: {json.dumps(ev.to_dict())}\n\n"


def _sse(jobs: JobStore, job_id: str, after: int) -> Iterator[str]:
    yield f"retry: {RETRY_MS}\n\n"
    quiet_since = time.monotonic()
    while True:
        # Read the state first: every event of a finished job was written before it finished.
        finished = jobs.get(job_id).finished
        evs = jobs.events(job_id, after) if finished else jobs.wait_events(after, POLL_S, job_id=job_id)
        for ev in evs:
            after = ev.id
            yield _frame(ev)
        if evs:
            quiet_since = time.monotonic()
        elif finished:
            yield f"event: end\ndata: {json.dumps({'job_id': job_id, 'last_event_id': after})}\n\n"
            return
        elif time.monotonic() - quiet_since > KEEPALIVE_S:
            quiet_since = time.monotonic()
            yield ": keepalive\n\n"


@router.get(
    "/{job_id}/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}, "description": "the job's events"}},
)
def job_events(
    job_id: str,
    jobs: JobsDep,
    last_event_id: Annotated[str | None, Header(alias="Last-Event-ID")] = None,
) -> StreamingResponse:
    """The job's events as they happen, from the first (or after ``Last-Event-ID``)."""
    job = jobs.get(check_job_id(job_id))
    after = _last_event_id(last_event_id)
    return StreamingResponse(
        _sse(jobs, job.id, after),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
