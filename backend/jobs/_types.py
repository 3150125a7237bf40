"""The values of the job system: a job, its state, its progress, its events, its errors.

Everything here is plain data (frozen dataclasses, JSON-safe dicts) so that the API can
derive its messages from it and a process or Ray worker can receive it pickled.
"""

from __future__ import annotations

import json
import math
import re
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

JobState = Literal["queued", "running", "done", "failed", "cancelled"]
"""Where a job is in its life. ``queued`` → ``running`` → one of the three finished states;
``running`` → ``queued`` again when its worker is lost or stopped (it then resumes from its
run directory). The API's job message reuses this one definition."""

JOB_STATES: tuple[JobState, ...] = get_args(JobState)
FINISHED_STATES: frozenset[JobState] = frozenset({"done", "failed", "cancelled"})
"""States a job does not leave by itself (only :meth:`JobStore.retry` re-queues one)."""

EventType = Literal["state", "progress", "log", "metric"]
"""What a :class:`JobEvent` reports: a state change, a progress update, a log line, a metric row."""

EVENT_TYPES: tuple[EventType, ...] = get_args(EventType)

_JOB_ID = re.compile(r"[0-9a-f]{32}")


class JobError(Exception):
    """Base of the job system's errors (each maps to one HTTP status in the API)."""


class InvalidJobId(JobError, ValueError):  # noqa: N818 (the names the API maps to statuses)
    """A job id that is not 32 lowercase hex digits (malformed, or a path trick): 422/400."""


class UnknownJob(JobError, KeyError):  # noqa: N818
    """No job with this id in the store: 404."""

    def __str__(self) -> str:  # KeyError would print the repr of its argument
        return str(self.args[0]) if self.args else "unknown job"


class JobConflict(JobError):  # noqa: N818
    """The operation does not apply in the job's current state (e.g. cancel of a finished
    job, delete of a running one): 409."""


class UnknownKind(JobError, ValueError):  # noqa: N818
    """A job kind that is not registered, or whose import path does not resolve: 422."""


class Cancelled(Exception):  # noqa: N818 (a signal, like StopIteration, not an error)
    """Raised by job code at a checkpoint when :meth:`JobContext.cancel_requested` is true
    (``ctx.raise_if_cancelled()`` does it); the job then ends ``cancelled`` (or goes back to
    ``queued`` when its worker is stopping)."""


class LeaseLost(Exception):  # noqa: N818
    """The job is no longer this run's to write (its worker was declared lost and the job
    given to another run): the stale run stops at its next context call, writing nothing."""


def new_job_id() -> str:
    """A fresh random job id: 32 lowercase hex digits (uuid4)."""
    return uuid.uuid4().hex


def check_job_id(job_id: object) -> str:
    """``job_id`` if it is a well-formed id (32 lowercase hex digits), else :class:`InvalidJobId`.

    The one check every entry point (store, API path, CLI argument) runs before an id
    reaches SQL or the file system, so ``../x``, ``%2e%2e``, NUL bytes and over-long strings
    all get the same clean error."""
    if not isinstance(job_id, str) or _JOB_ID.fullmatch(job_id) is None:
        shown = repr(job_id) if len(repr(job_id)) <= 48 else repr(job_id)[:45] + "..."
        raise InvalidJobId(f"malformed job id {shown}: expected 32 lowercase hex digits")
    return job_id


def to_json_text(value: Any, *, what: str) -> str:
    """``value`` as strict JSON text (no NaN/inf, only JSON types), else ``ValueError`` naming ``what``."""
    try:
        return json.dumps(value, allow_nan=False, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} is not JSON-serialisable: {exc}") from None


@dataclass(frozen=True)
class Progress:
    """How far a running job is: the stage it is in and the fraction of that stage done."""

    stage: str
    """Short name of the current stage (``"compile"``, ``"generation 3/10"``)."""
    fraction: float
    """Done fraction of the stage, in [0, 1]."""
    message: str = ""
    """Free text for people (may be empty)."""

    def __post_init__(self) -> None:
        if not isinstance(self.stage, str) or not isinstance(self.message, str):
            raise ValueError("progress stage and message must be strings")
        f = self.fraction
        if isinstance(f, bool) or not isinstance(f, int | float) or not math.isfinite(f) or not 0 <= f <= 1:
            raise ValueError(f"progress fraction must be a number in [0, 1], got {f!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"stage": self.stage, "fraction": float(self.fraction), "message": self.message}


@dataclass(frozen=True)
class Job:
    """One job as the store holds it (a snapshot: re-read with :meth:`JobStore.get`)."""

    id: str
    """32 lowercase hex digits (:func:`check_job_id`)."""
    kind: str
    """Registered kind name, e.g. ``"kit.build"``."""
    target: str
    """``"module:function"`` the kind resolved to at submission (what workers import)."""
    params: dict[str, Any]
    """The job function's JSON parameters."""
    state: JobState
    cpu: bool
    """True: counts against the store-wide cap on concurrent CPU jobs and runs on the
    worker's CPU executor (process pool by default); False: a light job (thread)."""
    progress: Progress | None
    result: dict[str, Any] | None
    """The job function's JSON result once ``done``."""
    error: str | None
    """One line (exception type and message) once ``failed``; the traceback is a log event."""
    created_at: float
    """Unix time of submission, s."""
    started_at: float | None
    """Unix time the current (latest) attempt started, s."""
    finished_at: float | None
    """Unix time the job reached a finished state, s."""
    attempts: int
    """Runs started so far (a resumed or retried job counts each)."""
    worker: str | None
    """Id of the worker that holds (or last held) the job: ``host:pid:nonce``."""
    cancel_requested: bool
    """A cancel is pending: the running job stops at its next checkpoint."""
    run_dir: Path
    """The job's own directory for checkpoints and artifacts (kept across attempts)."""

    @property
    def finished(self) -> bool:
        return self.state in FINISHED_STATES

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (the API's job message)."""
        return {
            "id": self.id,
            "kind": self.kind,
            "params": self.params,
            "state": self.state,
            "cpu": self.cpu,
            "progress": None if self.progress is None else self.progress.to_dict(),
            "result": self.result,
            "error": self.error,
            "created_at": self.created_at,
            "started_at": self.started_at,
            "finished_at": self.finished_at,
            "attempts": self.attempts,
            "worker": self.worker,
            "cancel_requested": self.cancel_requested,
            "run_dir": str(self.run_dir),
        }


@dataclass(frozen=True)
class JobEvent:
    """One thing that happened to a job, in the order the store recorded it.

    ``id`` increases strictly with every event of a store (all jobs together), so a client
    that saw event ``n`` asks for ``after_id=n`` and misses nothing, across reconnects."""

    id: int
    job_id: str
    type: EventType
    payload: dict[str, Any]
    """``state``: ``{"state", "attempt", "reason"?, "error"?}``; ``progress``:
    :meth:`Progress.to_dict`; ``log``: ``{"line"}``; ``metric``: the row as logged."""
    time: float
    """Unix time, s."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "job_id": self.job_id,
            "type": self.type,
            "payload": self.payload,
            "time": self.time,
        }
