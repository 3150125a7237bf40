"""What a job function sees while it runs (:class:`JobContext`), and :func:`run_job`, the
one function every executor runs to execute a claimed job.

A job function is ``fn(ctx: JobContext, params: dict) -> dict`` at module top level. It
reports through ``ctx`` and, at its checkpoints, asks ``ctx.cancel_requested()``; when that
is true it saves what it has and raises :class:`Cancelled` (``ctx.raise_if_cancelled()``).
It keeps its checkpoints in ``ctx.run_dir``, which is the same directory on every attempt,
so a run that was interrupted (worker killed, worker stopped, job retried) resumes there.
"""

from __future__ import annotations

import fcntl
import math
import time
import traceback
from pathlib import Path
from typing import Any

from backend.jobs._registry import resolve_target
from backend.jobs._store import STOP_NONE, JobStore
from backend.jobs._types import Cancelled, JobState, LeaseLost, Progress, to_json_text

PROGRESS_MIN_INTERVAL_S = 0.1
"""Progress updates of one stage closer together than this are dropped (each written one is
an fsync'ed SQLite commit, ~1-3 ms here); a new stage, fraction 1 and every log line or
metric row are always written."""
RUN_LOCK_WAIT_S = 60.0
"""How long a run waits for the run directory's lock held by a stale run of the same job
(a run whose worker was lost stops at its next context call, or within 0.5 s when its
worker process died: see ``_executors``) before it gives the job back to the queue."""


class JobContext:
    """The running job's handle on the store: progress, logs, metrics, cancel, run directory.

    Every call is fenced by the run's worker id and attempt number: once the job has been
    given to another run (this run's worker was declared lost), calls raise
    :class:`LeaseLost` and this run should just end (``run_job`` does that for it)."""

    def __init__(self, store: JobStore, job_id: str, worker_id: str, attempt: int, run_dir: Path) -> None:
        self._store, self._worker = store, worker_id
        self.job_id = job_id
        self.attempt = attempt
        """1 on the first run, n on the n-th (a resumed or retried run sees > 1)."""
        self.run_dir = run_dir
        """The job's directory (exists; same on every attempt): checkpoints, artifacts."""
        self._last_stage: str | None = None
        self._last_progress_t = -math.inf

    def progress(self, stage: str, fraction: float, message: str = "") -> None:
        """Report progress: ``fraction`` in [0, 1] of ``stage`` (``ValueError`` otherwise)."""
        p = Progress(stage, fraction, message)  # validates: a real number in [0, 1], strings for the rest
        now = time.monotonic()
        if (
            stage == self._last_stage
            and fraction < 1
            and now - self._last_progress_t < PROGRESS_MIN_INTERVAL_S
        ):
            return
        self._store.emit(self.job_id, self._worker, self.attempt, "progress", p.to_dict())
        self._last_stage, self._last_progress_t = stage, now

    def log(self, line: str) -> None:
        """Record one log line (an event of type ``log``)."""
        self._store.emit(self.job_id, self._worker, self.attempt, "log", {"line": str(line)})

    def metric(self, row: dict[str, Any]) -> None:
        """Record one metric row, e.g. ``{"step": 100, "loss": 0.41}`` (JSON values)."""
        if not isinstance(row, dict):
            raise ValueError(f"a metric row is a dict, got {type(row).__name__}")
        self._store.emit(self.job_id, self._worker, self.attempt, "metric", row)

    def cancel_requested(self) -> bool:
        """True when the job should stop at this checkpoint: cancelled by a user, or its worker
        is shutting down (then it is re-queued and resumes from the run directory)."""
        return self._store.check_run(self.job_id, self._worker, self.attempt) != STOP_NONE

    def raise_if_cancelled(self) -> None:
        """Raise :class:`Cancelled` if :meth:`cancel_requested` (call after saving a checkpoint)."""
        if self.cancel_requested():
            raise Cancelled(self.job_id)


def run_job(store: JobStore, job_id: str, worker_id: str, attempt: int) -> JobState | None:
    """Run attempt ``attempt`` of claimed job ``job_id`` to its end and record the outcome.

    Top-level and picklable: the thread, process and Ray executors all run this. Returns the
    state written (``None`` when the run had lost the job and wrote nothing)."""
    job = store.get(job_id)
    job.run_dir.mkdir(parents=True, exist_ok=True)
    ctx = JobContext(store, job_id, worker_id, attempt, job.run_dir)
    with (job.run_dir / ".run.lock").open("a") as lock:
        # Two runs of one job never overlap in its run directory, even when a stale run on
        # this host has not yet noticed that it lost the job.
        deadline = time.monotonic() + RUN_LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:  # the stale run lives on: try again later
                    if store.release(
                        job_id, worker_id, attempt, "run directory still locked by an earlier run"
                    ):
                        return "queued"
                    return store.finish(job_id, worker_id, attempt, "cancelled")
                time.sleep(0.05)
        try:
            store.check_run(job_id, worker_id, attempt)
            fn = resolve_target(job.target)
            result = fn(ctx, dict(job.params))
            if result is None:
                result = {}
            if not isinstance(result, dict):
                raise TypeError(f"job function returned {type(result).__name__}, expected a dict")
            to_json_text(result, what="job result")
            return store.finish(job_id, worker_id, attempt, "done", result=result)
        except Cancelled:
            return store.finish(job_id, worker_id, attempt, "cancelled")
        except LeaseLost:
            return None
        except Exception as exc:
            try:
                ctx.log(traceback.format_exc())
            except LeaseLost:
                return None
            return store.finish(job_id, worker_id, attempt, "failed", error=f"{type(exc).__name__}: {exc}")
