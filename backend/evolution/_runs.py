"""Runs as the CLI, the API and the studio see them: launch, list, inspect, cancel, resume.

A run is an ``evolution.run`` job in a :class:`~backend.jobs.JobStore` plus its run
directory (config, checkpoint, evaluations). ``run.json`` in the directory names the job
and its store, so a run can be addressed by its job id or by its directory.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backend.evolution._config import ConfigError, RunConfig
from backend.evolution._jobs import JOB_KIND, run_dir_of
from backend.evolution._objectives import list_objectives
from backend.evolution._run import CONFIG_FILE, EvolutionRun, resolve
from backend.evolution._store import STORE_FILE, Evaluation, EvaluationStore, GenerationStats
from backend.jobs import Job, JobStore, UnknownJob, check_job_id

RUN_FILE = "run.json"


class RunNotFoundError(LookupError):
    """No run by that id or directory (the API answers 404, the CLI exits 2)."""


@dataclass(frozen=True)
class RunSummary:
    """One row of the run list."""

    id: str
    state: str
    """The job's state: queued, running, done, failed, cancelled."""
    objective: str
    method: str
    generations: int
    """Generations configured."""
    generations_done: int
    evaluations: int
    best_fitness: float | None
    run_dir: str
    created_at: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def launch(store: JobStore, config: RunConfig, *, out: str | Path | None = None) -> Job:
    """Check ``config`` (:class:`ConfigError` on a bad one), set the run directory up and
    queue the run's job. ``out``: the run directory (default: the job's own)."""
    cfg = resolve(config)
    out_dir = None if out is None else Path(out).resolve()
    if out_dir is not None and (out_dir / CONFIG_FILE).exists():
        raise ConfigError(f"{out_dir} already holds a run: resume it, or choose another directory")
    job = store.submit(JOB_KIND, {"config": cfg.to_dict(), "out": None if out_dir is None else str(out_dir)})
    run_dir = run_dir_of(job.params, job.run_dir)
    EvolutionRun.create(run_dir, cfg).close()
    (run_dir / RUN_FILE).write_text(json.dumps({"job_id": job.id, "store": str(store.path)}, indent=2) + "\n")
    return job


def find_run(store: JobStore, ref: str | Path) -> Job:
    """The job of run ``ref``: a job id, or a run directory (its ``run.json``)."""
    text = str(ref)
    p = Path(text)
    if (p / RUN_FILE).is_file():
        try:
            text = json.loads((p / RUN_FILE).read_text())["job_id"]
        except (ValueError, KeyError):
            raise RunNotFoundError(f"{p / RUN_FILE} is not a run file") from None
    try:
        job = store.get(check_job_id(text))
    except (ValueError, UnknownJob):
        raise RunNotFoundError(f"no run {text!r} (give a run id or a run directory)") from None
    if job.kind != JOB_KIND:
        raise RunNotFoundError(f"job {job.id} is a {job.kind} job, not an evolution run")
    return job


def run_dir(job: Job) -> Path:
    return run_dir_of(job.params, job.run_dir)


def open_store(job: Job) -> EvaluationStore:
    """The run's evaluation store (read side; creates an empty one for a queued run)."""
    return EvaluationStore(run_dir(job) / STORE_FILE)


def _read(job: Job) -> tuple[list[GenerationStats], Evaluation | None, int]:
    """One read of the run's store: its generation stats, best evaluation and count."""
    with open_store(job) as ev:
        best = ev.best(1)
        return ev.generations(), best[0] if best else None, ev.count()


def _summary(job: Job, gens: list[GenerationStats], best: Evaluation | None, n: int) -> RunSummary:
    cfg = job.params["config"]
    return RunSummary(
        id=job.id,
        state=job.state,
        objective=cfg["objective"],
        method=cfg["method"],
        generations=cfg["generations"],
        generations_done=len(gens),
        evaluations=n,
        best_fitness=None if best is None else best.fitness,
        run_dir=str(run_dir(job)),
        created_at=job.created_at,
    )


def summary(job: Job) -> RunSummary:
    return _summary(job, *_read(job))


def list_runs(store: JobStore, *, limit: int | None = None) -> list[RunSummary]:
    """Every evolution run in ``store``, newest first."""
    return [summary(j) for j in store.list(kind=JOB_KIND, limit=limit)]


def generation_stats(job: Job) -> list[GenerationStats]:
    """Per finished generation: best, mean, median, best so far, σ, stage shares, seconds."""
    with open_store(job) as ev:
        return ev.generations()


def evaluations(
    job: Job, *, generation: int | None = None, offset: int = 0, limit: int = 100, order: str = "index"
) -> list[Evaluation]:
    """A page of the run's evaluations (``order="fitness"``: a generation ranked, best first)."""
    if not 0 <= limit <= 1000 or offset < 0:
        raise ValueError("limit must be in [0, 1000] and offset ≥ 0")
    with open_store(job) as ev:
        return ev.evaluations(generation=generation, offset=offset, limit=limit, order=order)


def details(job: Job) -> dict[str, Any]:
    """Config, state, per-generation stats and the best design and genome so far."""
    gens, b, n = _read(job)
    return {
        **_summary(job, gens, b, n).to_dict(),
        "config": job.params["config"],
        "error": job.error,
        "progress": None if job.progress is None else job.progress.to_dict(),
        "generation_stats": [g.to_dict() for g in gens],
        "best": None
        if b is None
        else {
            "generation": b.generation,
            "index": b.index,
            "fitness": b.fitness,
            "stage": b.stage,
            "design": b.design,
            "genome": b.genome,
        },
    }


def cancel(store: JobStore, job: Job) -> Job:
    """Cancel the run (queued: now; running: at its next evaluation)."""
    return store.cancel(job.id)


def resume(store: JobStore, job: Job) -> Job:
    """Queue a cancelled or failed run again; it resumes from its checkpoint. A run whose
    worker died (still ``running``) is re-queued by the next worker's recovery."""
    if job.state in ("failed", "cancelled"):
        return store.retry(job.id)
    return job


def objectives(*, population: int = 32, processes: int = 2) -> list[dict[str, Any]]:
    """Every registered objective with its description and time-per-generation estimate."""
    return [o.to_dict(population=population, processes=processes) for o in list_objectives()]


def read_config(job: Job) -> RunConfig:
    return RunConfig.from_dict(job.params["config"])
