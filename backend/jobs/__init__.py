"""One persistent job queue for every long task: submit, follow, cancel, retry, resume.

>>> store = JobStore("runs/jobs.sqlite")
>>> job = store.submit("kit.build", {"genome": [...]})        # a registered kind
>>> Worker(store, max_cpu_jobs=1).run(until_idle=True)          # or `morpho worker`
>>> store.get(job.id).result

Knows no domain: domain packages register their job kinds here (``register_kind`` /
``@job_kind``) and nothing here imports them. See ``docs/jobs.md``.
"""

from backend.jobs._context import JobContext, run_job
from backend.jobs._executors import (
    EXECUTORS,
    Executor,
    ProcessExecutor,
    RayExecutor,
    ThreadExecutor,
    make_executor,
)
from backend.jobs._registry import job_kind, kind_target, register_kind, registered_kinds, resolve_target
from backend.jobs._run_dir import MetricsLog, RunDir, StopOnSigterm, atomic_write, atomic_write_text
from backend.jobs._store import DEFAULT_LEASE_S, JobStore, default_store_path
from backend.jobs._types import (
    EVENT_TYPES,
    FINISHED_STATES,
    JOB_STATES,
    Cancelled,
    EventType,
    InvalidJobId,
    Job,
    JobConflict,
    JobError,
    JobEvent,
    JobState,
    LeaseLost,
    Progress,
    UnknownJob,
    UnknownKind,
    check_job_id,
)
from backend.jobs._worker import Worker

__all__ = [
    "DEFAULT_LEASE_S",
    "EVENT_TYPES",
    "EXECUTORS",
    "FINISHED_STATES",
    "JOB_STATES",
    "Cancelled",
    "EventType",
    "Executor",
    "InvalidJobId",
    "Job",
    "JobConflict",
    "JobContext",
    "JobError",
    "JobEvent",
    "JobState",
    "JobStore",
    "LeaseLost",
    "MetricsLog",
    "ProcessExecutor",
    "Progress",
    "RayExecutor",
    "RunDir",
    "StopOnSigterm",
    "ThreadExecutor",
    "UnknownJob",
    "UnknownKind",
    "Worker",
    "atomic_write",
    "atomic_write_text",
    "check_job_id",
    "default_store_path",
    "job_kind",
    "kind_target",
    "make_executor",
    "register_kind",
    "registered_kinds",
    "resolve_target",
    "run_job",
]
