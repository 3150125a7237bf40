"""``kill -9`` of a worker mid-job, then a new worker: the job finishes, resumed from its
checkpoint, and two runs of it never overlap."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from backend.jobs import ThreadExecutor, Worker
from backend.jobs._store import _pid_alive
from tests.jobs._kinds import read_steps

ROOT = Path(__file__).resolve().parents[2]
N = 20


def _wait_for(pred, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.02)


@pytest.mark.parametrize("executor", ["thread", "process"])
def test_kill_9_of_the_worker_then_a_new_worker_resumes_the_job(store, executor):
    job = store.submit("test.counter", {"n": N, "sleep_s": 0.05})
    # A worker process of its own (``morpho worker`` does the same; tests/app covers the CLI).
    script = (
        "import sys; from backend.jobs import JobStore, Worker, make_executor; "
        f"Worker(JobStore(sys.argv[1]), executor=make_executor({executor!r}, max_workers=1)).run()"
    )
    proc = subprocess.Popen([sys.executable, "-c", script, str(store.path)], cwd=ROOT)
    try:
        _wait_for(lambda: proc.poll() is None and len(read_steps(job.run_dir)) >= 5, 60, "five steps")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    stale = store.get(job.id)
    assert stale.state == "running" and stale.worker.split(":")[1] == str(proc.pid)

    worker = Worker(store, executor=ThreadExecutor(1), poll_s=0.02)
    worker.run(until_idle=True)
    assert worker.recovered == [job.id]
    done = store.get(job.id)
    assert done.state == "done" and done.attempts == 2
    resumed_from = done.result["resumed_from"]
    assert done.result == {"count": N, "resumed_from": resumed_from, "attempt": 2}
    steps = read_steps(job.run_dir)
    first = [c for a, c, _ in steps if a == 1]
    second = [c for a, c, _ in steps if a == 2]
    assert resumed_from >= 5  # continued from the checkpoint, not from zero
    # The kill may fall between a checkpoint and its log line: the last count may be unlogged.
    assert first == list(range(1, len(first) + 1)) and len(first) in (resumed_from - 1, resumed_from)
    assert second == list(range(resumed_from + 1, N + 1))
    assert not (job.run_dir / "OVERLAP").exists()  # never two runs at once
    states = [
        (e.payload["state"], e.payload["attempt"]) for e in store.events(job_id=job.id) if e.type == "state"
    ]
    assert states == [("queued", 0), ("running", 1), ("queued", 1), ("running", 2), ("done", 2)]
    # A process-pool child orphaned by the kill exits by itself (it watches its parent).
    orphan_pids = {p for a, _, p in steps if a == 1} - {proc.pid}
    assert len(orphan_pids) == (1 if executor == "process" else 0)
    for pid in orphan_pids:
        _wait_for(lambda pid=pid: not _pid_alive(pid), 5, "the orphaned pool process to exit")


def test_a_job_killed_mid_checkpoint_write_leaves_the_last_good_checkpoint(tmp_path):
    script = f"""
import sys, time
from backend.jobs import RunDir
run = RunDir({str(tmp_path)!r}, metric_fields=("step",), checkpoint_name="state.json")
run.save_checkpoint_json({{"step": 1, "blob": "a" * 100_000}})
def slow(tmp):
    with open(tmp, "w") as fh:
        fh.write('{{"step": 2, "blob": "' + "b" * 50_000)
        fh.flush()
        print("MID", flush=True)
        time.sleep(30)
        fh.write('"}}')
run.save_checkpoint(slow)
"""
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "MID"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    from backend.jobs import RunDir

    run = RunDir(tmp_path, metric_fields=("step",), checkpoint_name="state.json")
    assert (tmp_path / "state.json.tmp").stat().st_size > 50_000  # the torn write is there, beside it
    state = run.load_checkpoint_json()
    assert state["step"] == 1 and state["blob"] == "a" * 100_000
    run.save_checkpoint_json({"step": 3})  # the next save replaces the torn temporary file
    assert run.load_checkpoint_json() == {"step": 3} and not (tmp_path / "state.json.tmp").exists()
