"""The worker: claims queued jobs from a store, runs them on executors, keeps their leases,
and on start-up re-queues the jobs of workers that died.

Any number of workers (threads of the studio, the API process, ``morpho worker`` processes)
may serve one store: claims are atomic, a job runs under one worker at a time, and the cap
on concurrent CPU jobs is counted in the store over all of them.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass

from backend.jobs._context import run_job
from backend.jobs._executors import Executor, ProcessExecutor, ThreadExecutor
from backend.jobs._store import DEFAULT_LEASE_S, JobStore, new_worker_id
from backend.jobs._types import JobState

DEFAULT_POLL_S = 0.1
"""How often an idle worker looks for queued jobs (one indexed SELECT in a transaction)."""
STORE_RETRY_S = 1.0
"""Pause after an error of the store itself before the worker tries again (it keeps running:
a studio's in-process worker must not die of one locked moment)."""


@dataclass(frozen=True)
class _Run:
    job_id: str
    attempt: int
    cpu: bool
    started_s: float


class Worker:
    """Runs the jobs of ``store``: CPU jobs on ``executor`` (default: a process pool of
    ``max_cpu_jobs``), light jobs (``cpu=False``) on ``light_executor`` (default: 2 threads).

    ``max_cpu_jobs`` caps the CPU jobs running in the whole store (every worker counts the
    same running rows). ``lease_s``: how long a job stays this worker's without a renewal
    (renewed every third of it). ``kinds`` limits the worker to those job kinds. ``log``
    receives one line per job claimed, finished or recovered (the CLI prints them).
    Executors passed in are the caller's to shut down; default ones are the worker's."""

    def __init__(
        self,
        store: JobStore,
        *,
        executor: Executor | None = None,
        light_executor: Executor | None = None,
        max_cpu_jobs: int = 1,
        lease_s: float = DEFAULT_LEASE_S,
        poll_s: float = DEFAULT_POLL_S,
        kinds: list[str] | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        if max_cpu_jobs < 0:
            raise ValueError(f"max_cpu_jobs must be >= 0, got {max_cpu_jobs}")
        if lease_s <= 0 or poll_s <= 0:
            raise ValueError("lease_s and poll_s must be > 0")
        self.store = store
        self.id = new_worker_id()
        self.max_cpu_jobs = max_cpu_jobs
        self.lease_s, self.poll_s = lease_s, poll_s
        self.kinds = None if kinds is None else list(kinds)
        self._log = log
        self._owned: list[Executor] = []
        if executor is None and max_cpu_jobs > 0:
            executor = ProcessExecutor(max_workers=max_cpu_jobs)
            self._owned.append(executor)
        if light_executor is None:
            light_executor = ThreadExecutor(max_workers=2)
            self._owned.append(light_executor)
        self.executor, self.light_executor = executor, light_executor
        self._inflight: dict[Future[JobState | None], _Run] = {}
        self._stop = threading.Event()
        self._stop_timeout_s = 30.0
        self._thread: threading.Thread | None = None
        self.recovered: list[str] = []
        """Ids this worker re-queued (or cancelled) at start-up because their worker was gone."""
        self.finished: dict[str, JobState | None] = {}
        """State each run of this worker ended in, by job id (the latest run)."""

    # -- running ----------------------------------------------------------------------------

    def run(self, *, until_idle: bool = False) -> None:
        """Serve the store until :meth:`stop` (another thread, or a signal handler), or, with
        ``until_idle``, until no job it could run is queued and none is in flight."""
        self.recovered = self.store.recover()
        for jid in self.recovered:
            self._say(f"recovered {jid}: its worker was gone; it resumes from its run directory")
        last_renew = last_recover = time.monotonic()
        while not self._stop.is_set():
            try:
                self._reap()
                claimed = self._claim()
                now = time.monotonic()
                if now - last_renew > self.lease_s / 3:
                    self.store.renew(self.id, self.lease_s)
                    last_renew = now
                if now - last_recover > self.lease_s / 2:
                    for jid in self.store.recover():
                        self._say(f"recovered {jid}: its worker was gone")
                    last_recover = now
                if until_idle and not claimed and not self._inflight and not self._queued():
                    break
            except sqlite3.OperationalError as exc:  # a store locked past its busy timeout, a full disk
                self._say(f"job store error: {exc}; trying again in {STORE_RETRY_S:g} s")
                self._stop.wait(STORE_RETRY_S)
                continue
            if self._inflight and not claimed:
                wait(list(self._inflight), timeout=self.poll_s, return_when=FIRST_COMPLETED)
            elif not claimed:
                self._stop.wait(self.poll_s)
        self._drain()

    def start(self) -> Worker:
        """Run in a background (daemon) thread; returns self. End it with :meth:`stop`."""
        if self._thread is not None:
            raise RuntimeError("worker already started")
        self._thread = threading.Thread(target=self.run, name=f"morpho-worker-{self.id}", daemon=True)
        self._thread.start()
        return self

    def request_stop(self) -> None:
        """Make :meth:`run` stop claiming and drain (safe from a signal handler)."""
        self._stop.set()

    def stop(self, *, timeout_s: float = 30.0) -> None:
        """Stop claiming; ask running jobs to stop at their next checkpoint (they go back to
        ``queued`` and resume from their run directory under the next worker); wait up to
        ``timeout_s`` for them, then release the executors."""
        self._stop_timeout_s = timeout_s
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s + 5)
            self._thread = None

    def _drain(self) -> None:
        if self._inflight:
            self.store.request_preempt(self.id)
            deadline = time.monotonic() + self._stop_timeout_s
            while self._inflight and time.monotonic() < deadline:
                self.store.renew(self.id, self.lease_s)
                wait(list(self._inflight), timeout=min(self.lease_s / 3, 1.0), return_when=FIRST_COMPLETED)
                self._reap()
        for ex in self._owned:
            ex.shutdown(wait=not self._inflight)

    # -- steps ------------------------------------------------------------------------------

    def _queued(self) -> bool:
        jobs = self.store.list(state="queued")
        return any(
            (self.kinds is None or j.kind in self.kinds)
            and (self.executor is not None if j.cpu else self.light_executor is not None)
            for j in jobs
        )

    def _claim(self) -> bool:
        claimed = False
        for cpu, ex in ((True, self.executor), (False, self.light_executor)):
            if ex is None:
                continue
            while sum(1 for r in self._inflight.values() if r.cpu == cpu) < ex.capacity:
                job = self.store.claim(
                    self.id, cpu=cpu, max_cpu_jobs=self.max_cpu_jobs, lease_s=self.lease_s, kinds=self.kinds
                )
                if job is None:
                    break
                fut = ex.submit(run_job, self.store, job.id, self.id, job.attempts)
                self._inflight[fut] = _Run(job.id, job.attempts, cpu, time.monotonic())
                self._say(f"running {job.id} {job.kind} (attempt {job.attempts}) on {ex.name}")
                claimed = True
        return claimed

    def _reap(self) -> None:
        for fut in [f for f in self._inflight if f.done()]:
            run = self._inflight.pop(fut)
            exc = fut.exception()
            if exc is None:
                state = fut.result()
            else:  # the executor itself failed (a crashed child process, a lost Ray task)
                state = self.store.finish(
                    run.job_id, self.id, run.attempt, "failed", error=f"executor: {type(exc).__name__}: {exc}"
                )
            self.finished[run.job_id] = state
            self._say(f"{state or 'lost'} {run.job_id} after {time.monotonic() - run.started_s:.1f} s")

    def _say(self, line: str) -> None:
        if self._log is not None:
            self._log(line)
