"""``/api/runs``: evolution runs (``evolution.run`` jobs): launch, list, inspect, follow, cancel, resume.

A run's live events are its job's events (the ``/api/jobs`` stream): ``metric`` events
carry ``{"event": "evaluation", ...}`` per stored evaluation and ``{"event": "generation",
...}`` per finished generation; ``state`` and ``progress`` events as for every job.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Header, HTTPException, Query
from fastapi.responses import StreamingResponse
from pydantic import Field

import backend.evolution._jobs  # noqa: F401  (registers the evolution.run kind in this process)
from backend.api._deps import JobsDep
from backend.api._messages import _Message
from backend.api.routes.jobs import _last_event_id, _sse
from backend.evolution import ConfigError, RunConfig
from backend.evolution import _runs as runs
from backend.jobs import Job, JobStore

router = APIRouter(prefix="/api/runs", tags=["runs"])


class RunRequest(_Message):
    """A run to launch (fields and defaults: :class:`backend.evolution.RunConfig`)."""

    objective: str = Field(min_length=1, max_length=100)
    tier: str | None = Field(default=None, max_length=40)
    objective_params: dict[str, Any] = Field(default_factory=dict)
    method: Literal["latent-cma", "raw-cma", "random-genome", "random-sampler"] = "latent-cma"
    genome: str = Field(default="shipped", min_length=1, max_length=200)
    generations: int = 20
    population: int = 32
    sigma0: float = 0.25
    seed: int = 0
    start: Literal["random", "design", "mean"] = "random"
    start_design: dict[str, Any] | None = None
    rejection: Literal["graded", "flat"] = "graded"
    executor: Literal["local", "ray", "thread"] = "local"
    processes: int = 2


def _job(jobs: JobStore, run_id: str) -> Job:
    try:
        return runs.find_run(jobs, run_id)
    except runs.RunNotFoundError as exc:
        raise HTTPException(404, str(exc)) from None


@router.get("/objectives")
def list_objectives(
    population: Annotated[int, Query(ge=2, le=10_000)] = 32,
    processes: Annotated[int, Query(ge=1, le=1024)] = 2,
) -> list[dict[str, Any]]:
    """Every registered objective, its description and a time-per-generation estimate."""
    return runs.objectives(population=population, processes=processes)


@router.post("", status_code=201)
def launch_run(req: RunRequest, jobs: JobsDep) -> dict[str, Any]:
    """Queue a run (422 on a bad config: unknown objective or model, population < 2, …)."""
    try:
        job = runs.launch(jobs, RunConfig(**req.model_dump()))
    except ConfigError as exc:
        raise HTTPException(422, str(exc)) from None
    return runs.details(job)


@router.get("")
def list_runs(jobs: JobsDep, limit: Annotated[int, Query(ge=1, le=1000)] = 100) -> list[dict[str, Any]]:
    """Runs, newest first."""
    return [s.to_dict() for s in runs.list_runs(jobs, limit=limit)]


@router.get("/{run_id}")
def get_run(run_id: str, jobs: JobsDep) -> dict[str, Any]:
    """Config, state, per-generation best/mean/median/best-so-far and stage shares, and the
    best design and genome so far."""
    return runs.details(_job(jobs, run_id))


@router.get("/{run_id}/evaluations")
def get_evaluations(
    run_id: str,
    jobs: JobsDep,
    generation: Annotated[int | None, Query(ge=0)] = None,
    offset: Annotated[int, Query(ge=0)] = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    order: Literal["index", "fitness"] = "index",
) -> dict[str, Any]:
    """A page of evaluations (``order=fitness``: best first, e.g. one generation ranked)."""
    job = _job(jobs, run_id)
    with runs.open_store(job) as ev:
        page = ev.evaluations(generation=generation, offset=offset, limit=limit, order=order)
        total = ev.count(generation=generation)
    return {"total": total, "offset": offset, "evaluations": [e.to_dict() for e in page]}


@router.post("/{run_id}/cancel")
def cancel_run(run_id: str, jobs: JobsDep) -> dict[str, Any]:
    """Cancel (queued: at once; running: after its current evaluation; 409 if finished)."""
    job = runs.cancel(jobs, _job(jobs, run_id))
    return runs.details(job)


@router.post("/{run_id}/resume")
def resume_run(run_id: str, jobs: JobsDep) -> dict[str, Any]:
    """Queue a cancelled or failed run again; it continues from its checkpoint (409 if done)."""
    job = _job(jobs, run_id)
    if job.state == "done":
        raise HTTPException(409, f"run {job.id} is already done")
    return runs.details(runs.resume(jobs, job))


@router.get(
    "/{run_id}/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}, "description": "the run's events"}},
)
def run_events(
    run_id: str,
    jobs: JobsDep,
    last_event_id: Annotated[str | None, Header(alias="Last-Event-ID")] = None,
) -> StreamingResponse:
    """The run's events as they happen (the job event stream; ``Last-Event-ID`` resumes)."""
    job = _job(jobs, run_id)
    return StreamingResponse(
        _sse(jobs, job.id, _last_event_id(last_event_id)),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
