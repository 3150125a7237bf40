"""The persistent job store: one SQLite file (WAL, ``synchronous=FULL``) holding every job and
its events, safe to use from many threads and processes at once.

Each thread of each process opens its own connection (re-opened after a fork); every write
is one ``BEGIN IMMEDIATE`` transaction, so two writers queue on SQLite's lock (busy timeout)
instead of interleaving. A job is *claimed* by a worker in one such transaction, which
also enforces the store-wide cap on concurrent CPU jobs and gives the worker a *lease*
(``lease_until``) that it renews while it runs the job. Every later write by the run
(progress, log, metric, result) is *fenced*: it applies only while the job is still
``running`` under the same worker and attempt number, so a run whose worker was declared
lost cannot overwrite the run that replaced it.

Why not huey's SqliteHuey: its queue deletes a task when a consumer takes it, so a task
that was running when its consumer was killed is gone (measured: ``benchmarks/bench_jobs.py``),
and it has no job states to list, no event log and no cross-process cap; what it would
add (a queue table) is the smallest part of this file. See ``docs/jobs.md``.
"""

from __future__ import annotations

import builtins
import json
import os
import shutil
import socket
import sqlite3
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from backend.jobs._registry import kind_target
from backend.jobs._types import (
    EVENT_TYPES,
    FINISHED_STATES,
    JOB_STATES,
    EventType,
    Job,
    JobConflict,
    JobEvent,
    JobState,
    LeaseLost,
    Progress,
    UnknownJob,
    check_job_id,
    new_job_id,
    to_json_text,
)

BUSY_TIMEOUT_S = 30.0
"""How long a writer waits for another's transaction before SQLite gives up (``database is
locked``). Transactions here last well under a millisecond; 30 s covers a stalled disk."""
DEFAULT_LEASE_S = 30.0
"""A claimed job's lease: a worker renews it every third of this; a job whose lease ran out
is taken to have lost its worker (on another host; on this host a dead pid tells sooner)."""
EVENT_POLL_S = 0.05
"""Poll interval of :meth:`JobStore.wait_events` and :meth:`JobStore.wait` (SQLite has no
cross-process notification; a poll is one indexed SELECT, ~20 µs)."""
MAX_EVENT_BATCH = 10_000
"""Most events one :meth:`JobStore.events` call returns (a client pages on with ``after_id``)."""

STOP_NONE, STOP_CANCEL, STOP_PREEMPT = 0, 1, 2
"""Values of the ``stop`` column: nothing asked; cancel (the job ends ``cancelled``); preempt
(the worker is stopping: the job goes back to ``queued`` and resumes elsewhere)."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    kind TEXT NOT NULL,
    target TEXT NOT NULL,
    params TEXT NOT NULL,
    state TEXT NOT NULL,
    cpu INTEGER NOT NULL,
    progress TEXT,
    result TEXT,
    error TEXT,
    created_at REAL NOT NULL,
    started_at REAL,
    finished_at REAL,
    attempts INTEGER NOT NULL DEFAULT 0,
    worker TEXT,
    worker_host TEXT,
    worker_pid INTEGER,
    lease_until REAL,
    stop INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_state_seq ON jobs(state, seq);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id TEXT NOT NULL,
    type TEXT NOT NULL,
    payload TEXT NOT NULL,
    time REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS events_job_id ON events(job_id, id);
"""

_COLUMNS = (
    "id, kind, target, params, state, cpu, progress, result, error, created_at, started_at, "
    "finished_at, attempts, worker, stop"
)


def default_store_path() -> Path:
    """Where the studio, the API and ``morpho worker``/``morpho jobs`` find the one store:
    ``$MORPHO_HOME/jobs.sqlite``, else ``runs/jobs.sqlite`` under the working directory."""
    home = os.environ.get("MORPHO_HOME")
    return (Path(home) if home else Path("runs")) / "jobs.sqlite"


def new_worker_id() -> str:
    """``host:pid:nonce``, the id a worker claims jobs under (host and pid let a worker on the
    same host tell at once that the claimant is dead)."""
    return f"{socket.gethostname()}:{os.getpid()}:{os.urandom(4).hex()}"


def _pid_alive(pid: int) -> bool:
    """True if process ``pid`` exists on this host and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a killed child its parent has not reaped yet still answers kill(0)
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except (OSError, IndexError):
        return True


class JobStore:
    """All jobs and their events, in the SQLite file ``path`` (created if missing).

    Run directories lie under ``run_root`` (default: the store's path without its suffix,
    e.g. ``runs/jobs.sqlite`` → ``runs/jobs/<id>/``). One object may be shared by threads;
    it pickles as its paths (a child process opens its own connections)."""

    def __init__(self, path: str | Path, *, run_root: str | Path | None = None) -> None:
        self.path = Path(path)
        if run_root is None:
            run_root = (
                self.path.with_suffix("") if self.path.suffix else self.path.with_name(self.path.name + ".d")
            )
        self.run_root = Path(run_root)
        self._local = threading.local()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._write() as c:
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    c.execute(statement)

    # -- plumbing ---------------------------------------------------------------------------

    def __getstate__(self) -> dict[str, Any]:
        return {"path": str(self.path), "run_root": str(self.run_root)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.path, self.run_root = Path(state["path"]), Path(state["run_root"])
        self._local = threading.local()

    def __repr__(self) -> str:
        return f"JobStore({str(self.path)!r})"

    def _conn(self) -> sqlite3.Connection:
        loc = self._local
        if getattr(loc, "pid", None) != os.getpid():
            c = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
            c.execute("PRAGMA journal_mode=WAL")
            c.execute("PRAGMA synchronous=FULL")
            c.execute(f"PRAGMA busy_timeout={int(BUSY_TIMEOUT_S * 1000)}")
            loc.conn, loc.pid = c, os.getpid()
        return loc.conn

    def close(self) -> None:
        """Close this thread's connection (others close when their thread ends)."""
        conn = getattr(self._local, "conn", None)
        if conn is not None and getattr(self._local, "pid", None) == os.getpid():
            conn.close()
        self._local = threading.local()

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        c = self._conn()
        c.execute("BEGIN IMMEDIATE")
        try:
            yield c
        except BaseException:
            c.execute("ROLLBACK")
            raise
        c.execute("COMMIT")

    @staticmethod
    def _event(
        c: sqlite3.Connection, job_id: str, type_: EventType, payload: dict[str, Any], now: float
    ) -> int:
        cur = c.execute(
            "INSERT INTO events (job_id, type, payload, time) VALUES (?, ?, ?, ?)",
            (job_id, type_, to_json_text(payload, what=f"{type_} event"), now),
        )
        return int(cur.lastrowid or 0)

    @staticmethod
    def _held_stop(c: sqlite3.Connection, job_id: str, worker_id: str, attempt: int) -> int | None:
        """The fence: the ``stop`` flag of the run while it still holds the job (running under
        ``worker_id`` and ``attempt``), else ``None``."""
        row = c.execute(
            "SELECT stop FROM jobs WHERE id = ? AND state = 'running' AND worker = ? AND attempts = ?",
            (job_id, worker_id, attempt),
        ).fetchone()
        return None if row is None else int(row[0])

    def _job(self, row: tuple) -> Job:
        (jid, kind, target, params, state, cpu, progress, result, error, created, started, finished, attempts,
         worker, stop) = row  # fmt: skip
        return Job(
            id=jid,
            kind=kind,
            target=target,
            params=json.loads(params),
            state=state,
            cpu=bool(cpu),
            progress=None if progress is None else Progress(**json.loads(progress)),
            result=None if result is None else json.loads(result),
            error=error,
            created_at=created,
            started_at=started,
            finished_at=finished,
            attempts=attempts,
            worker=worker,
            cancel_requested=stop == STOP_CANCEL,
            run_dir=self.run_root / jid,
        )

    def _row(self, c: sqlite3.Connection, job_id: str) -> tuple:
        row = c.execute(f"SELECT {_COLUMNS} FROM jobs WHERE id = ?", (check_job_id(job_id),)).fetchone()
        if row is None:
            raise UnknownJob(f"no job {job_id} in {self.path}")
        return row

    # -- the client's side ------------------------------------------------------------------

    def submit(self, kind: str, params: dict[str, Any] | None = None, *, cpu: bool = True) -> Job:
        """Queue a job of registered ``kind`` with JSON ``params``; returns it ``queued``.

        ``cpu=False`` marks a light job (not counted against the CPU cap, run on a thread).
        ``UnknownKind`` for an unregistered kind, ``ValueError`` for non-JSON params."""
        target = kind_target(kind)
        params = {} if params is None else params
        if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
            raise ValueError(
                f"job params must be a JSON object with string keys, got {type(params).__name__}"
            )
        if not isinstance(cpu, bool):
            raise ValueError(f"cpu must be a bool, got {cpu!r}")
        text = to_json_text(params, what="job params")
        jid, now = new_job_id(), time.time()
        with self._write() as c:
            c.execute(
                "INSERT INTO jobs (id, kind, target, params, state, cpu, created_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                (jid, kind, target, text, "queued", int(cpu), now),
            )
            self._event(c, jid, "state", {"state": "queued", "attempt": 0}, now)
            return self._job(self._row(c, jid))

    def get(self, job_id: str) -> Job:
        """The job ``job_id`` now; :class:`UnknownJob` if absent, :class:`InvalidJobId` if malformed."""
        return self._job(self._row(self._conn(), job_id))

    def list(
        self,
        *,
        state: JobState | Iterable[JobState] | None = None,
        kind: str | None = None,
        limit: int | None = None,
    ) -> builtins.list[Job]:
        """Jobs, newest first, optionally only in ``state`` (one or several) and of ``kind``."""
        where: builtins.list[str] = []
        args: builtins.list[Any] = []
        if state is not None:
            states = [state] if isinstance(state, str) else list(state)
            bad = [s for s in states if s not in JOB_STATES]
            if bad:
                raise ValueError(f"unknown job state {bad[0]!r} (one of {', '.join(JOB_STATES)})")
            where.append(f"state IN ({', '.join('?' * len(states))})")
            args += states
        if kind is not None:
            where.append("kind = ?")
            args.append(kind)
        sql = f"SELECT {_COLUMNS} FROM jobs"
        if where:
            sql += " WHERE " + " AND ".join(where)
        sql += " ORDER BY seq DESC"
        if limit is not None:
            sql += f" LIMIT {max(0, int(limit))}"
        return [self._job(r) for r in self._conn().execute(sql, args)]

    def counts(self) -> dict[JobState, int]:
        """Number of jobs in each state (every state present, 0 if none)."""
        got = dict(self._conn().execute("SELECT state, count(*) FROM jobs GROUP BY state").fetchall())
        return {s: int(got.get(s, 0)) for s in JOB_STATES}

    def cancel(self, job_id: str) -> Job:
        """Cancel: a queued job is ``cancelled`` at once; a running one is flagged and ends
        ``cancelled`` at its next checkpoint; a finished one raises :class:`JobConflict`."""
        now = time.time()
        with self._write() as c:
            job = self._job(self._row(c, job_id))
            if job.finished:
                raise JobConflict(f"job {job.id} is already {job.state}; nothing to cancel")
            if job.state == "queued":
                c.execute(
                    "UPDATE jobs SET state = 'cancelled', finished_at = ?, stop = ? WHERE id = ?",
                    (now, STOP_CANCEL, job.id),
                )
                self._event(c, job.id, "state", {"state": "cancelled", "attempt": job.attempts}, now)
            else:
                c.execute("UPDATE jobs SET stop = ? WHERE id = ?", (STOP_CANCEL, job.id))
                self._event(
                    c, job.id, "log", {"line": "cancel requested; stopping at the next checkpoint"}, now
                )
            return self._job(self._row(c, job.id))

    def retry(self, job_id: str) -> Job:
        """Queue a ``failed`` or ``cancelled`` job again (same id, same run directory, so it
        resumes from its last checkpoint); :class:`JobConflict` in any other state."""
        now = time.time()
        with self._write() as c:
            job = self._job(self._row(c, job_id))
            if job.state not in ("failed", "cancelled"):
                raise JobConflict(
                    f"job {job.id} is {job.state}; only failed or cancelled jobs can be retried"
                )
            c.execute(
                "UPDATE jobs SET state = 'queued', error = NULL, result = NULL, finished_at = NULL, "
                "stop = 0, lease_until = NULL WHERE id = ?",
                (job.id,),
            )
            self._event(
                c, job.id, "state", {"state": "queued", "attempt": job.attempts, "reason": "retry"}, now
            )
            return self._job(self._row(c, job.id))

    def delete(self, job_id: str) -> None:
        """Remove a job that is not running, its events and its run directory
        (:class:`JobConflict` for a running job: cancel it first)."""
        with self._write() as c:
            job = self._job(self._row(c, job_id))
            if job.state == "running":
                raise JobConflict(f"job {job.id} is running; cancel it before deleting it")
            c.execute("DELETE FROM jobs WHERE id = ?", (job.id,))
            c.execute("DELETE FROM events WHERE job_id = ?", (job.id,))
        shutil.rmtree(job.run_dir, ignore_errors=True)

    def wait(self, job_id: str, *, timeout_s: float | None = None) -> Job:
        """Block until job ``job_id`` is finished; returns it (``TimeoutError`` after ``timeout_s``)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            job = self.get(job_id)
            if job.finished:
                return job
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"job {job_id} still {job.state} after {timeout_s} s")
            time.sleep(EVENT_POLL_S)

    # -- events -----------------------------------------------------------------------------

    def events(
        self, job_id: str | None = None, after_id: int = 0, limit: int = 1000
    ) -> builtins.list[JobEvent]:
        """Events with id > ``after_id`` in id order (of one job, or all), at most ``limit``.

        Ids are assigned inside the writing transaction and SQLite serialises writers, so an
        event with a smaller id is always visible before one with a larger id: paging on
        with the last id seen never skips an event."""
        if isinstance(after_id, bool) or not isinstance(after_id, int) or after_id < 0:
            raise ValueError(f"after_id must be an integer >= 0, got {after_id!r}")
        limit = max(1, min(int(limit), MAX_EVENT_BATCH))
        if job_id is None:
            rows = self._conn().execute(
                "SELECT id, job_id, type, payload, time FROM events WHERE id > ? ORDER BY id LIMIT ?",
                (after_id, limit),
            )
        else:
            rows = self._conn().execute(
                "SELECT id, job_id, type, payload, time FROM events "
                "WHERE job_id = ? AND id > ? ORDER BY id LIMIT ?",
                (check_job_id(job_id), after_id, limit),
            )
        return [JobEvent(id=i, job_id=j, type=t, payload=json.loads(p), time=tm) for i, j, t, p, tm in rows]

    def last_events(self, job_id: str, n: int) -> builtins.list[JobEvent]:
        """The newest ``n`` events of job ``job_id`` (at most :data:`MAX_EVENT_BATCH`), in id order."""
        rows = self._conn().execute(
            "SELECT id, job_id, type, payload, time FROM events WHERE job_id = ? ORDER BY id DESC LIMIT ?",
            (check_job_id(job_id), max(0, min(int(n), MAX_EVENT_BATCH))),
        )
        evs = [JobEvent(id=i, job_id=j, type=t, payload=json.loads(p), time=tm) for i, j, t, p, tm in rows]
        return evs[::-1]

    def wait_events(
        self, after_id: int = 0, timeout_s: float = 15.0, *, job_id: str | None = None, limit: int = 1000
    ) -> builtins.list[JobEvent]:
        """Like :meth:`events`, but blocks up to ``timeout_s`` until there is at least one
        (returns ``[]`` on timeout): the loop behind a server-sent-events stream."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            evs = self.events(job_id, after_id, limit)
            if evs or time.monotonic() >= deadline:
                return evs
            time.sleep(EVENT_POLL_S)

    def last_event_id(self) -> int:
        """Id of the newest event (0 for none): where a client that wants only new events starts."""
        return int(self._conn().execute("SELECT coalesce(max(id), 0) FROM events").fetchone()[0])

    # -- the worker's side ------------------------------------------------------------------

    def claim(
        self,
        worker_id: str,
        *,
        cpu: bool,
        max_cpu_jobs: int,
        lease_s: float = DEFAULT_LEASE_S,
        kinds: Iterable[str] | None = None,
    ) -> Job | None:
        """Atomically take the oldest queued job (``cpu`` ones or light ones) for ``worker_id``.

        For CPU jobs nothing is taken while ``max_cpu_jobs`` CPU jobs are running in the
        whole store, whichever workers run them: the cap holds across processes."""
        host, pid, _ = worker_id.rsplit(":", 2)
        now = time.time()
        with self._write() as c:
            if cpu:
                (running,) = c.execute(
                    "SELECT count(*) FROM jobs WHERE state = 'running' AND cpu = 1"
                ).fetchone()
                if running >= max_cpu_jobs:
                    return None
            sql = "SELECT id, attempts FROM jobs WHERE state = 'queued' AND cpu = ?"
            args: builtins.list[Any] = [int(cpu)]
            if kinds is not None:
                ks = list(kinds)
                sql += f" AND kind IN ({', '.join('?' * len(ks))})"
                args += ks
            row = c.execute(sql + " ORDER BY seq LIMIT 1", args).fetchone()
            if row is None:
                return None
            jid, attempt = row[0], row[1] + 1
            c.execute(
                "UPDATE jobs SET state = 'running', attempts = ?, worker = ?, worker_host = ?, "
                "worker_pid = ?, "
                "lease_until = ?, started_at = ?, stop = 0 WHERE id = ?",
                (attempt, worker_id, host, int(pid), now + lease_s, now, jid),
            )
            self._event(c, jid, "state", {"state": "running", "attempt": attempt, "worker": worker_id}, now)
            return self._job(self._row(c, jid))

    def renew(self, worker_id: str, lease_s: float = DEFAULT_LEASE_S) -> int:
        """Extend the lease of every job ``worker_id`` runs; returns how many."""
        with self._write() as c:
            cur = c.execute(
                "UPDATE jobs SET lease_until = ? WHERE state = 'running' AND worker = ?",
                (time.time() + lease_s, worker_id),
            )
            return cur.rowcount

    def recover(self) -> builtins.list[str]:
        """Re-queue every running job whose worker is gone: lease expired, or (same host) its
        worker process is dead. A job with a pending cancel ends ``cancelled`` instead.
        Returns the ids re-queued or cancelled; safe to call from any number of workers."""
        host, now, moved = socket.gethostname(), time.time(), []
        with self._write() as c:
            rows = c.execute(
                "SELECT id, worker_host, worker_pid, lease_until, stop, attempts FROM jobs "
                "WHERE state = 'running'"
            ).fetchall()
            for jid, w_host, w_pid, lease_until, stop, attempts in rows:
                if lease_until is not None and lease_until < now:
                    reason = "worker lost (lease expired)"
                elif w_host == host and w_pid is not None and not _pid_alive(w_pid):
                    reason = f"worker lost (process {w_pid} is gone)"
                else:
                    continue
                state = "cancelled" if stop == STOP_CANCEL else "queued"
                c.execute(
                    "UPDATE jobs SET state = ?, lease_until = NULL, finished_at = ?, stop = ? WHERE id = ?",
                    (state, now if state == "cancelled" else None, stop if state == "cancelled" else 0, jid),
                )
                self._event(c, jid, "state", {"state": state, "attempt": attempts, "reason": reason}, now)
                moved.append(jid)
        return moved

    def request_preempt(self, worker_id: str) -> int:
        """Ask every job ``worker_id`` runs to stop at its next checkpoint and go back to
        ``queued`` (a worker shutting down); a pending cancel is kept. Returns how many."""
        with self._write() as c:
            return c.execute(
                "UPDATE jobs SET stop = ? WHERE state = 'running' AND worker = ? AND stop = 0",
                (STOP_PREEMPT, worker_id),
            ).rowcount

    def release(self, job_id: str, worker_id: str, attempt: int, reason: str) -> bool:
        """Give a claimed job back to the queue without running it (fenced); True if it was."""
        now = time.time()
        with self._write() as c:
            cur = c.execute(
                "UPDATE jobs SET state = 'queued', lease_until = NULL, stop = 0 "
                "WHERE id = ? AND state = 'running' AND worker = ? AND attempts = ? AND stop != ?",
                (job_id, worker_id, attempt, STOP_CANCEL),
            )
            if cur.rowcount == 0:
                return False
            self._event(c, job_id, "state", {"state": "queued", "attempt": attempt, "reason": reason}, now)
            return True

    def check_run(self, job_id: str, worker_id: str, attempt: int) -> int:
        """The ``stop`` flag of a run (0 none, 1 cancel, 2 preempt); :class:`LeaseLost` when the
        job is no longer running under this worker and attempt."""
        stop = self._held_stop(self._conn(), job_id, worker_id, attempt)
        if stop is None:
            raise LeaseLost(f"job {job_id} attempt {attempt} is no longer held by {worker_id}")
        return stop

    def emit(
        self,
        job_id: str,
        worker_id: str,
        attempt: int,
        type_: EventType,
        payload: dict[str, Any],
    ) -> int:
        """Record an event of a run (fenced: :class:`LeaseLost` if the run no longer holds the
        job); a ``progress`` event also becomes the job's progress. Returns the event id."""
        if type_ not in EVENT_TYPES:
            raise ValueError(f"unknown event type {type_!r}")
        now = time.time()
        with self._write() as c:
            if self._held_stop(c, job_id, worker_id, attempt) is None:
                raise LeaseLost(f"job {job_id} attempt {attempt} is no longer held by {worker_id}")
            if type_ == "progress":
                c.execute(
                    "UPDATE jobs SET progress = ? WHERE id = ?",
                    (to_json_text(payload, what="progress"), job_id),
                )
            return self._event(c, job_id, type_, payload, now)

    def finish(
        self,
        job_id: str,
        worker_id: str,
        attempt: int,
        outcome: JobState,
        *,
        result: dict[str, Any] | None = None,
        error: str | None = None,
    ) -> JobState | None:
        """End a run (fenced): ``done`` with ``result``, ``failed`` with ``error``, or
        ``cancelled`` (the job raised :class:`Cancelled`), which becomes ``queued`` again
        when the stop was a preemption. Returns the state written, ``None`` if the run no
        longer held the job (nothing written)."""
        if outcome not in FINISHED_STATES:
            raise ValueError(f"a run ends done, failed or cancelled, not {outcome!r}")
        result_text = None if result is None else to_json_text(result, what="job result")
        now = time.time()
        with self._write() as c:
            stop = self._held_stop(c, job_id, worker_id, attempt)
            if stop is None:
                return None
            state: JobState = outcome
            if outcome == "cancelled" and stop == STOP_PREEMPT:
                state = "queued"
            c.execute(
                "UPDATE jobs SET state = ?, result = ?, error = ?, finished_at = ?, lease_until = NULL, "
                "stop = ? WHERE id = ?",
                (
                    state,
                    result_text,
                    error,
                    None if state == "queued" else now,
                    STOP_CANCEL if state == "cancelled" else 0,
                    job_id,
                ),
            )
            payload: dict[str, Any] = {"state": state, "attempt": attempt}
            if state == "queued":
                payload["reason"] = "worker stopping; resumes from its checkpoint"
            if error is not None:
                payload["error"] = error
            self._event(c, job_id, "state", payload, now)
            return state
