from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from backend.jobs import (
    InvalidJobId,
    JobConflict,
    JobStore,
    LeaseLost,
    ThreadExecutor,
    UnknownJob,
    UnknownKind,
    Worker,
)
from backend.jobs._store import new_worker_id


def _claim(store: JobStore, worker: str | None = None, *, cpu: bool = True, cap: int = 8):
    return store.claim(worker or new_worker_id(), cpu=cpu, max_cpu_jobs=cap)


def test_submit_get_list_and_the_sqlite_settings(store):
    job = store.submit("test.echo", {"a": [1, 2.5, "x", None, True]})
    assert job.state == "queued" and job.attempts == 0 and job.progress is None and job.cpu
    assert job.run_dir == store.path.with_suffix("") / job.id
    got = store.get(job.id)
    assert got == job
    assert got.params == {"a": [1, 2.5, "x", None, True]}
    other = store.submit("test.fail", cpu=False)
    assert [j.id for j in store.list()] == [other.id, job.id]  # newest first
    assert [j.id for j in store.list(kind="test.echo")] == [job.id]
    assert [j.id for j in store.list(state=["running", "queued"], kind="test.fail")] == [other.id]
    assert store.list(state="done") == []
    assert store.counts() == {"queued": 2, "running": 0, "done": 0, "failed": 0, "cancelled": 0}
    c = store._conn()
    assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert c.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL


def test_submit_refuses_unknown_kinds_and_non_json_params(store):
    with pytest.raises(UnknownKind):
        store.submit("no.such")
    for bad in ({"x": float("nan")}, {"x": object()}, {1: 2}, [1, 2], "params"):
        with pytest.raises(ValueError, match="params"):
            store.submit("test.echo", bad)
    with pytest.raises(ValueError, match="cpu"):
        store.submit("test.echo", cpu=1)
    with pytest.raises(ValueError, match="unknown job state"):
        store.list(state="finished")
    assert store.list() == []


def test_unknown_and_malformed_ids_on_every_entry_point(store):
    missing = "0" * 32
    for op in (store.get, store.cancel, store.retry, store.delete):
        with pytest.raises(UnknownJob, match=missing):
            op(missing)
        with pytest.raises(InvalidJobId):
            op("../" + "0" * 29)
    with pytest.raises(InvalidJobId):
        store.events(job_id="x; DROP TABLE jobs")
    assert store.events(job_id=missing) == []


def test_state_machine_claim_finish_retry_delete(store):
    job = store.submit("test.echo")
    w = new_worker_id()
    claimed = _claim(store, w)
    assert claimed.id == job.id and claimed.state == "running" and claimed.attempts == 1
    assert claimed.worker == w and claimed.started_at >= job.created_at
    assert _claim(store) is None  # nothing else queued
    with pytest.raises(JobConflict, match="running"):
        store.retry(job.id)
    with pytest.raises(JobConflict, match="cancel it before deleting"):
        store.delete(job.id)
    assert store.finish(job.id, w, 1, "failed", error="RuntimeError: x") == "failed"
    failed = store.get(job.id)
    assert failed.state == "failed" and failed.error == "RuntimeError: x" and failed.finished_at is not None
    assert store.finish(job.id, w, 1, "done", result={}) is None  # a finished run writes nothing more
    again = store.retry(job.id)
    assert again.state == "queued" and again.error is None and again.finished_at is None
    assert again.attempts == 1  # the count of runs started; the next claim makes it 2
    second = _claim(store, w)
    assert second.attempts == 2
    assert store.finish(job.id, w, 2, "done", result={"ok": 1}) == "done"
    done = store.get(job.id)
    assert done.state == "done" and done.result == {"ok": 1}
    with pytest.raises(JobConflict, match="already done"):
        store.cancel(job.id)
    with pytest.raises(JobConflict, match="only failed or cancelled"):
        store.retry(job.id)
    done.run_dir.mkdir(parents=True)
    (done.run_dir / "artifact").write_text("x")
    store.delete(job.id)
    assert not done.run_dir.exists()
    with pytest.raises(UnknownJob):
        store.get(job.id)
    assert store.events(job_id=job.id) == []
    states = [e.payload["state"] for e in store.events() if e.type == "state"]
    assert states == []  # deleted with the job


def test_cancel_queued_is_immediate_and_running_is_a_flag_honoured_at_the_next_checkpoint(store):
    queued = store.submit("test.echo")
    c = store.cancel(queued.id)
    assert c.state == "cancelled" and c.finished_at is not None
    assert _claim(store) is None
    running = store.submit("test.echo")
    w = new_worker_id()
    _claim(store, w)
    flagged = store.cancel(running.id)
    assert flagged.state == "running" and flagged.cancel_requested
    assert store.check_run(running.id, w, 1) == 1
    assert store.finish(running.id, w, 1, "cancelled") == "cancelled"
    assert store.get(running.id).state == "cancelled"
    with pytest.raises(JobConflict, match="already cancelled"):
        store.cancel(running.id)
    retried = store.retry(running.id)
    assert retried.state == "queued" and not retried.cancel_requested


def test_writes_of_a_run_that_lost_its_job_are_refused(store):
    job = store.submit("test.echo")
    w1, w2 = new_worker_id(), new_worker_id()
    store.claim(w1, cpu=True, max_cpu_jobs=1, lease_s=0.01)
    time.sleep(0.02)
    assert store.recover() == [job.id]  # lease ran out
    assert store.get(job.id).state == "queued"
    _claim(store, w2)
    for call in (
        lambda: store.check_run(job.id, w1, 1),
        lambda: store.emit(job.id, w1, 1, "log", {"line": "stale"}),
    ):
        with pytest.raises(LeaseLost):
            call()
    assert store.finish(job.id, w1, 1, "done", result={"stale": True}) is None
    fresh_id = store.emit(job.id, w2, 2, "log", {"line": "fresh"})
    assert fresh_id == store.last_event_id()  # the id of the event just written
    logs = [(e.id, e.payload) for e in store.events(job.id) if e.type == "log"]
    assert logs == [(fresh_id, {"line": "fresh"})]  # the stale line was never written
    assert store.finish(job.id, w2, 2, "done", result={"fresh": True}) == "done"
    assert store.get(job.id).result == {"fresh": True}


def test_last_events_are_the_newest_of_one_job_in_order(store):
    job, other = store.submit("test.echo"), store.submit("test.echo")
    w = _claim(store).worker
    for i in range(5):
        store.emit(job.id, w, 1, "log", {"line": str(i)})
    assert [e.payload for e in store.last_events(job.id, 3)] == [{"line": "2"}, {"line": "3"}, {"line": "4"}]
    assert store.last_events(job.id, 100) == store.events(job.id)
    assert store.last_events(other.id, 0) == []


def test_recover_requeues_jobs_of_a_dead_process_and_cancels_those_with_a_pending_cancel(store):
    import socket
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    dead = f"{socket.gethostname()}:{p.pid}:00000000"
    a, b = store.submit("test.echo"), store.submit("test.echo")
    _claim(store, dead)
    _claim(store, dead)
    store.cancel(b.id)
    live = store.submit("test.echo")
    _claim(store)  # held by a worker id with this (live) pid and a long lease
    assert sorted(store.recover()) == sorted([a.id, b.id])
    assert store.get(a.id).state == "queued"
    assert store.get(b.id).state == "cancelled"
    assert store.get(live.id).state == "running"
    reasons = [e.payload.get("reason", "") for e in store.events(job_id=a.id) if e.type == "state"]
    assert reasons[-1] == f"worker lost (process {p.pid} is gone)"


def test_cpu_cap_counts_running_jobs_of_every_worker(store):
    for _ in range(3):
        store.submit("test.echo")
    light = store.submit("test.echo", cpu=False)
    w1, w2 = new_worker_id(), new_worker_id()
    assert _claim(store, w1, cap=2) is not None
    assert _claim(store, w2, cap=2) is not None
    assert _claim(store, w2, cap=2) is None  # two CPU jobs run in the store
    assert _claim(store, w1, cpu=False, cap=2).id == light.id  # light jobs are not capped


def test_persistence_across_a_fresh_store_on_the_same_file(store):
    a = store.submit("test.echo", {"n": 1})
    b = store.submit("test.echo", {"n": 2})
    w = new_worker_id()
    _claim(store, w)
    store.emit(a.id, w, 1, "progress", {"stage": "s", "fraction": 0.5, "message": ""})
    store.finish(a.id, w, 1, "done", result={"r": 1})
    events = store.events()
    store.close()
    fresh = JobStore(store.path)
    assert fresh.get(a.id).result == {"r": 1}
    assert fresh.get(a.id).progress.fraction == 0.5
    assert fresh.get(b.id).state == "queued"
    assert fresh.events() == events
    assert fresh.last_event_id() == events[-1].id


def test_events_after_id_pages_through_everything_in_order(store):
    job = store.submit("test.echo")
    w = new_worker_id()
    _claim(store, w)
    for i in range(25):
        store.emit(job.id, w, 1, "metric", {"step": i})
    seen, after = [], 0
    while page := store.events(after_id=after, limit=7):
        seen += page
        after = page[-1].id
    ids = [e.id for e in seen]
    assert ids == sorted(ids) and len(set(ids)) == len(ids) == 27  # queued, running, 25 metrics
    assert [e.payload["step"] for e in seen if e.type == "metric"] == list(range(25))
    with pytest.raises(ValueError, match="after_id"):
        store.events(after_id=-1)


def test_wait_events_follows_a_live_writer_without_missing_any(store):
    """A reader that reconnects (fresh store object) with its last id gets every event once."""
    job = store.submit("test.echo")
    w = new_worker_id()
    _claim(store, w)
    n = 60

    def writer():
        for i in range(n):
            store.emit(job.id, w, 1, "log", {"line": str(i)})

    t = threading.Thread(target=writer)
    t.start()
    got, after, reader = [], 0, JobStore(store.path)
    while len([e for e in got if e.type == "log"]) < n:
        page = reader.wait_events(after, timeout_s=5, job_id=job.id, limit=5)
        assert page, "timed out waiting for events"
        got += page
        after = page[-1].id
        if len(got) % 3 == 0:  # reconnect now and then
            reader = JobStore(store.path)
    t.join()
    assert [e.payload["line"] for e in got if e.type == "log"] == [str(i) for i in range(n)]
    assert store.wait_events(after, timeout_s=0.1) == []


def test_fifty_jobs_from_eight_threads_all_end_done_once(store):
    def submit(k: int) -> list[str]:
        return [store.submit("test.echo", {"k": k, "i": i}).id for i in range(k, 50, 8)]

    with ThreadPoolExecutor(8) as pool:
        ids = [i for chunk in pool.map(submit, range(8)) for i in chunk]
    assert len(ids) == len(set(ids)) == 50
    with ThreadExecutor(4) as ex:
        Worker(store, executor=ex, max_cpu_jobs=4, poll_s=0.01).run(until_idle=True)
    jobs = store.list()
    assert sorted(j.id for j in jobs) == sorted(ids)
    assert all(j.state == "done" and j.attempts == 1 for j in jobs)
    assert sorted((j.result["params"]["k"], j.result["params"]["i"]) for j in jobs) == sorted(
        (k, i) for k in range(8) for i in range(k, 50, 8)
    )
    for j in jobs:
        states = [e.payload["state"] for e in store.events(job_id=j.id) if e.type == "state"]
        assert states == ["queued", "running", "done"]


def test_wait_returns_the_finished_job_or_times_out(store):
    job = store.submit("test.echo", {"w": 1})
    with pytest.raises(TimeoutError, match="still queued after 0.1 s"):
        store.wait(job.id, timeout_s=0.1)
    with ThreadExecutor(1) as ex:
        w = Worker(store, executor=ex, poll_s=0.02).start()
        done = store.wait(job.id, timeout_s=10)
        w.stop()
    assert done.state == "done" and done.result["params"] == {"w": 1}


def test_the_store_pickles_as_its_paths(store):
    import pickle

    job = store.submit("test.echo")
    copy = pickle.loads(pickle.dumps(store))
    assert copy.path == store.path and copy.run_root == store.run_root
    assert copy.get(job.id) == job
