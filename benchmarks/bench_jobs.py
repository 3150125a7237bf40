"""The job store's costs, recovery after ``kill -9``, and huey's SqliteHuey beside it.

1. Store overhead: ms per ``submit``, per run event (``emit``: one fsync'ed commit), per
   claim + finish, and per 1,000 events read back; the latency of ``wait_events`` (a writer
   thread's event to a waiting reader).
2. End to end: trivial jobs per second through a :class:`Worker` on the thread and the
   process executor (the process pool's start-up is outside the timing).
3. Recovery: a worker process running a checkpointing job is killed with ``kill -9``; a new
   worker starts. Printed: seconds from the new worker's start to the job running again,
   the step it resumed from (of the steps done before the kill) and the total to ``done``.
4. huey 3.5 (SqliteHuey, the library the issue suggests): ms per enqueue, and the same kill:
   does the task that was running when its consumer died ever finish once a new consumer
   runs? (It does not: the consumer deletes a task from the queue when it takes it.)

Run: ``make bench-jobs`` (or ``python benchmarks/bench_jobs.py --n 200``). ~30 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

from backend.jobs import JobContext, JobStore, ProcessExecutor, ThreadExecutor, Worker, register_kind
from backend.jobs._store import new_worker_id

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def noop(ctx: JobContext, params: dict) -> dict:
    return {}


def counter(ctx: JobContext, params: dict) -> dict:
    """Counts to ``n``, one JSON checkpoint per step (``sleep_s`` each); resumes from it."""
    ck = ctx.run_dir / "count.json"
    start = json.loads(ck.read_text())["count"] if ck.is_file() else 0
    for count in range(start + 1, params["n"] + 1):
        time.sleep(params["sleep_s"])
        tmp = ck.with_name("count.json.tmp")
        tmp.write_text(json.dumps({"count": count}))
        os.replace(tmp, ck)
        ctx.raise_if_cancelled()
    return {"resumed_from": start}


register_kind("bench.noop", "bench_jobs:noop")
register_kind("bench.counter", "bench_jobs:counter")


def _ms(total_s: float, n: int) -> float:
    return 1000 * total_s / n


def store_overhead(d: Path, n: int) -> list[tuple[str, float, str]]:
    store = JobStore(d / "overhead.sqlite")
    t = time.perf_counter()
    ids = [store.submit("bench.noop", {"i": i}).id for i in range(n)]
    submit_ms = _ms(time.perf_counter() - t, n)
    w = new_worker_id()
    job = store.claim(w, cpu=True, max_cpu_jobs=1)
    assert job is not None
    t = time.perf_counter()
    for i in range(n):
        store.emit(job.id, w, 1, "metric", {"step": i, "loss": 0.5})
    emit_ms = _ms(time.perf_counter() - t, n)
    store.finish(job.id, w, 1, "done", result={})
    t = time.perf_counter()
    for _ in ids[1:]:
        j = store.claim(w, cpu=True, max_cpu_jobs=1)
        assert j is not None
        store.finish(j.id, w, j.attempts, "done", result={})
    cycle_ms = _ms(time.perf_counter() - t, n - 1)
    t = time.perf_counter()
    evs = store.events(limit=10_000)
    read_ms = _ms(time.perf_counter() - t, len(evs)) * 1000
    # Latency of a live follower: writer emits, a reader blocked in wait_events wakes.
    job2 = store.submit("bench.noop")
    store.claim(w, cpu=True, max_cpu_jobs=1)
    lat, after = [], store.last_event_id()
    reader = JobStore(store.path)
    for _ in range(20):
        sent: list[float] = []

        def write(sent: list[float] = sent) -> None:
            sent.append(time.perf_counter())
            store.emit(job2.id, w, 1, "log", {"line": "x"})

        th = threading.Timer(0.03, write)
        th.start()
        got = reader.wait_events(after, timeout_s=5)
        lat.append(time.perf_counter() - sent[0])
        th.join()
        after = got[-1].id
    return [
        ("submit", submit_ms, "ms per job"),
        ("emit (progress/log/metric)", emit_ms, "ms per event"),
        ("claim + finish", cycle_ms, "ms per job"),
        ("events read", read_ms, "ms per 1,000 events"),
        ("wait_events latency (median)", 1000 * statistics.median(lat), "ms"),
    ]


def end_to_end(d: Path, n: int) -> list[tuple[str, float, str]]:
    rows = []
    for name, ex in (("thread", ThreadExecutor(2)), ("process", ProcessExecutor(2))):
        store = JobStore(d / f"e2e-{name}.sqlite")
        ex.map(abs, [1, 2])  # start the pool's processes before the clock
        for i in range(n):
            store.submit("bench.noop", {"i": i})
        t = time.perf_counter()
        Worker(store, executor=ex, max_cpu_jobs=2, poll_s=0.01).run(until_idle=True)
        dt = time.perf_counter() - t
        ex.shutdown()
        assert store.counts()["done"] == n
        rows.append((f"trivial jobs, {name} executor (2)", n / dt, "jobs/s"))
    return rows


def _wait(pred, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > end:
            raise TimeoutError("benchmark step timed out")
        time.sleep(0.01)


def recovery(d: Path) -> list[tuple[str, float, str]]:
    store = JobStore(d / "recovery.sqlite")
    job = store.submit("bench.counter", {"n": 60, "sleep_s": 0.05})
    ck = job.run_dir / "count.json"
    script = (
        "import sys; from backend.jobs import JobStore, Worker, ThreadExecutor; "
        "Worker(JobStore(sys.argv[1]), executor=ThreadExecutor(1)).run()"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HERE)])}
    proc = subprocess.Popen([sys.executable, "-c", script, str(store.path)], cwd=ROOT, env=env)
    _wait(lambda: ck.is_file() and json.loads(ck.read_text())["count"] >= 20, 60)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = json.loads(ck.read_text())["count"]
    t = time.perf_counter()
    worker = Worker(store, executor=ThreadExecutor(1), poll_s=0.01).start()
    _wait(lambda: store.get(job.id).attempts == 2, 30)
    resume_s = time.perf_counter() - t
    store.wait(job.id, timeout_s=60)
    total_s = time.perf_counter() - t
    worker.stop()
    done = store.get(job.id)
    assert done.result is not None
    return [
        ("kill -9, new worker: running again after", resume_s, "s"),
        (f"  resumed from step (of {before} done before the kill)", done.result["resumed_from"], "step"),
        ("  new worker start to done (40 steps x 50 ms left)", total_s, "s"),
    ]


HUEY_TASKS = """
import os, time
from huey import SqliteHuey
huey = SqliteHuey("bench", filename=os.environ["HUEY_DB"])

@huey.task()
def slow(n):
    for _ in range(n):
        time.sleep(0.05)
    return n

@huey.task()
def noop(i):
    return i
"""


def huey_rows(d: Path, n: int) -> list[tuple[str, float, str]]:
    (d / "hueytasks.py").write_text(textwrap.dedent(HUEY_TASKS))
    os.environ["HUEY_DB"] = str(d / "huey.sqlite")
    sys.path.insert(0, str(d))
    import hueytasks  # type: ignore[import-not-found]  # written above, at run time

    t = time.perf_counter()
    for i in range(n):
        hueytasks.noop(i)
    enqueue_ms = _ms(time.perf_counter() - t, n)
    hueytasks.huey.flush()
    r = hueytasks.slow(60)
    env = {**os.environ, "PYTHONPATH": str(d)}
    consumer = [
        str(Path(sys.executable).with_name("huey_consumer")),
        "hueytasks.huey",
        "-w",
        "1",
        "-k",
        "thread",
        "-q",
    ]
    proc = subprocess.Popen(consumer, cwd=d, env=env, stderr=subprocess.DEVNULL)
    _wait(lambda: hueytasks.huey.pending_count() == 0, 30)
    time.sleep(1.0)  # the task is running (20 of its 60 steps)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc = subprocess.Popen(consumer, cwd=d, env=env, stderr=subprocess.DEVNULL)
    time.sleep(5.0)  # the task needs 3 s from scratch
    result = hueytasks.huey.result(r.id)
    pending = hueytasks.huey.pending_count()
    proc.terminate()
    proc.wait()
    return [
        ("huey SqliteHuey enqueue", enqueue_ms, "ms per task"),
        ("huey: running task finished after kill -9 + restart", float(result is not None), "1 yes / 0 no"),
        ("huey: tasks left in its queue after the restart", pending, "tasks"),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200, help="jobs/events per overhead measure (default 200)")
    ap.add_argument("--no-huey", action="store_true", help="skip the huey comparison")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        rows = store_overhead(d, args.n) + end_to_end(d, args.n) + recovery(d)
        if not args.no_huey:
            rows += huey_rows(d, args.n)
    print(f"# bench_jobs ({platform.node()}, {os.cpu_count()} CPUs, n={args.n})")
    print(f"{'measure':56} {'value':>10}  unit")
    for name, value, unit in rows:
        print(f"{name:56} {value:>10.3g}  {unit}")


if __name__ == "__main__":
    main()
