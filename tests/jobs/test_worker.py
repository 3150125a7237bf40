from __future__ import annotations

import os
import threading
import time

import pytest

from backend.jobs import ProcessExecutor, ThreadExecutor, Worker
from tests.jobs._kinds import read_steps


@pytest.mark.parametrize("executor_cls", [ThreadExecutor, ProcessExecutor])
def test_the_same_jobs_run_on_thread_and_process_executors(store, executor_cls):
    echo = store.submit("test.echo", {"x": 1})
    count = store.submit("test.counter", {"n": 4})
    fail = store.submit("test.fail", {"message": "nope"})
    with executor_cls(2) as ex:
        Worker(store, executor=ex, max_cpu_jobs=2, poll_s=0.02).run(until_idle=True)
    e = store.get(echo.id)
    assert e.state == "done" and e.result["params"] == {"x": 1} and e.result["attempt"] == 1
    assert (e.result["pid"] == os.getpid()) == (executor_cls is ThreadExecutor)
    assert e.progress.to_dict() == {"stage": "echo", "fraction": 1.0, "message": "done"}
    c = store.get(count.id)
    assert c.result == {"count": 4, "resumed_from": 0, "attempt": 1}
    assert [s[1] for s in read_steps(c.run_dir)] == [1, 2, 3, 4]
    f = store.get(fail.id)
    assert f.state == "failed" and f.error == "RuntimeError: nope"
    logs = [ev.payload["line"] for ev in store.events(job_id=fail.id) if ev.type == "log"]
    assert len(logs) == 1 and "Traceback" in logs[0] and "RuntimeError: nope" in logs[0]


def test_light_jobs_run_on_the_light_executor_beside_cpu_jobs(store):
    light = store.submit("test.echo", cpu=False)
    with ThreadExecutor(1) as ex:
        Worker(store, executor=ex, max_cpu_jobs=0, poll_s=0.02).run(until_idle=True)
    assert store.get(light.id).state == "done"


def _wait_for(pred, timeout_s=10.0):
    end = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


def test_cancel_of_a_running_job_stops_it_at_its_next_checkpoint_and_retry_resumes(store):
    job = store.submit("test.counter", {"n": 60, "sleep_s": 0.01})
    with ThreadExecutor(1) as ex:
        w = Worker(store, executor=ex, poll_s=0.02).start()
        _wait_for(lambda: len(read_steps(job.run_dir)) >= 3)
        store.cancel(job.id)
        _wait_for(lambda: store.get(job.id).finished)
        cancelled = store.get(job.id)
        assert cancelled.state == "cancelled"
        stopped_at = read_steps(job.run_dir)[-1][1]
        assert 3 <= stopped_at < 60
        store.retry(job.id)
        _wait_for(lambda: store.get(job.id).finished)
        w.stop()
    done = store.get(job.id)
    assert done.state == "done" and done.attempts == 2
    assert done.result == {"count": 60, "resumed_from": stopped_at, "attempt": 2}
    assert [s[1] for s in read_steps(job.run_dir)] == list(range(1, 61))


def test_stopping_a_worker_requeues_its_running_job_and_the_next_worker_resumes_it(store):
    job = store.submit("test.counter", {"n": 30, "sleep_s": 0.01})
    with ThreadExecutor(1) as ex:
        w = Worker(store, executor=ex, poll_s=0.02).start()
        _wait_for(lambda: len(read_steps(job.run_dir)) >= 3)
        w.stop(timeout_s=5)
    stopped = store.get(job.id)
    assert stopped.state == "queued" and stopped.attempts == 1
    reasons = [e.payload.get("reason") for e in store.events(job_id=job.id) if e.type == "state"]
    assert reasons[-1] == "worker stopping; resumes from its checkpoint"
    first = read_steps(job.run_dir)[-1][1]
    with ThreadExecutor(1) as ex:
        Worker(store, executor=ex, poll_s=0.02).run(until_idle=True)
    assert store.get(job.id).result == {"count": 30, "resumed_from": first, "attempt": 2}


def test_cpu_cap_holds_across_two_workers(store, tmp_path):
    probe_dir = tmp_path / "active"
    probe_dir.mkdir()
    ids = [store.submit("test.probe", {"dir": str(probe_dir), "sleep_s": 0.3}).id for _ in range(8)]
    # Each worker could run 2 at once (4 together); the store's cap of 3 is what stops them.
    with ThreadExecutor(2) as ex1, ThreadExecutor(2) as ex2:
        workers = [Worker(store, executor=ex, max_cpu_jobs=3, poll_s=0.01) for ex in (ex1, ex2)]
        threads = [threading.Thread(target=w.run, kwargs={"until_idle": True}) for w in workers]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
    results = [store.get(i).result["max_active"] for i in ids]
    assert max(results) == 3  # the cap is reached (so both workers ran jobs at once), never passed
    assert all(store.get(i).state == "done" for i in ids)


@pytest.mark.parametrize("executor_cls", [ThreadExecutor, ProcessExecutor])
def test_map_is_ordered(executor_cls):
    from tests.jobs._kinds import square

    with executor_cls(2) as ex:
        assert ex.map(square, range(23)) == [x * x for x in range(23)]
        assert ex.map(square, []) == []


def test_progress_from_job_code_is_strictly_typed(store):
    from backend.jobs import JobContext
    from backend.jobs._store import new_worker_id

    job = store.submit("test.echo")
    w = new_worker_id()
    store.claim(w, cpu=True, max_cpu_jobs=1)
    ctx = JobContext(store, job.id, w, 1, job.run_dir)
    for bad in ("0.5", True, None, 2.0, float("nan")):
        with pytest.raises(ValueError, match="fraction"):
            ctx.progress("s", bad)
    ctx.progress("s", 0)
    assert store.get(job.id).progress.to_dict() == {"stage": "s", "fraction": 0.0, "message": ""}
    with pytest.raises(ValueError, match="metric row"):
        ctx.metric([1, 2])


def test_a_crashed_pool_process_fails_its_job_and_the_pool_is_replaced(store):
    crash = store.submit("test.crash")
    echo = store.submit("test.echo")
    with ProcessExecutor(1) as ex:
        Worker(store, executor=ex, poll_s=0.02).run(until_idle=True)
    c = store.get(crash.id)
    assert c.state == "failed" and c.error.startswith("executor: BrokenProcessPool")
    assert store.get(echo.id).state == "done"


def test_cpu_cap_holds_across_two_worker_processes(store, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    probe_dir = tmp_path / "active"
    probe_dir.mkdir()
    ids = [store.submit("test.probe", {"dir": str(probe_dir), "sleep_s": 0.4}).id for _ in range(8)]
    barrier = tmp_path / "ready"
    barrier.mkdir()
    # Both processes start claiming together (a barrier of files), so that a slow start of one
    # cannot leave all the jobs to the other.
    script = (
        "import os, sys, time; from pathlib import Path; "
        "from backend.jobs import JobStore, ThreadExecutor, Worker; "
        "b = Path(sys.argv[2]); (b / str(os.getpid())).touch(); "
        "[time.sleep(0.01) for _ in iter(lambda: len(list(b.iterdir())) < 2, False)]; "
        "Worker(JobStore(sys.argv[1]), executor=ThreadExecutor(2), max_cpu_jobs=3, poll_s=0.01)"
        ".run(until_idle=True)"
    )
    root = Path(__file__).resolve().parents[2]
    argv = [sys.executable, "-c", script, str(store.path), str(barrier)]
    procs = [subprocess.Popen(argv, cwd=root) for _ in range(2)]
    assert [p.wait(timeout=60) for p in procs] == [0, 0]
    jobs = [store.get(i) for i in ids]
    assert all(j.state == "done" for j in jobs)
    assert max(j.result["max_active"] for j in jobs) == 3  # 4 slots in all; the store's cap is 3
    assert len({j.worker for j in jobs}) == 2


def test_a_live_worker_renews_its_lease_so_recovery_leaves_its_job_alone(store):
    job = store.submit("test.counter", {"n": 30, "sleep_s": 0.04})
    with ThreadExecutor(1) as ex:
        w = Worker(store, executor=ex, lease_s=0.4, poll_s=0.02).start()
        moved = []
        while not store.get(job.id).finished:  # ~1.2 s: three leases
            moved += store.recover()
            time.sleep(0.03)
        w.stop()
    assert moved == []
    assert store.get(job.id).attempts == 1 and store.get(job.id).state == "done"


def test_a_run_directory_locked_by_a_stale_run_sends_the_job_back_to_the_queue(store, monkeypatch):
    import fcntl

    import backend.jobs._context as context

    monkeypatch.setattr(context, "RUN_LOCK_WAIT_S", 0.2)
    job = store.submit("test.echo")
    job.run_dir.mkdir(parents=True)
    with (job.run_dir / ".run.lock").open("a") as stale:
        fcntl.flock(stale, fcntl.LOCK_EX)  # as a stale run of the same job would hold it
        with ThreadExecutor(1) as ex:
            w = Worker(store, executor=ex, poll_s=0.02).start()
            _wait_for(lambda: store.get(job.id).attempts >= 2)
            w.stop()
    assert store.get(job.id).state == "queued"
    reasons = {e.payload.get("reason") for e in store.events(job_id=job.id) if e.type == "state"}
    assert "run directory still locked by an earlier run" in reasons
    with ThreadExecutor(1) as ex:  # the lock is free now
        Worker(store, executor=ex, poll_s=0.02).run(until_idle=True)
    assert store.get(job.id).state == "done"


def test_a_store_error_does_not_kill_the_worker(store, monkeypatch):
    import sqlite3

    import backend.jobs._worker as worker_mod

    monkeypatch.setattr(worker_mod, "STORE_RETRY_S", 0.01)
    real_claim, calls = store.claim, []

    def flaky_claim(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise sqlite3.OperationalError("database is locked")
        return real_claim(*args, **kwargs)

    monkeypatch.setattr(store, "claim", flaky_claim)
    job = store.submit("test.echo")
    lines: list[str] = []
    with ThreadExecutor(1) as ex:
        Worker(store, executor=ex, poll_s=0.02, log=lines.append).run(until_idle=True)
    assert store.get(job.id).state == "done"
    assert lines[0] == "job store error: database is locked; trying again in 0.01 s"
